"""The in-process studies of the ``mavaug`` CLI: simulate, delay-margin, reproduce.

Parsing, one call into :mod:`mavaug.study` (or :mod:`mavaug.analysis.delay_margin`), printing
through :mod:`mavaug.report`.
"""

from __future__ import annotations

import json

import click

from mavaug import report, study
from mavaug.cli.common import (
    Bar,
    LawChoice,
    check_output,
    check_output_dir,
    check_plot,
    config_errors,
)
from mavaug.config import cli_types as T
from mavaug.config import law_for, load_scenario
from mavaug.laws import DEFAULT_LAW, OFF_LAW


@click.command()
@click.argument("scenario")
@click.option("--law", type=LawChoice(), default=DEFAULT_LAW, show_default=True,
              help="Adaptive law to compare against off.")
@click.option("--plot", "plot_path", type=T.Path(dir_okay=False),
              help="Write a figure (PNG) like the paper's Figs. 2-3.")
@click.option("--log", "log_path", type=T.Path(dir_okay=False),
              help="Write every tick of the adaptive run as CSV.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of the table.")
@config_errors
def simulate(scenario, law, plot_path, log_path, as_json):
    """Run SCENARIO (a name in configs/ or a TOML path) in one process: LAW against off.

    Prints the paper-style table (reaction time, maximum and average error after the
    disturbance) and, for the experiment scenarios, the Sec. 6 indicators.
    """
    sc = load_scenario(scenario)
    check_plot("--plot", plot_path)  # before the run, not after it
    check_output("--log", log_path)
    with Bar(3 * study.ticks(sc), f"simulating {sc.config.name}", not as_json) as bar:
        cmp = study.compare(sc, law, progress=bar)
    a, n = cmp.rows()
    out = {"scenario": sc.config.name, "law": law, "adaptive": a.as_dict(), "nominal": n.as_dict()}
    paper = study.paper_row(law)
    if sc.config.kind == "sim" and law != OFF_LAW:
        out["table"] = study.table_load(cmp, paper)
    if sc.config.kind == "experiment" and law != OFF_LAW:
        out["experiment"] = study.experiment(cmp)
    if log_path:
        report.write_csv(log_path, cmp.adaptive)
    if plot_path:
        report.plot_comparison(plot_path, cmp.adaptive, cmp.nominal, cmp.desired,
                               f"{sc.config.name}: {law} against adaptive disabled")
    if as_json:
        click.echo(json.dumps(report.finite_json(out), indent=2))
        return
    click.echo(f"{sc.config.name}: {sc.config.description}")
    title = f"{law.upper()} - disturbance at t0 = {sc.config.disturbance_t_s} s"
    if "table" in out:
        click.echo(report.load_table(title, out["table"], law.upper()))
    else:
        click.echo(report.row_table(title, [(f"{law} (ours)", out["adaptive"]),
                                            ("adaptive disabled (ours)", out["nominal"])]))
    if "experiment" in out:
        paper_exp = study.PAPER_EXP.get(study.EXPERIMENT_KEYS.get(sc.config.name, ""), {})
        click.echo(report.experiment_table("Sec. 6 indicators", out["experiment"], paper_exp))
    click.echo(_flags(cmp, law))
    for p, what in ((plot_path, "figure"), (log_path, "log")):
        if p:
            click.echo(f"wrote {what}: {p}")


def _flags(cmp, law: str) -> str:
    """The flags of a comparison's adaptive and off runs (:mod:`mavaug.flags`), text only."""
    from mavaug import flags

    sc = cmp.scenario
    return flags.flag_text([(law, flags.run_flags(cmp.adaptive, sc, law_for(law, sc))),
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
@config_errors
def delay_margin_cmd(scenario, law, sweep_k, as_json):
    """Time-delay margin of SCENARIO with LAW: bisect an injected input delay in whole physics
    steps (the resolution the plant applies a delay at).

    Unstable means the attitude leaves +-90 deg, or the envelope of the body-rate deviation from
    the no-delay run does not decay over the last 2 s (growth rate above -0.2 1/s), or stays
    above 0.5 rad/s there (see mavaug/analysis/delay_margin.py). The baseline's linear
    estimate (phase margin / crossover, mavaug/analysis/linear.py) is printed beside it.
    """
    from mavaug.analysis.delay_margin import delay_margin
    from mavaug.analysis.linear import final_load_inertia_kg_m2, linear_delay_margin_s

    sc = load_scenario(scenario)
    axis = ("roll", "pitch", "yaw").index(sc.config.reference.axis)
    load_i = final_load_inertia_kg_m2(sc) if sc.vehicle.mode == "pitch" else 0.0
    linear = {"baseline_linear_unloaded_s": linear_delay_margin_s(sc.vehicle, axis),
              "baseline_linear_loaded_s": linear_delay_margin_s(sc.vehicle, axis, load_i),
              "load_inertia_kg_m2": load_i}
    if sweep_k:
        ks = study.DEFAULT_KS
        with Bar(len(ks), "K sweep", not as_json) as bar:
            rows = study.k_sweep(str(sc.path), ks, progress=bar)
        base = delay_margin(sc, law_for(OFF_LAW, sc)).margin_s
        if as_json:
            click.echo(json.dumps(report.finite_json({"k_sweep": rows, "baseline_margin_s": base,
                                                      **linear}), indent=2))
        else:
            click.echo(report.sweep_table(rows, sc.config.name))
            click.echo(f"  baseline alone: delay margin {base:.4f} s; "
                       f"2/3 of it: {2 * base / 3:.4f} s")
        return
    with Bar(12, f"bisecting ({law})", not as_json) as bar:
        dm = delay_margin(sc, law_for(law, sc), progress=bar)
    if as_json:
        click.echo(json.dumps(report.finite_json({**dm.as_dict(), **linear}), indent=2))
    else:
        cap = " (capped: stable at the largest delay tried)" if dm.capped else ""
        click.echo(f"{sc.config.name}, {law}: time-delay margin {dm.margin_s:.4f} s "
                   f"(stable at {dm.stable_s:.4f} s, resolution {dm.tol_s * 1e3:g} ms, "
                   f"{dm.evaluations} runs){cap}")
        click.echo(f"  envelope growth rate: {dm.growth_at_stable_1_s:.3f} 1/s at "
                   f"{dm.stable_s:.4f} s, {dm.growth_at_margin_1_s:.3f} 1/s at "
                   f"{dm.margin_s:.4f} s (unstable above -0.2)")
        click.echo(f"  baseline, linear estimate phi_m / w_c: "
                   f"{linear['baseline_linear_unloaded_s']:.4f} s unloaded, "
                   f"{linear['baseline_linear_loaded_s']:.4f} s with the scenario's load "
                   f"(+{load_i:.4f} kg m^2)")


@click.command()
@click.option("--json", "as_json", is_flag=True,
              help="Print one JSON object (docs/DESIGN.md §6 schema).")
@click.option("--plots", "plots_dir", type=T.Path(file_okay=False),
              help="Write the figures into DIR.")
@click.option("--no-sweep", is_flag=True, help="Skip the K sweep (faster).")
@config_errors
def reproduce(as_json, plots_dir, no_sweep):
    """Tables 1-3 and both experiments of the paper, our numbers beside the paper's."""
    check_output_dir("--plots", plots_dir)  # before the runs, not after them
    with Bar(9 + (0 if no_sweep else len(study.DEFAULT_KS)), "reproducing", not as_json) as bar:
        cmps = {}
        out = study.reproduce(plots_dir=plots_dir, sweep=not no_sweep, progress=bar,
                              comparisons=cmps)
    if as_json:
        click.echo(json.dumps(report.finite_json(out), indent=2))
        return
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
