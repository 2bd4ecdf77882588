"""``mavaug certify``: the L1 certificate of a scenario's law (mavaug/analysis/certificate.py).

Prints the L1-norm (small-gain) condition for the configured projection bounds, without and with
the actuator in the loop and at the lower bound of lambda, and the exact stability check of
Eq. 28 at the corners of the bounds, each with whether it holds.

Exit status: 0 when every condition holds, 1 when one or more does not (the output, text or
``--json``, is the same either way), 2 on bad input.
"""

from __future__ import annotations

import json
import sys

import click

from mavaug.cli.common import FiniteFloat, config_errors
from mavaug.config import cli_types as T
from mavaug.config import law_for, load_scenario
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
    """
    return {"small_gain_c_alone": c.small_gain < 1.0,
            "small_gain_actuator": c.small_gain_actuator < 1.0,
            "small_gain_actuator_lam_lo": c.small_gain_actuator_lam_lo < 1.0,
            "eq28": bool(c.eq28_holds)}


@click.command("certify")
@click.argument("scenario")
@click.option("--law", type=T.Choice(["l1"]), default="l1", show_default=True,
              help="The law to certify (the certificate is L1's: MRAC has no C(s)).")
@click.option("--k", "k_1_s", type=FiniteFloat(0.0, K_MAX_1_S, lo_open=True),
              help="L1 filter gain K [1/s] instead of the law file's.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of the lines.")
@config_errors
def certify_cmd(scenario, law, k_1_s, as_json):
    """The L1 certificate of SCENARIO's LAW on the scenario's axis (Sec. 4.1, Eqs. 19-28).

    Exits 0 when every condition holds, 1 when one does not, 2 on bad input.
    """
    from mavaug.analysis.certificate import certify

    sc = load_scenario(scenario)
    lf = law_for(law, sc)
    axis = AXES.index(sc.config.reference.axis)
    c = certify(lf.law, sc.nominal, k_1_s, axis=axis)     # the law's nominal model
    out = {"scenario": sc.config.name, "law": law, "axis": AXES[axis], **c.as_dict()}
    code = 0 if all(verdicts(c).values()) else 1
    if as_json:
        click.echo(json.dumps(out, indent=2))
        sys.exit(code)
    a1, a2 = c.alpha1_max, c.alpha2_max
    click.echo(f"{sc.config.name}, {law}, {AXES[axis]} axis, K = {c.k_filter_1_s:g} 1/s, "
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
    sys.exit(code)
