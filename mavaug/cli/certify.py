"""``mavaug certify``: the L1 certificate of a scenario's law (mavaug/analysis/certificate.py).

Prints the L1-norm (small-gain) condition for the configured projection bounds, without and with
the actuator in the loop and at the lower bound of lambda, and the exact stability check of
Eq. 28 at the corners of the bounds, each with whether it holds; then the gain and phase
margins of the loop broken at the plant input, the baseline's and with L1 (python-control,
mavaug/analysis/bode.py), and with ``--plot F.png`` their Bode plot (docs/LAWS.md).

Exit status: 0 when every condition holds, 1 when one or more does not (the output, text or
``--json``, is the same either way), 2 on bad input.
"""

from __future__ import annotations

import json
import sys

import click

from mavaug.cli.options import FiniteFloat, check_plot, config_errors
from mavaug.cli.study_inputs import (study_inputs, study_inputs_json, study_label, study_law,
                                     study_law_file, study_scenario)
from mavaug.config import cli_types
from mavaug.config.law import K_MAX_1_S

AXES = ("roll", "pitch", "yaw")


def _holds(ok: bool) -> str:
    return "holds" if ok else "does NOT hold"


def verdicts(c) -> dict[str, bool]:
    """The four conditions ``mavaug certify`` prints, each True when it holds.

    Parameters
    ----------
    c : mavaug.analysis.certificate.Certificate
        The certificate of one axis.

    Returns
    -------
    dict of str to bool
        The three small-gain forms and Eq. 28 by name.
    """
    return {"small_gain_c_alone": c.small_gain < 1.0,
            "small_gain_actuator": c.small_gain_actuator < 1.0,
            "small_gain_actuator_lam_lo": c.small_gain_actuator_lam_lo < 1.0,
            "eq28": bool(c.eq28_holds)}


@click.command("certify")
@click.argument("scenario")
@click.option("--law", type=cli_types.Choice(["l1"]), default="l1", show_default=True,
              help="The law to certify (the certificate is L1's: MRAC has no C(s)).")
@click.option("--k", "k_1_s", type=FiniteFloat(0.0, K_MAX_1_S, lo_open=True),
              help="L1 filter gain K [1/s] instead of the law file's.")
@click.option("--plot", "plot_path", type=cli_types.Path(dir_okay=False),
              help="Write the loops' Bode plot with their margins (and the small-gain terms).")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of the lines.")
@study_inputs
@click.pass_context
@config_errors
def certify_cmd(ctx, scenario, law, k_1_s, plot_path, as_json, vehicle_path, law_file_path):
    """The L1 certificate of SCENARIO's LAW on the scenario's axis (Sec. 4.1, Eqs. 19-28), and
    the margins of the loop broken at the plant input, without and with L1.

    Exits 0 when every condition holds, 1 when one does not, 2 on bad input.
    """
    from mavaug.analysis import bode
    from mavaug.analysis.certificate import certify

    check_plot("--plot", plot_path)     # before the numbers, not after them
    sc = study_scenario(scenario, vehicle_path, law_file_path)
    law = study_law(ctx, law, sc)
    lf = study_law_file(law, sc)
    axis = AXES.index(sc.config.reference.axis)
    c = certify(lf.law, sc.nominal, k_1_s, axis=axis)     # the law's nominal model
    loops = bode.loops(lf.law, sc.nominal, k_1_s, axis=axis)
    w_max = bode.valid_below_rad_s(lf.law, sc.nominal, axis)
    found = {name: bode.margins(sys, w_max) for name, sys in loops.items()}
    out = {"scenario": sc.config.name, "law": law, **study_inputs_json(sc), "axis": AXES[axis],
           **c.as_dict(), "margins": {name: m.as_dict() for name, m in found.items()}}
    code = 0 if all(verdicts(c).values()) else 1
    if plot_path:
        _plot(plot_path, sc.config.name, lf.law, sc.nominal, c, axis, loops, found)
        out["plot"] = str(plot_path)
    if as_json:
        click.echo(json.dumps(out, indent=2))
        sys.exit(code)
    a1, a2 = c.alpha1_max, c.alpha2_max
    click.echo(f"{study_label(sc)}, {law}, {AXES[axis]} axis, K = {c.k_filter_1_s:g} 1/s, "
               f"|alpha1| <= {a1:g}, |alpha2| <= {a2:g}, lambda >= {c.lam_lo:g}")
    click.echo("  L1-norm condition ||G3||_1 |alpha1| + ||G2||_1 |alpha2| < 1:")
    click.echo(f"    lambda = 1, C(s) alone:                 {c.small_gain:.3f}  "
               f"{_holds(c.small_gain < 1.0)}")
    click.echo(f"    lambda = 1, actuator in the loop:       {c.small_gain_actuator:.3f}  "
               f"{_holds(c.small_gain_actuator < 1.0)}")
    click.echo(f"    lambda = {c.lam_lo:g}, actuator in the loop:     "
               f"{c.small_gain_actuator_lam_lo:.3f}  "
               f"{_holds(c.small_gain_actuator_lam_lo < 1.0)}")
    corner = ", ".join(f"{x:g}" for x in c.eq28_worst_corner)
    click.echo(f"  Eq. 28 exact, G_d stable at every corner (alpha1, alpha2, lambda): largest "
               f"pole real part {c.eq28_max_real_1_s:.4f} 1/s at ({corner})  "
               f"{_holds(c.eq28_holds)}")
    click.echo("  Loop broken at the plant input (lambda = 1, estimates settled; "
               "python-control's stability_margins):")
    for name, label in (("baseline", "baseline"), ("l1", "with L1")):
        click.echo(f"    {label + ':':10s} {_margin_text(found[name])}")
    if plot_path:
        click.echo(f"  figure: {plot_path}")
    sys.exit(code)


def _margin_text(m) -> str:
    """'gain margin G dB at W rad/s, phase margin P deg at W rad/s' of a bode.Margins."""
    import math
    gm = (f"gain margin {m.gain_margin_db:.2f} dB at {m.phase_crossover_rad_s:.4g} rad/s"
          if math.isfinite(m.phase_crossover_rad_s) else "gain margin inf (no phase crossover)")
    pm = (f"phase margin {m.phase_margin_deg:.2f} deg at {m.gain_crossover_rad_s:.4g} rad/s"
          if math.isfinite(m.gain_crossover_rad_s) else "no gain crossover")
    others = [f"{w:.4g} rad/s ({20.0 * math.log10(g):.2f} dB)" for w, g in m.phase_crossovers
              if w != m.phase_crossover_rad_s and g > 0.0]
    return f"{gm}, {pm}" + (f"\n{'':15s}other phase crossovers: {', '.join(others)}"
                             if others else "")


def _plot(path, name, law, vehicle, c, axis, loops, found) -> None:
    """The Bode plot of ``loops`` with their margins ``found`` and the small-gain terms."""
    from mavaug.analysis import bode
    title = (f"{name}: loop broken at the plant input, {AXES[axis]} axis, "
             f"K = {c.k_filter_1_s:g} 1/s, lambda = 1")
    labels = {"baseline": "baseline L_b", "l1": "with L1, L_1"}
    bode.plot(path, title, {labels[k]: v for k, v in loops.items()},
              {labels[k]: v for k, v in found.items()},
              extra=bode.small_gain_functions(law, vehicle, c, axis))
