"""The in-process studies of the ``mavaug`` CLI: simulate, delay-margin, reproduce.

Parsing, one call into :mod:`mavaug.study` (or :mod:`mavaug.analysis.delay_margin`), printing
through :mod:`mavaug.report`.
"""

from __future__ import annotations

import json

import click

from mavaug import report, study
from mavaug.cli.options import (Bar, LawChoice, check_output, check_output_dir, check_plot,
                                config_errors, fail)
from mavaug.cli.study_inputs import (study_inputs, study_inputs_json, study_label, study_law,
                                     study_law_file, study_scenario)
from mavaug.config import cli_types
from mavaug.config import law_for
from mavaug.laws import DEFAULT_LAW, OFF_LAW


@click.command()
@click.argument("scenario")
@click.option("--law", type=LawChoice(), default=DEFAULT_LAW, show_default=True,
              help="Adaptive law to compare against off.")
@click.option("--plot", "plot_path", type=cli_types.Path(dir_okay=False),
              help="Write a figure (PNG) like the paper's Figs. 2-3.")
@click.option("--log", "log_path", type=cli_types.Path(dir_okay=False),
              help="Write every tick of the adaptive run as CSV.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of the table.")
@study_inputs
@click.pass_context
@config_errors
def simulate(ctx, scenario, law, plot_path, log_path, as_json, vehicle_path, law_file_path):
    """Run SCENARIO (a name in configs/ or a TOML path) in one process: LAW against off.

    Prints the paper-style table (reaction time, maximum and average error after the
    disturbance) and, for the experiment scenarios, the Sec. 6 indicators.
    """
    sc = study_scenario(scenario, vehicle_path, law_file_path)
    law = study_law(ctx, law, sc)
    check_plot("--plot", plot_path)  # before the run, not after it
    check_output("--log", log_path)
    lf = study_law_file(law, sc)
    with Bar(3 * study.ticks(sc), f"simulating {sc.config.name}", not as_json) as bar:
        cmp = study.compare(sc, law, law_file=lf, progress=bar)
    a, n = cmp.rows()
    out = {"scenario": sc.config.name, "law": law, **study_inputs_json(sc), "adaptive": a.as_dict(),
           "nominal": n.as_dict()}
    paper = study.paper_row(law)
    if sc.config.kind == "sim" and law != OFF_LAW:
        out["table"] = study.table_load(cmp, paper)
    if sc.config.kind == "experiment" and law != OFF_LAW:
        out["experiment"] = study.experiment(cmp)
    if log_path:
        report.write_csv(log_path, cmp.adaptive)
    if plot_path:
        report.plot_comparison(plot_path, cmp.adaptive, cmp.nominal, cmp.desired,
                               f"{study_label(sc)}: {law} against adaptive disabled",
                               sc.config.events)
    if as_json:
        click.echo(json.dumps(report.finite_json(out), indent=2))
        return
    click.echo(f"{study_label(sc)}: {sc.config.description}")
    title = f"{law.upper()} - disturbance at t0 = {sc.config.disturbance_t_s} s"
    if "table" in out:
        click.echo(report.load_table(title, out["table"], law.upper()))
    else:
        click.echo(report.row_table(title, [(f"{law} (ours)", out["adaptive"]),
                                            ("adaptive disabled (ours)", out["nominal"])]))
    if "experiment" in out:
        paper_exp = study.PAPER_EXP.get(study.EXPERIMENT_KEYS.get(sc.config.name, ""), {})
        click.echo(report.experiment_table("Sec. 6 indicators", out["experiment"], paper_exp))
    click.echo(_flags(cmp, law, lf))
    for p, what in ((plot_path, "figure"), (log_path, "log")):
        if p:
            click.echo(f"wrote {what}: {p}")


def _flags(cmp, law: str, law_file=None) -> str:
    """The flags of a comparison's adaptive and off runs (:mod:`mavaug.flags`), text only;
    ``law_file`` is the adaptive run's (default: the scenario's for ``law``)."""
    from mavaug import flags

    sc = cmp.scenario
    lf = law_file or law_for(law, sc)
    return flags.flag_text([(law, flags.run_flags(cmp.adaptive, sc, lf)),
                            ("adaptive disabled", flags.run_flags(cmp.nominal, sc,
                                                                  law_for(OFF_LAW, sc)))])


@click.command("delay-margin")
@click.argument("scenario")
@click.option("--law", type=LawChoice(), default=DEFAULT_LAW, show_default=True,
              help="The law whose margin is bisected (off: the baseline alone).")
@click.option("--sweep-k", is_flag=True,
              help="Instead: L1 on SCENARIO at each K of the sweep, against delay margin, peak "
                   "and average error and the L1 certificate, beside the baseline's margin.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of the lines.")
@study_inputs
@click.pass_context
@config_errors
def delay_margin_cmd(ctx, scenario, law, sweep_k, as_json, vehicle_path, law_file_path):
    """Time-delay margin of SCENARIO with LAW: bisect an injected input delay in whole physics
    steps (the resolution the plant applies a delay at).

    Unstable means the attitude leaves +-90 deg, or the envelope of the body-rate deviation from
    the no-delay run does not decay over the last 2 s (growth rate above -0.2 1/s), or stays
    above 0.5 rad/s there (see mavaug/analysis/delay_margin.py). The baseline's linear
    estimate (phase margin / crossover, mavaug/analysis/linear.py) is printed beside it.
    """
    from mavaug.analysis.delay_margin import delay_margin
    from mavaug.analysis.linear import final_load_inertia_kg_m2, linear_delay_margin_s

    sc = study_scenario(scenario, vehicle_path, law_file_path)
    law = _sweep_law(sc) if sweep_k else study_law(ctx, law, sc)
    axis = ("roll", "pitch", "yaw").index(sc.config.reference.axis)
    load_i = final_load_inertia_kg_m2(sc) if sc.vehicle.mode == "pitch" else 0.0
    linear = {"baseline_linear_unloaded_s": linear_delay_margin_s(sc.vehicle, axis),
              "baseline_linear_loaded_s": linear_delay_margin_s(sc.vehicle, axis, load_i),
              "load_inertia_kg_m2": load_i, **study_inputs_json(sc)}
    if sweep_k:
        _sweep_k(sc, linear, as_json)
        return
    with Bar(12, f"bisecting ({law})", not as_json) as bar:
        dm = delay_margin(sc, study_law_file(law, sc), progress=bar)
    if as_json:
        click.echo(json.dumps(report.finite_json({**dm.as_dict(), **linear}), indent=2))
    else:
        cap = " (capped: stable at the largest delay tried)" if dm.capped else ""
        click.echo(f"{study_label(sc)}, {law}: time-delay margin {dm.margin_s:.4f} s "
                   f"(stable at {dm.stable_s:.4f} s, resolution {dm.tol_s * 1e3:g} ms, "
                   f"{dm.evaluations} runs){cap}")
        click.echo(f"  envelope growth rate: {dm.growth_at_stable_1_s:.3f} 1/s at "
                   f"{dm.stable_s:.4f} s, {dm.growth_at_margin_1_s:.3f} 1/s at "
                   f"{dm.margin_s:.4f} s (unstable above -0.2)")
        click.echo(f"  baseline, linear estimate phi_m / w_c: "
                   f"{linear['baseline_linear_unloaded_s']:.4f} s unloaded, "
                   f"{linear['baseline_linear_loaded_s']:.4f} s with the scenario's load "
                   f"(+{load_i:.4f} kg m^2)")


def _sweep_law(sc) -> str:
    """--sweep-k flies L1: a --law-file of another kind is refused (one line, exit 2)."""
    files = sc.source.law_files if sc.source is not None else ()
    if files and files[0][0] != "l1":
        fail(f"--sweep-k sweeps L1's K: --law-file {files[0][1]} is a {files[0][0]!r} law file; "
             "allowed: a law file of kind 'l1'")
    return "l1"


def _sweep_k(sc, linear: dict, as_json: bool) -> None:
    """delay-margin --sweep-k: L1 at each K of the sweep on ``sc`` (its vehicle and law files:
    each worker reloads ``sc.source``), beside the baseline's margin."""
    from mavaug.analysis.delay_margin import delay_margin

    ks = study.DEFAULT_KS
    with Bar(len(ks), "K sweep", not as_json) as bar:
        rows = study.k_sweep(sc.source, ks, progress=bar)
    base = delay_margin(sc, law_for(OFF_LAW, sc)).margin_s
    if as_json:
        click.echo(json.dumps(report.finite_json({"k_sweep": rows, "baseline_margin_s": base,
                                                  **linear}), indent=2))
        return
    click.echo(report.sweep_table(rows, study_label(sc)))
    click.echo(f"  baseline alone: delay margin {base:.4f} s; 2/3 of it: {2 * base / 3:.4f} s")


@click.command()
@click.option("--json", "as_json", is_flag=True,
              help="Print one JSON object (docs/DESIGN.md §6 schema).")
@click.option("--plots", "plots_dir", type=cli_types.Path(file_okay=False),
              help="Write the figures into DIR.")
@click.option("--no-sweep", is_flag=True, help="Skip the K sweep (faster).")
@study_inputs
@config_errors
def reproduce(as_json, plots_dir, no_sweep, vehicle_path, law_file_path):
    """Tables 1-3 and both experiments of the paper, our numbers beside the paper's.

    With --vehicle or --law-file, the paper's scenarios are flown on that vehicle or with that
    law file (the header says so), beside the paper's numbers for its test-bed.
    """
    check_output_dir("--plots", plots_dir)  # before the runs, not after them
    for name in ("paper-load", *study.EXPERIMENT_KEYS):   # a file that does not fit: refused now
        study_scenario(name, vehicle_path, law_file_path)
    with Bar(9 + (0 if no_sweep else len(study.DEFAULT_KS)), "reproducing", not as_json) as bar:
        cmps = {}
        out = study.reproduce(plots_dir=plots_dir, sweep=not no_sweep, progress=bar,
                              comparisons=cmps, vehicle=vehicle_path, law_file=law_file_path)
    if as_json:
        click.echo(json.dumps(report.finite_json(out), indent=2))
        return
    if "inputs" in out:
        label = cmps["table2_l1_load"].scenario.source.label()
        click.echo(f"The paper's scenarios flown with {label} (the paper's numbers are its "
                   "test-bed's)\n")
    click.echo(report.load_table("Table 1 - MRAC - load disturbance", out["table1_mrac_load"],
                                 "MRAC"))
    click.echo(_flags(cmps["table1_mrac_load"], "mrac"))
    click.echo()
    click.echo(report.load_table("Table 2 - L1 - load disturbance", out["table2_l1_load"], "L1"))
    click.echo(_flags(cmps["table2_l1_load"], "l1"))
    click.echo()
    click.echo(report.margin_table(out["table3_l1_delay_margin"]))
    click.echo()
    click.echo(report.experiment_table("Experiment 1 - hover, d = -12 % on motor 2 (Eqs. 49-51)",
                                       out["exp_hover_thrust_loss"],
                                       study.PAPER_EXP["exp_hover_thrust_loss"]))
    click.echo(_flags(cmps["exp_hover_thrust_loss"], "l1"))
    click.echo()
    click.echo(report.experiment_table("Experiment 2 - 28 deg pulse wave, d = -12 % on motor 2 "
                                       "(Eq. 52)", out["exp_pulse_thrust_loss"],
                                       study.PAPER_EXP["exp_pulse_thrust_loss"]))
    click.echo(_flags(cmps["exp_pulse_thrust_loss"], "l1"))
    if "k_sweep" in out:
        click.echo()
        click.echo(report.sweep_table(out["k_sweep"]))
        click.echo(report.sweep_floor_table(out["k_sweep"]))
    if plots_dir:
        click.echo(f"\nwrote figures into {plots_dir}/")
