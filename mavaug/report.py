"""Text tables and figures for the studies (no computation beyond formatting)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from mavaug.columns import UNITS, estimate_unit, simulate_columns
from mavaug.engine import RunResult
from mavaug.metrics import RAD2DEG


def _f(x, nd=3):
    return f"{x:.{nd}f}" if isinstance(x, (int, float)) else str(x)


def row_table(title: str, rows: list[tuple[str, dict]]) -> str:
    """A paper-style table: label, reaction time, maximum error, average error.

    Parameters
    ----------
    title : str
        The first line.
    rows : list of (str, dict)
        Each row's label and indicators (``reaction_s``, ``max_error_deg``, ``avg_error_deg``).

    Returns
    -------
    str
        The table's lines.
    """
    out = [title, f"  {'':28s} {'reaction [s]':>13s} {'max err [deg]':>14s} {'avg err [deg]':>14s}"]
    for label, r in rows:
        out.append(f"  {label:28s} {_f(r['reaction_s']):>13s} {_f(r['max_error_deg']):>14s} "
                   f"{_f(r['avg_error_deg']):>14s}")
    return "\n".join(out)


def floor_line(label: str, m: dict) -> str:
    """One row's indicators as multiples of the oracle's (the floor).

    Parameters
    ----------
    label : str
        The row's label.
    m : dict
        The multiples (:func:`mavaug.study.over_floor`).

    Returns
    -------
    str
        One line.
    """
    return (f"  {label:28s} {m['reaction_s']:12.2f}x {m['max_error_deg']:13.2f}x "
            f"{m['avg_error_deg']:13.2f}x")


def load_table(title: str, t: dict, law: str) -> str:
    """Table 1 or 2 as text: the rows beside the paper's, the floor, sup e and the estimates.

    Parameters
    ----------
    title : str
        The first line.
    t : dict
        The table's JSON object (:func:`mavaug.study.table_load`).
    law : str
        The adaptive law's name, for the labels.

    Returns
    -------
    str
        The table's lines (s, deg, rad/s).
    """
    rows = [(f"{law} adaptive (ours)", t["adaptive"]),
            (f"{law} adaptive (paper)", t["paper_adaptive"]),
            ("adaptive disabled (ours)", t["nominal"]),
            ("adaptive disabled (paper)", t["paper_nominal"])]
    if "oracle" in t:
        rows.append(("oracle (the floor)", t["oracle"]))
    s = row_table(title, rows)
    if "oracle" in t:
        s += ("\n  as multiples of the floor\n"
              + floor_line(f"{law} adaptive (ours)", t["adaptive_over_oracle"]) + "\n"
              + floor_line("adaptive disabled (ours)", t["nominal_over_oracle"]))
    s += (f"\n  sup e after start-up: {t['sup_e_rad_s']:.4f} rad/s "
          f"(paper ~{t['paper_sup_e_rad_s']} rad/s)")
    for name, v in t.get("estimates", {}).items():
        s += (f"\n  {name:12s} before t0 {v['before_t0']:+.4f}  end of window "
              f"{v['end_of_window']:+.4f}  after t0 in [{v['min_after_t0']:+.4f}, "
              f"{v['max_after_t0']:+.4f}]")
    return s


def experiment_table(title: str, e: dict, paper: dict) -> str:
    """One Sec. 6 experiment as text: MSEs, control energy, reaction time, the floor.

    Parameters
    ----------
    title : str
        The first line.
    e : dict
        The experiment's JSON object (:func:`mavaug.study.experiment`).
    paper : dict
        The paper's figures for it, printed as given (empty: none).

    Returns
    -------
    str
        The table's lines (deg^2, N m s^(1/2), s, deg).
    """
    lines = [title]
    lines.append(f"  MSE vs reference  [deg^2]: adaptive {e['mse_adaptive_deg2']:.3f}  nominal "
                 f"{e['mse_nominal_deg2']:.3f}  ratio {e['mse_ratio']:.3f}")
    lines.append(f"  MSE vs desired    [deg^2]: adaptive {e['mse_vs_desired_adaptive_deg2']:.4f}  "
                 f"nominal {e['mse_vs_desired_nominal_deg2']:.4f}  ratio "
                 f"{e['mse_vs_desired_ratio']:.3f}")
    lines.append(f"  control energy ||M||_2:    adaptive {e['energy_adaptive']:.3f}  nominal "
                 f"{e['energy_nominal']:.3f}  ratio "
                 f"{e['energy_adaptive'] / e['energy_nominal']:.3f}")
    lines.append(f"  reaction time [s]:         adaptive {e['adaptive']['reaction_s']:.3f}  "
                 f"nominal {e['nominal']['reaction_s']:.3f}  gain {e['reaction_gain']:.2f}")
    if "oracle" in e:
        o = e["oracle"]
        lines.append(f"  oracle (the floor):        reaction {o['reaction_s']:.3f} s  max "
                     f"{o['max_error_deg']:.3f} deg  avg {o['avg_error_deg']:.3f} deg  MSE vs "
                     f"desired {e['mse_vs_desired_oracle_deg2']:.4f} deg^2")
        lines.append("  as multiples of the floor (reaction, max, avg)")
        lines.append(floor_line("adaptive", e["adaptive_over_oracle"]))
        lines.append(floor_line("nominal", e["nominal_over_oracle"]))
    if paper:
        lines.append("  paper: " + ", ".join(f"{k} {v}" for k, v in paper.items()))
    return "\n".join(lines)


def sweep_floor_table(rows: list[dict]) -> str:
    """The K sweep's indicators as multiples of the oracle's on paper-load (the floor).

    Parameters
    ----------
    rows : list of dict
        The K sweep's rows with their ``*_over_oracle`` keys.

    Returns
    -------
    str
        The table's lines.
    """
    out = ["K sweep as multiples of the floor (the oracle on paper-load)",
           f"  {'K [1/s]':>8s}  {'react':>7s} {'max':>7s} {'avg':>7s}"]
    for r in rows:
        if "max_error_deg_over_oracle" in r:
            out.append(f"  {r['k_filter_1_s']:8.1f}  {r['reaction_s_over_oracle']:6.2f}x "
                       f"{r['max_error_deg_over_oracle']:6.2f}x "
                       f"{r['avg_error_deg_over_oracle']:6.2f}x")
    return "\n".join(out)


def margin_table(t: dict) -> str:
    """Table 3: each margin is the smallest unstable extra delay, a whole number of physics
    steps (mavaug/analysis/delay_margin.py).

    Parameters
    ----------
    t : dict
        Table 3's JSON object (:func:`mavaug.study.delay_margins`).

    Returns
    -------
    str
        The table's lines.
    """
    p = t["paper"]
    lines = [
        "Table 3 - time-delay margin [s]          ours      paper",
        f"  L1, nominal case                    {t['l1_nominal_case_s']:7.4f}   "
        f"{p['l1_nominal_case_s']:6.3f}",
        f"  L1, min phase-margin case           {t['l1_min_phase_margin_case_s']:7.4f}   "
        f"{p['l1_min_phase_margin_case_s']:6.3f}",
        f"  baseline alone                      {t['baseline_s']:7.4f}   {p['baseline_s']:6.3f}",
        f"  baseline alone, min phase-margin    "
        f"{t['baseline_min_phase_margin_case_s']:7.4f}      -",
        f"  MRAC, nominal case                  {t['mrac_nominal_case_s']:7.4f}      -",
        f"  L1 / baseline                       {t['l1_over_baseline']:7.3f}   "
        f"{p['l1_nominal_case_s'] / p['baseline_s']:6.3f}"]
    if "resolution_s" in t:
        lines.append(f"  (resolution {t['resolution_s'] * 1e3:g} ms: the plant's physics step)")
    return "\n".join(lines)


def sweep_table(rows: list[dict], scenario: str = "paper-load") -> str:
    """K against the delay margin, the indicators and the L1 certificate (small-gain form with
    C(s) alone, with the actuator in the loop, and that at the lower bound of lambda; Eq. 28).

    Parameters
    ----------
    rows : list of dict
        The K sweep's rows (:func:`mavaug.study.k_sweep`).
    scenario : str
        The scenario's name, for the title.

    Returns
    -------
    str
        The table's lines.
    """
    yn = {True: "yes", False: "no"}
    out = [f"K sweep (L1 on {scenario}): delay margin [s] (stable at), indicators, L1 certificate",
           f"  {'K [1/s]':>8s}  {'margin':>7s} {'(stable)':>8s}  {'react [s]':>9s}  "
           f"{'max [deg]':>9s}  {'avg [deg]':>9s}  {'||.||C':>6s} {'+act':>6s} {'+lam_lo':>7s} "
           f"{'holds':>5s}  {'Eq.28':>5s}"]
    for r in rows:
        cert = ""
        if "cert_small_gain" in r:
            cert = (f"  {r['cert_small_gain']:6.3f} {r['cert_small_gain_actuator']:6.3f} "
                    f"{r['cert_small_gain_actuator_lam_lo']:7.3f} "
                    f"{yn[bool(r['cert_small_gain_holds'])]:>5s}  "
                    f"{yn[bool(r['cert_eq28_holds'])]:>5s}")
        stable = r.get("delay_stable_s")
        stable = f"({stable:.4f})" if isinstance(stable, float) else ""
        out.append(f"  {r['k_filter_1_s']:8.1f}  {r['delay_margin_s']:7.4f} {stable:>8s}  "
                   f"{r['reaction_s']:9.3f}  {r['max_error_deg']:9.3f}  "
                   f"{r['avg_error_deg']:9.3f}{cert}")
    return "\n".join(out)


def write_csv(path: str | Path, res: RunResult) -> None:
    """Every tick of a run: time, attitude, reference, rates, torques, estimates (axis values);
    columns :func:`mavaug.columns.simulate_columns` (docs/LOGS.md).

    Parameters
    ----------
    path : str or Path
        The CSV to write; written beside it first and moved into place, so a reader never sees
        half a file.
    res : RunResult
        The run: time (s), attitude and reference (rad), rates (rad/s), torques (N m).
    """
    names = sorted(res.estimates)
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(simulate_columns(names))
        for k in range(len(res.t_s)):
            row = [res.t_s[k], *res.euler_rad[k], *res.ref_rad[k], *res.omega_rad_s[k],
                   *res.u_b_nm[k], *res.u_a_nm[k], *res.u_cmd_nm[k]]
            for n in names:
                row.extend(res.estimates[n][k])
            w.writerow([f"{x:.9g}" for x in row])
    tmp.replace(path)


#: estimates left out of the figure: the observer state (it is omega) and the gyroscopic
#: coefficient, constant on the pitch test-bed
_NOT_PLOTTED = ("omega_hat", "alpha3", "theta_f")


def event_label(e) -> str:
    """A scenario event (:class:`mavaug.config.scenario.EventConfig`) as a figure's short label:
    ``load 0.5 kg, arm 3``, ``d = -12 %, motor 2``, ``thrust loss 30 %, motor 2``,
    ``delay +20 ms``, ``clear``.

    Parameters
    ----------
    e : EventConfig
        The event.

    Returns
    -------
    str
        The label.
    """
    if e.kind == "load":
        return f"load {e.mass_kg:g} kg, arm {e.arm}"
    if e.kind == "thrust_loss":
        if e.thrust_loss_pct:
            return f"thrust loss {e.thrust_loss_pct:g} %, motor {e.motor}"
        return f"d = {e.d_pct:g} %, motor {e.motor}"
    if e.kind == "delay":
        return f"delay +{e.delay_s * 1e3:g} ms"
    return e.kind


def estimate_panels(names) -> dict:
    """The estimates to plot grouped by unit: unit text -> names, in the order given (units
    from :func:`mavaug.columns.estimate_unit`: one panel per unit, never two units on one
    axis).

    Parameters
    ----------
    names : iterable of str
        The run's estimates.

    Returns
    -------
    dict of str to list of str
        Unit text -> the estimates in it (the observer state and constant ones left out).
    """
    panels: dict = {}
    for name in names:
        if name not in _NOT_PLOTTED:
            panels.setdefault(UNITS[estimate_unit(name)[1]], []).append(name)
    return panels


def _mark_events(axs, events) -> None:
    """A dashed vertical line per event on every panel, its label at the top of the first."""
    for e in events:
        for ax in axs:
            ax.axvline(e.t_s, color="0.35", ls="--", lw=0.9, zorder=1)
        axs[0].annotate(event_label(e), (e.t_s, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(3, -3), textcoords="offset points", ha="left", va="top",
                        fontsize=8, color="0.2",
                        bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.6", alpha=0.85))


def _legend(ax, **kw) -> None:
    """The legend outside the axes, to the right: it never covers data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0, **kw)


def plot_comparison(path: str | Path, adaptive: RunResult, nominal: RunResult,
                    desired: RunResult, title: str, events=()) -> None:
    """Write :func:`comparison_figure` to ``path`` (its extension picks the format).

    Parameters
    ----------
    path : str or Path
        The figure to write.
    adaptive, nominal, desired : RunResult
        The three runs of a comparison.
    title : str
        The figure's title.
    events : sequence of EventConfig
        The scenario's events, marked on the time axis.
    """
    fig = comparison_figure(adaptive, nominal, desired, title, events)  # selects Agg first
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=110)
    plt.close(fig)


def comparison_figure(adaptive: RunResult, nominal: RunResult, desired: RunResult, title: str,
                      events=()):
    """Like the paper's Figs. 2-3: theta with desired and reference, torque, estimates.

    Parameters
    ----------
    adaptive, nominal, desired : RunResult
        The law's run, the run with the augmentation off, and the desired response (no
        disturbance); shown on the scenario's axis.
    title : str
        The figure's title.
    events : sequence of EventConfig, optional
        The scenario's events (``ScenarioConfig.events``): each is marked by a vertical line
        at its ``t_s`` (s) and labelled (:func:`event_label`).

    Returns
    -------
    matplotlib.figure.Figure
        On the Agg backend; the caller closes it.

    Notes
    -----
    theta in deg, torques in N m, one panel per estimate unit (:func:`estimate_panels`); the
    adaptive trace is drawn last, a little transparent, so the trace under it shows through
    where it is noisy; the legends sit outside the axes.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = estimate_panels(adaptive.estimates)
    ratios = [1.5, 1.3] + [1.0] * len(panels)
    fig, axs = plt.subplots(len(ratios), 1, figsize=(11, 0.8 + 1.9 * sum(ratios)), sharex=True,
                            squeeze=False, layout="constrained",
                            gridspec_kw={"height_ratios": ratios})
    axs = axs[:, 0]
    t = adaptive.t_s
    # the run without the law is a wide pale band, the law's run a thin line drawn over it:
    # where they agree the line sits inside the band, where they differ both show
    under = dict(color="tab:blue", alpha=0.45, zorder=3)
    over = dict(color="tab:red", alpha=0.9, zorder=5)
    ax = axs[0]
    ax.plot(t, adaptive.theta_ref_rad * RAD2DEG, "k:", lw=1, label="reference", zorder=2)
    ax.plot(t, nominal.theta_rad * RAD2DEG, lw=2.6, label="adaptive disabled", **under)
    ax.plot(t, desired.theta_rad * RAD2DEG, "g--", lw=1.2, label="desired response", zorder=4)
    ax.plot(t, adaptive.theta_rad * RAD2DEG, lw=1.0, label=f"{adaptive.law} enabled", **over)
    ax.set_ylabel(f"theta, {'roll pitch yaw'.split()[adaptive.axis]} [deg]")
    ax.set_title(title)
    _legend(ax)
    ax = axs[1]
    i = adaptive.axis
    ax.plot(t, nominal.u_cmd_nm[:, i], lw=1.6, label="M, adaptive disabled", **under)
    ax.plot(t, adaptive.u_cmd_nm[:, i], lw=0.5, label="M = u_b + u_a, enabled", **over)
    ax.plot(t, adaptive.u_a_nm[:, i], color="k", lw=1.0, ls=(0, (4, 2)), label="u_a", zorder=6)
    ax.set_ylabel("torque [N m]")
    _legend(ax)
    for ax, (unit, names) in zip(axs[2:], panels.items()):
        for name in names:
            ax.plot(t, adaptive.column(name), lw=0.8, label=name)
        ax.set_ylabel(f"estimates [{unit}]")
        _legend(ax)
    axs[-1].set_xlabel("t [s]")
    _mark_events(axs, events)
    return fig


def finite_json(obj):
    """Replace non-finite floats by None so the JSON stays standard.

    Parameters
    ----------
    obj : object
        Plain data: dicts, lists, tuples, numbers, strings.

    Returns
    -------
    object
        The same structure (tuples as lists), inf and NaN as None.
    """
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    return obj
