"""``mavaug pareto``: peak and average error against the delay margin on paper-load
(mavaug/pareto.py; docs/PARETO.md), on its own vehicle and law files or on ``--vehicle FILE`` and
``--law-file FILE``.

Exit codes: 0 the chart was made; 2 a bad option (an unwritable --plot, a file that does not
load or fit).
"""

from __future__ import annotations

import json

import click

from mavaug.cli.options import Bar, check_plot, config_errors
from mavaug.cli.study_inputs import study_inputs, study_scenario


def format_table(ch) -> str:
    """The chart's points and knees as text: each family over its knob.

    Parameters
    ----------
    ch : Chart
        A flown chart (:func:`mavaug.pareto.chart`).

    Returns
    -------
    str
        The lines (margins ms, multiples of the floor and of the baseline's margin).
    """
    from mavaug.pareto import label

    f = ch.floor
    out = [f"{label(ch)}: floor (the oracle) peak {f['max_error_deg']:.3f} deg, average "
           f"{f['avg_error_deg']:.4f} deg; the baseline's delay margin "
           f"{ch.baseline_margin_s * 1e3:.1f} ms",
           "  family       knob      margin  x base  peak xfl  avg xfl  Eq.28  small-gain",
           "  -----------  --------  ------  ------  --------  -------  -----  ----------"]
    for p in ch.points:
        eq = "-" if p["eq28_holds"] is None else ("holds" if p["eq28_holds"] else "FAILS")
        sg = "-" if p["small_gain"] is None else f"{p['small_gain']:.2f}"
        ship = " (shipped)" if p["shipped"] else ""
        out.append(f"  {p['family']:11s}  {p['knob']:8.3g}  {p['delay_margin_s'] * 1e3:4.1f}ms"
                   f"  {p['margin_x_baseline']:6.2f}  {p['peak_x_floor']:7.2f}x  "
                   f"{p['avg_x_floor']:6.2f}x  {eq:5s}  {sg:>10s}{ship}")
    from mavaug.pareto import AIM_AVG, AIM_PEAK
    out.append(f"knees (margin >= 2/3 of the baseline's, Eq. 28 holding; aim peak <= "
               f"{AIM_PEAK:g}x, average <= {AIM_AVG:g}x the floor):")
    for fam, k in ch.knees.items():
        if k is None:
            out.append(f"  {fam:11s}  none")
            continue
        meets = k["peak_x_floor"] <= AIM_PEAK and k["avg_x_floor"] <= AIM_AVG
        out.append(f"  {fam:11s}  knob {k['knob']:.3g}: margin {k['margin_x_baseline']:.2f} of "
                   f"the baseline's, peak {k['peak_x_floor']:.2f}x, average "
                   f"{k['avg_x_floor']:.2f}x the floor ({'meets' if meets else 'misses'} the aim)")
    return "\n".join(out)


@click.command("pareto")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Write the chart (two panels: peak and average against the margin).")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of the table.")
@click.option("--workers", type=click.IntRange(1, 64), default=2, show_default=True,
              help="Processes for the points.")
@study_inputs
@config_errors
def pareto_cmd(plot_path, as_json, workers, vehicle_path, law_file_path):
    """Peak and average error against delay margin on paper-load: L1 over K with the paper's
    first-order C(s) and with a second-order one, the MRAC over its observer gain, beside the
    oracle floor, the baseline's margin and the paper's points; the knee of each.

    --vehicle flies paper-load on that vehicle; --law-file replaces the law file of its kind
    (l1: both L1 families start from it, mrac: the MRAC's), each worker reloading the same.
    """
    from mavaug import pareto

    check_plot("--plot", plot_path)
    sc = study_scenario(pareto.SCENARIO, vehicle_path, law_file_path)
    with Bar(len(pareto.jobs()) + 2, "pareto", not as_json) as bar:
        ch = pareto.chart(sc.source, workers=workers, progress=bar)
    if as_json:
        from mavaug.report import finite_json
        click.echo(json.dumps(finite_json(ch.as_dict()), indent=2))
    else:
        click.echo(format_table(ch))
    if plot_path:
        pareto.plot(plot_path, ch)
        if not as_json:
            click.echo(f"wrote {plot_path}")
