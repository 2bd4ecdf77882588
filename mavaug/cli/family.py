"""``mavaug family``: the vehicle family study (:mod:`mavaug.family`), printed as one table.

Parsing, one call into :func:`mavaug.family.family_table`, printing with PASS / FAIL per
criterion.
"""

from __future__ import annotations

import json
import math
import sys

import click

from mavaug import family
from mavaug.cli.options import config_errors
from mavaug.config import ConfigError
from mavaug.report import finite_json


def _names(option: str, text: str | None, allowed=None) -> list[str] | None:
    """A comma-separated option as a list (None = not given); each name in ``allowed``."""
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ConfigError("<command line>", option, text, "expected one name or more, "
                          "separated by commas")
    for n in names:
        if allowed is not None and n not in allowed:
            raise ConfigError("<command line>", option, n,
                              "one of " + ", ".join(repr(a) for a in allowed))
    return names


def _num(x: float, fmt: str = "{:.3f}") -> str:
    if isinstance(x, float) and math.isnan(x):
        return "-"
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return fmt.format(x)


def format_table(rows: list[family.FamilyRow]) -> str:
    """The table of ``rows``: the off and on indicators, the ratios and PASS / FAIL.

    Parameters
    ----------
    rows : list of FamilyRow
        The rows flown.

    Returns
    -------
    str
        The table (errors deg, ratios, shares %).
    """
    head = (f"{'vehicle':<11} {'baseline':<9} {'law':<5} {'fault':<11} "
            f"{'avg off':>8} {'avg on':>8} {'peak off':>8} {'peak on':>8} {'off/on':>7} "
            f"{'rms on/off':>10} {'step on/off':>11} {'ua sat':>6} {'bound':>6}  result")
    lines = [head, "-" * len(head)]
    for r in rows:
        checks = r.checks()
        verdict = " ".join(f"{name} {'PASS' if ok else 'FAIL'}" for name, ok in checks.items())
        if r.on.fault_latched:
            verdict += " (law fault latched)"
        fault = r.on.fault != "none"
        lines.append(
            f"{r.on.vehicle:<11} {r.on.baseline:<9} {r.on.law:<5} {r.on.fault:<11} "
            f"{_num(r.off.avg_error_deg):>8} {_num(r.on.avg_error_deg):>8} "
            f"{_num(r.off.peak_error_deg):>8} {_num(r.on.peak_error_deg):>8} "
            f"{_num(r.error_ratio, '{:.2f}') if fault else '-':>7} "
            f"{_num(r.rms_ratio, '{:.4f}'):>10} {_num(r.motor_step_ratio, '{:.3f}'):>11} "
            f"{_num(100.0 * r.on.ua_sat_share, '{:.1f}'):>5}% "
            f"{_num(100.0 * r.on.on_bound_share, '{:.1f}'):>5}%  {verdict}")
    n_ok = sum(ok for r in rows for ok in r.checks().values())
    n_all = sum(len(r.checks()) for r in rows)
    lines.append("")
    lines.append(f"{n_ok} of {n_all} criteria pass. Targets: fault rows off/on average error >= "
                 f"{family.ERROR_RATIO_MIN:g}; no-fault rows motor step on/off <= "
                 f"{family.MOTOR_STEP_RATIO_MAX:g} and attitude RMS on/off <= "
                 f"{family.RMS_RATIO_MAX:g}.")
    lines.append(f"Errors in deg against the fault-free baseline over [{family.FAULT_S:g}, "
                 f"{family.FAULT_S + family.WINDOW_S:g}] s, all axes; {family.STEP_DEG:g} deg "
                 f"roll+pitch step at {family.STEP_S:g} s; ua sat, bound: share of ticks with u_a "
                 "at its limit, with an estimate on its bound.")
    return "\n".join(lines)


@click.command("family")
@click.option("--vehicles", help="Comma-separated vehicle names in configs/vehicles/ or vehicle "
              "files (3-DOF). Default: every file of configs/vehicles/.")
@click.option("--baselines", help="Comma-separated baseline kinds: pid, pd, geometric "
              "(default: all three).")
@click.option("--laws", help="Comma-separated law names or law files, each against off "
              "(default: l1,mrac).")
@click.option("--faults", help="Comma-separated faults: none, load, thrust-loss (default: all).")
@click.option("--workers", type=click.IntRange(1, 64), default=2, show_default=True,
              help="Processes to run on.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of the table.")
@click.option("--check", is_flag=True, help="Exit with status 1 when a criterion fails.")
@config_errors
def family_cmd(vehicles, baselines, laws, faults, workers, as_json, check):
    """Fly every vehicle x baseline x law x fault in one process, each law against off.

    A 5 deg roll+pitch step, then at 3.5 s a load of 10 % of the vehicle's weight at half of
    arm 1, or a 20 % thrust loss on motor 1, or nothing; 3 s after it. Prints the off and on
    indicators and PASS / FAIL per criterion (docs/VEHICLES.md).
    """
    rows = family.family_table(
        vehicles=_names("--vehicles", vehicles),
        baselines=_names("--baselines", baselines, family.BASELINE_KINDS)
        or family.BASELINE_KINDS,
        laws=_names("--laws", laws) or family.DEFAULT_LAWS,
        faults=_names("--faults", faults, family.FAULTS) or family.FAULTS,
        workers=workers)
    if as_json:
        click.echo(json.dumps(finite_json({"rows": [r.as_dict() for r in rows],
                                           "passed": all(r.passed for r in rows)}), indent=2))
    else:
        click.echo(format_table(rows))
    if check and not all(r.passed for r in rows):
        sys.exit(1)
