"""``mavaug campaign report DIR``: the summary of a campaign's table, its figures and replays.

Summary (:func:`summarise`), per law:

- loss of control: k of n episodes, the rate k / n and its 95 % Wilson interval
  (``scipy.stats.binomtest(k, n).proportion_ci(0.95, "wilson")``);
- the share of runs whose estimates stayed inside their bounds, and whose u_a and command stayed
  inside their limits, on every tick;
- median, p95 and p99 of each indicator (:data:`INDICATORS`), and for an adaptive law the same
  of its difference to ``off`` paired on the episode (negative = the law did better);
- the pass criteria (:func:`criteria`): bounds and limits held, nothing non-finite, and each
  adaptive law no worse than ``off`` on loss of control and better on the median error;
- the runs flagged (:func:`flag_counts`: the columns of :func:`mavaug.campaign.rows.flag_columns`,
  the rules of :mod:`mavaug.flags`): an estimate on its bound, u_a saturated, chatter, each
  counted, and the estimates named.

The figures are :mod:`mavaug.campaign.figures`. The worst episodes are those with the largest
peak error abs(theta - theta_desired) of any adaptive law; for each the report writes a scenario
file that ``mavaug campaign replay`` and ``mavaug simulate`` fly (:mod:`mavaug.campaign.replay`).
A campaign over vehicles adds one line per vehicle and baseline (:func:`fleet_summary`).

The indicators are measured against the desired response (:mod:`mavaug.campaign.rows`), not
against the reference step itself.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mavaug import flags
from mavaug.campaign import store
from mavaug.campaign.figures import figures
from mavaug.campaign.replay import spec_from_dict, write_replay
from mavaug.laws import OFF_LAW

#: the indicators summarised: column -> (what, unit)
INDICATORS = {"avg_error_deg": ("mean abs(theta - theta_desired) after the first fault", "deg"),
              "max_error_deg": ("peak abs(theta - theta_desired), whole episode", "deg"),
              "max_abs_theta_deg": ("peak abs(theta), whole episode", "deg"),
              "max_abs_u_a_nm": ("peak abs(u_a)", "N m")}
QUANTILES = (50, 95, 99)
WORST = 10


def _q(x: np.ndarray) -> dict:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)] if np.isfinite(x).any() else x
    return {f"p{p}": float(np.percentile(x, p)) for p in QUANTILES}


def load(out_dir: Path) -> tuple[dict, dict]:
    """(the table's columns as numpy arrays, the manifest) of a campaign directory.

    Parameters
    ----------
    out_dir : Path
        The campaign's directory (its ``episodes`` partitions and ``campaign.json``).

    Returns
    -------
    columns : dict
        Column name -> numpy array, one value a row (a law on an episode).
    manifest : dict
        The campaign's manifest, as ``campaign.json`` holds it ({} without one).

    Raises
    ------
    mavaug.campaign.store.CampaignError
        One line naming a damaged partition or manifest, or the earlier layout.
    """
    table = store.read_table(out_dir)
    cols = {k: np.asarray(table.column(k).to_pylist()) for k in table.column_names}
    return cols, store.read_manifest(out_dir) or {}


def summarise(cols: dict, laws: list[str]) -> dict:
    """The summary (see the module docstring) of a table's columns.

    Parameters
    ----------
    cols : dict
        The table's columns (:func:`load`).
    laws : list of str
        The campaign's laws, in its order.

    Returns
    -------
    dict
        ``episodes`` and per law its runs, losses of control with their 95 % Wilson interval, the
        shares of runs whose bounds and limits held, the flags and the indicators' quantiles.
    """
    from scipy.stats import binomtest

    out = {"episodes": int(len(np.unique(cols["episode"]))), "laws": {}}
    law_col = cols["law"]
    sel = {k: law_col == k for k in laws}
    ep_off = cols["episode"][sel[OFF_LAW]] if OFF_LAW in sel else None
    for k in laws:
        m = sel[k]
        n = int(m.sum())
        lost = int(cols["lost_control"][m].sum())
        ci = binomtest(lost, n).proportion_ci(0.95, method="wilson") if n else None
        row = {"runs": n, "lost_control": lost, "rate": lost / n if n else math.nan,
               "ci95": [float(ci.low), float(ci.high)] if ci else [math.nan, math.nan],
               "bounds_held_share": float(cols["bounds_held"][m].mean()) if n else math.nan,
               "limit_held_share": float(cols["limit_held"][m].mean()) if n else math.nan,
               "faults_latched": int(cols["fault_latched"][m].sum()),
               "nonfinite_values": int(cols["nonfinite_values"][m].sum())
               if "nonfinite_values" in cols else 0,
               "indicators": {c: _q(cols[c][m]) for c in INDICATORS}}
        if "flag_text" in cols:          # a table written before the flags has no flag columns
            row["flags"] = flag_counts(cols, m)
        if k != OFF_LAW and ep_off is not None and n:
            assert np.array_equal(cols["episode"][m], ep_off)   # sorted by episode, then law
            row["vs_off"] = {c: _q(cols[c][m] - cols[c][sel[OFF_LAW]]) for c in INDICATORS}
        out["laws"][k] = row
    if "vehicle" in cols:
        out["fleet"] = fleet_summary(cols, laws)
    return out


def fleet_summary(cols: dict, laws: list[str]) -> dict:
    """A campaign over vehicles, per vehicle and baseline: per law its runs, losses of
    control, flagged runs and the average error's p50 and p95 (deg).

    Parameters
    ----------
    cols : dict
        The table's columns (:func:`load`), with ``vehicle`` and ``baseline``.
    laws : list of str
        The campaign's laws, in its order.

    Returns
    -------
    dict
        ``"vehicle baseline"`` -> law -> {runs, lost_control, flagged, avg_p50, avg_p95}.
    """
    out: dict = {}
    pairs = sorted(set(zip(cols["vehicle"].tolist(), cols["baseline"].tolist())))
    for v, b in pairs:
        g = (cols["vehicle"] == v) & (cols["baseline"] == b)
        per = {}
        for k in laws:
            m = g & (cols["law"] == k)
            avg = cols["avg_error_deg"][m]
            per[k] = {"runs": int(m.sum()), "lost_control": int(cols["lost_control"][m].sum()),
                      "flagged": int((cols["flag_text"][m] != "").sum())
                      if "flag_text" in cols else 0,
                      "avg_p50": float(np.percentile(avg, 50)) if len(avg) else math.nan,
                      "avg_p95": float(np.percentile(avg, 95)) if len(avg) else math.nan}
        out[f"{v} {b}"] = per
    return out


def _fleet_lines(s: dict) -> list[str]:
    """The per-vehicle-and-baseline lines of a campaign over vehicles (none otherwise)."""
    if "fleet" not in s:
        return []
    L = ["By vehicle and baseline: avg_error_deg p50 / p95 (deg), losses of control, flagged "
         "runs:"]
    for name, per in s["fleet"].items():
        n = next(iter(per.values()))["runs"]
        cells = "  |  ".join(f"{k} {r['avg_p50']:.3f} / {r['avg_p95']:.3f}, lost "
                             f"{r['lost_control']}, flagged {r['flagged']}"
                             for k, r in per.items())
        L.append(f"  {name:<20} {n:>6} ep.  {cells}")
    return L + [""]


def flag_counts(cols: dict, m: np.ndarray) -> dict:
    """The flagged runs among the rows ``m``: ``runs`` (those with the flag columns: a
    campaign resumed from a partition written before them has rows without), ``flagged`` (any
    flag), ``on_bound`` (some estimate on its bound above ``flags.SHARE_MAX`` of the window),
    ``ua_saturated``, ``chatter``, and ``estimates``: how many of the on-bound runs each
    estimate was the worst in (``"sigma (pitch)"`` -> count, most first).

    Parameters
    ----------
    cols : dict
        The table's columns (:func:`load`).
    m : numpy.ndarray of bool
        The rows (one law's).

    Returns
    -------
    dict
        The counts named above.
    """
    m = m & np.array([v is not None for v in cols["flag_text"]], dtype=bool)
    on = np.asarray(cols["bound_share"][m], dtype=float) > flags.SHARE_MAX
    sat = np.asarray(cols["ua_saturated_share"][m], dtype=float) > flags.SHARE_MAX
    names, counts = np.unique(cols["bound_estimate"][m][on], return_counts=True)
    order = sorted(zip(names.tolist(), counts.tolist()), key=lambda x: (-x[1], x[0]))
    return {"runs": int(m.sum()), "flagged": int(np.sum(cols["flag_text"][m] != "")),
            "on_bound": int(on.sum()),
            "ua_saturated": int(sat.sum()),
            "chatter": int(np.sum(cols["chatter"][m] == True)),  # noqa: E712 (object arrays)
            "estimates": dict(order)}


def _flag_lines(s: dict) -> list[str]:
    """The flag counts per law, one line each (none for a table without the flag columns)."""
    if not any("flags" in r for r in s["laws"].values()):
        return []
    L = [f"Flags (mavaug/flags.py; a share of the window after the first fault above "
         f"{100 * flags.SHARE_MAX:g} %):"]
    for k, r in s["laws"].items():
        f = r["flags"]
        named = ", ".join(f"{e} {c}" for e, c in f["estimates"].items())
        L.append(f"  {k:<5} {f['flagged']:>7} / {f['runs']:<7} runs flagged: on its bound "
                 f"{f['on_bound']}{f' ({named})' if named else ''}, u_a saturated "
                 f"{f['ua_saturated']}, chatter {f['chatter']}")
    return L + [""]


def format_summary(s: dict) -> str:
    """The summary as text.

    Parameters
    ----------
    s : dict
        A :func:`summarise` dict.

    Returns
    -------
    str
        ``mavaug campaign report``'s lines (%, deg, s).
    """
    L = [f"{s['episodes']} episodes", "",
         "Loss of control (abs(theta) or abs(theta - theta_desired) above its limit at any "
         "tick of the episode), 95 % Wilson interval:"]
    for k, r in s["laws"].items():
        lo, hi = r["ci95"]
        bh, lh = 100 * r["bounds_held_share"], 100 * r["limit_held_share"]
        L.append(f"  {k:<5} {r['lost_control']:>7} / {r['runs']:<7} = {100 * r['rate']:7.3f} %  "
                 f"[{100 * lo:.3f}, {100 * hi:.3f}] %   bounds held {bh:.2f} %, "
                 f"limits held {lh:.2f} %, latched {r['faults_latched']}")
    L.append("")
    L += _flag_lines(s)
    L += _fleet_lines(s)
    hdr = "".join(f"{'p' + str(p):>9}" for p in QUANTILES)
    for c, (what, unit) in INDICATORS.items():
        L.append(f"{c}: {what}, {unit}")
        L.append(f"  {'law':<13}{hdr}")
        for k, r in s["laws"].items():
            L.append(f"  {k:<13}" + "".join(f"{r['indicators'][c][f'p{p}']:>9.3f}"
                                           for p in QUANTILES))
        for k, r in s["laws"].items():
            if "vs_off" in r:
                L.append(f"  {k + ' - off':<13}" + "".join(f"{r['vs_off'][c][f'p{p}']:>9.3f}"
                                                         for p in QUANTILES))
    return "\n".join(L)


def criteria(s: dict) -> list[tuple[str, bool]]:
    """The pass criteria on a :func:`summarise` dict, as (statement, holds): for every law the
    bounds held (an adaptive law's), the limits held and no non-finite value, on every tick of
    every run; for each adaptive law a loss-of-control rate no higher than ``off``'s and a
    median average error below it.

    Parameters
    ----------
    s : dict
        A :func:`summarise` dict.

    Returns
    -------
    list of (str, bool)
        Each criterion and whether it holds.
    """
    laws = s["laws"]
    out = []
    for k, r in laws.items():
        if k != OFF_LAW:
            out.append((f"{k}: every estimate inside its projection bound on every tick",
                        r["bounds_held_share"] == 1.0))
        out.append((f"{k}: |u_a| and the command inside their limits on every tick",
                    r["limit_held_share"] == 1.0))
        out.append((f"{k}: 0 non-finite values", r["nonfinite_values"] == 0))
    off = laws.get(OFF_LAW)
    for k, r in laws.items():
        if k == OFF_LAW or off is None:
            continue
        out.append((f"{k}: loss-of-control rate {100 * r['rate']:.2f} % <= off "
                    f"{100 * off['rate']:.2f} %", r["rate"] <= off["rate"]))
        med, med_off = (x["indicators"]["avg_error_deg"]["p50"] for x in (r, off))
        out.append((f"{k}: median average error {med:.3f} deg < off {med_off:.3f} deg",
                    med < med_off))
    return out


def worst_episodes(cols: dict, laws: list[str], n: int = WORST) -> list[int]:
    """The ``n`` episodes with the largest peak error of any adaptive law (off if alone).

    Parameters
    ----------
    cols : dict
        The table's columns (:func:`load`).
    laws : list of str
        The campaign's laws, in its order.
    n : int
        How many.

    Returns
    -------
    list of int
        The episodes, worst first.
    """
    adaptive = [k for k in laws if k != OFF_LAW] or [OFF_LAW]
    m = np.isin(cols["law"], adaptive)
    peak: dict = {}
    for e, v in zip(cols["episode"][m], cols["max_error_deg"][m]):
        v = float(v) if np.isfinite(v) else math.inf
        peak[int(e)] = max(peak.get(int(e), -math.inf), v)
    return sorted(peak, key=lambda e: (-peak[e], e))[:n]


def report(out_dir: Path, plots: bool = True) -> dict:
    """Summarise ``out_dir``, draw its figures and write the worst episodes' scenario files
    (into ``out_dir/worst/``); return the summary with the paths written.

    Parameters
    ----------
    out_dir : Path
        The campaign's directory.
    plots : bool
        Draw the figures.

    Returns
    -------
    dict
        The :func:`summarise` dict with ``worst``, ``lost``, ``figures`` and ``replays``.

    Raises
    ------
    mavaug.campaign.store.CampaignError
        A damaged partition or manifest, or the earlier layout.
    """
    out_dir = Path(out_dir)
    cols, man = load(out_dir)
    laws = man.get("laws") or sorted(set(cols["law"].tolist()))
    s = summarise(cols, laws)
    s["worst"] = worst_episodes(cols, laws)
    s["figures"] = [str(p) for p in figures(cols, laws, s["worst"], out_dir)] if plots else []
    s["replays"] = []
    lost = cols["lost_control"].astype(bool)
    s["lost"] = sorted({int(e) for e in cols["episode"][lost]})
    if "spec" in man:
        spec = spec_from_dict(man["spec"], str(out_dir / store.MANIFEST))
        s["replays"] = [str(write_replay(spec, e, out_dir / "worst", episode_rows(cols, e)))
                        for e in s["worst"]]
    return s


def episode_rows(cols: dict, episode: int) -> list[dict]:
    """The table's rows of ``episode`` (one per law) as dicts.

    Parameters
    ----------
    cols : dict
        The table's columns (:func:`load`).
    episode : int
        The episode.

    Returns
    -------
    list of dict
        Column name -> plain value.
    """
    idx = np.flatnonzero(cols["episode"] == episode)
    return [{k: v[i].item() if hasattr(v[i], "item") else v[i] for k, v in cols.items()}
            for i in idx]
