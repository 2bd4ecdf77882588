"""The ``mavaug`` command line: parse, load config, call one function, print.

Errors in configuration files end in one line naming the file, key, value and what is allowed,
and exit status 2; no traceback.
"""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path

import click

from mavaug import report, study
from mavaug.config import ConfigError, load_scenario, law_for

LAWS = click.Choice(["l1", "mrac", "off"])


def config_errors(fn):
    """Turn a ConfigError into one clear line and exit status 2."""
    @functools.wraps(fn)
    def wrapper(*a, **kw):
        try:
            return fn(*a, **kw)
        except ConfigError as exc:
            click.echo(f"mavaug: configuration error: {exc}", err=True)
            sys.exit(2)
    return wrapper


class _Bar:
    """A click progress bar shown on stderr, only where a run takes more than a moment."""

    def __init__(self, total: int, label: str, show: bool = True):
        self.bar = click.progressbar(length=total, label=label, file=sys.stderr) if show else None

    def __enter__(self):
        if self.bar:
            self.bar.__enter__()
        return self

    def __call__(self, n: int = 1):
        if self.bar:
            self.bar.update(n)

    def __exit__(self, *exc):
        if self.bar:
            self.bar.__exit__(*exc)


def _version() -> str:
    """The installed distribution's version, or a plain word when run from a bare checkout."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("mavaug")
    except PackageNotFoundError:
        return "unknown (not installed)"


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(_version(), "--version", prog_name="mavaug")
def main():
    """Adaptive (L1 / observer-based MRAC) augmentation of a multirotor attitude controller.

    In-process studies: simulate, delay-margin, reproduce. Over MAVLink against the bundled
    SITL (sitl-plant): connect, inject, engage, disengage, demo.
    """


@main.command()
@click.argument("scenario")
@click.option("--law", type=LAWS, default="l1", show_default=True, help="Adaptive law to compare against off.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), help="Write a figure (PNG) like the paper's Figs. 2-3.")
@click.option("--log", "log_path", type=click.Path(dir_okay=False), help="Write every tick of the adaptive run as CSV.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of the table.")
@config_errors
def simulate(scenario, law, plot_path, log_path, as_json):
    """Run SCENARIO (a name in configs/ or a TOML path) in one process: LAW against off.

    Prints the paper-style table (reaction time, maximum and average error after the
    disturbance) and, for the experiment scenarios, the Sec. 6 indicators.
    """
    sc = load_scenario(scenario)
    with _Bar(3 * study.ticks(sc), f"simulating {sc.config.name}", not as_json) as bar:
        cmp = study.compare(sc, law, progress=bar)
    a, n = cmp.rows()
    out = {"scenario": sc.config.name, "law": law, "adaptive": a.as_dict(), "nominal": n.as_dict()}
    paper = study.PAPER_MRAC if law == "mrac" else study.PAPER_L1
    if sc.config.kind == "sim" and law != "off":
        out["table"] = study.table_load(cmp, paper)
    if sc.config.kind == "experiment" and law != "off":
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
    for p, what in ((plot_path, "figure"), (log_path, "log")):
        if p:
            click.echo(f"wrote {what}: {p}")


@main.command("delay-margin")
@click.argument("scenario")
@click.option("--law", type=LAWS, default="l1", show_default=True)
@click.option("--sweep-k", is_flag=True, help="Print K against delay margin, peak and average error (L1).")
@click.option("--json", "as_json", is_flag=True)
@config_errors
def delay_margin_cmd(scenario, law, sweep_k, as_json):
    """Time-delay margin of SCENARIO with LAW: bisect an injected input delay to 1 ms.

    Unstable means the attitude leaves +-90 deg, or the body-rate deviation from the no-delay run
    still exceeds 0.02 rad/s over the last 2 s (see mavaug/analysis/delay_margin.py).
    """
    from mavaug.analysis.delay_margin import delay_margin

    sc = load_scenario(scenario)
    if sweep_k:
        ks = study.DEFAULT_KS
        with _Bar(len(ks), "K sweep", not as_json) as bar:
            rows = study.k_sweep(str(sc.path), ks, progress=bar)
        base = delay_margin(sc, law_for("off", sc)).margin_s
        if as_json:
            click.echo(json.dumps({"k_sweep": rows, "baseline_margin_s": base}, indent=2))
        else:
            click.echo(report.sweep_table(rows))
            click.echo(f"  baseline alone: delay margin {base:.4f} s; 2/3 of it: {2 * base / 3:.4f} s")
        return
    with _Bar(12, f"bisecting ({law})", not as_json) as bar:
        dm = delay_margin(sc, law_for(law, sc), progress=bar)
    if as_json:
        click.echo(json.dumps(dm.as_dict(), indent=2))
    else:
        cap = " (capped: stable at the largest delay tried)" if dm.capped else ""
        click.echo(f"{sc.config.name}, {law}: time-delay margin {dm.margin_s:.4f} s "
                   f"(stable at {dm.stable_s:.4f} s, {dm.evaluations} runs){cap}")


@main.command()
@click.option("--json", "as_json", is_flag=True,
              help="Print one JSON object (docs/DESIGN.md §6 schema).")
@click.option("--plots", "plots_dir", type=click.Path(file_okay=False), help="Write the figures into DIR.")
@click.option("--no-sweep", is_flag=True, help="Skip the K sweep (faster).")
@config_errors
def reproduce(as_json, plots_dir, no_sweep):
    """Tables 1-3 and both experiments of the paper, our numbers beside the paper's."""
    with _Bar(9 + (0 if no_sweep else len(study.DEFAULT_KS)), "reproducing", not as_json) as bar:
        out = study.reproduce(plots_dir=plots_dir, sweep=not no_sweep, progress=bar)
    if as_json:
        click.echo(json.dumps(report.finite_json(out), indent=2))
        return
    click.echo(report.load_table("Table 1 - MRAC - load disturbance", out["table1_mrac_load"], "MRAC"))
    click.echo()
    click.echo(report.load_table("Table 2 - L1 - load disturbance", out["table2_l1_load"], "L1"))
    click.echo()
    click.echo(report.margin_table(out["table3_l1_delay_margin"]))
    click.echo()
    click.echo(report.experiment_table("Experiment 1 - hover, d = -12 % on motor 2 (Eqs. 49-51)",
                                       out["exp_hover_thrust_loss"],
                                       study.PAPER_EXP["exp_hover_thrust_loss"]))
    click.echo()
    click.echo(report.experiment_table("Experiment 2 - 28 deg pulse wave, d = -12 % on motor 2 (Eq. 52)",
                                       out["exp_pulse_thrust_loss"],
                                       study.PAPER_EXP["exp_pulse_thrust_loss"]))
    if "k_sweep" in out:
        click.echo()
        click.echo(report.sweep_table(out["k_sweep"]))
    if plots_dir:
        click.echo(f"\nwrote figures into {plots_dir}/")


# connect, inject, engage, disengage, demo: the MAVLink commands live in their own module
from mavaug.cli_mavlink import register as _register_link_commands  # noqa: E402

_register_link_commands(main)

if __name__ == "__main__":
    main()
