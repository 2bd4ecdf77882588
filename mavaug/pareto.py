"""The Pareto chart of paper-load: peak and average error against the delay margin, per filter.

Each point is one law setting flown on paper-load (the load on the arm, :mod:`mavaug.study`):
its maximum and average error after the load (against the desired response, as Tables 1-2) and
the delay margin of the disturbed loop (:func:`mavaug.analysis.delay_margin.delay_margin`). The
families:

=============  ================================================================  ==========
family         knob                                                              unit
=============  ================================================================  ==========
``l1``         L1 with the paper's C(s) = K lam / (s + K lam), over K            1/s
``l1-order2``  L1 with C(s) = (K lam)^2 / (s + K lam)^2 (filter_order = 2)        1/s
``l1-lead``    L1 with C(s) = K lam (tau_l s + 1) / ((s + K lam)(tau_f s + 1))   1/s
               (filter_shape = "lead", the law file's tau_l, tau_f or LEAD_X_ACT)
``mrac``       the MRAC (mrac_observer) over its observer gain l_gain_x_act       - (L tau_act)
=============  ================================================================  ==========

beside the oracle floor (:mod:`mavaug.oracle`), the baseline's delay margin and the paper's
Tables 1-3. Every L1 point carries its certificate (:func:`mavaug.analysis.certificate.certify`:
Eq. 28 at every corner of the bounds, and the small-gain form). The knee of a family is its
point of least peak error among those whose margin is at least :data:`KNEE_MARGIN` of the
baseline's and whose certificate (Eq. 28) holds (docs/PARETO.md).

Run time: one delay margin is about 10 runs of paper-load's 6 s (about 3 s on one core); the
points are spread over a process pool (:func:`mavaug.study._pool_map`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from mavaug import engine, metrics, oracle, study
from mavaug.analysis.delay_margin import delay_margin
from mavaug.config import ScenarioSource, law_for, load_scenario
from mavaug.laws import OFF_LAW
from mavaug.laws.l1 import with_filter_k

SCENARIO = "paper-load"
#: K (1/s) of the paper's first-order C(s); the law file's K (22.2 on the test-bed) is added
KS_ORDER1 = (10.0, 15.0, 20.0, 30.0, 40.0, 60.0, 80.0, 120.0)
#: K (1/s) of the second-order C(s) (its bandwidth is 0.64 K: two stages of K)
KS_ORDER2 = (20.0, 30.0, 40.0, 45.0, 50.0, 60.0, 80.0, 120.0, 160.0, 240.0)
#: K (1/s) of the lead C(s) (filter_shape = "lead"; its knee on paper-load is 18)
KS_LEAD = (10.0, 14.0, 16.0, 18.0, 20.0, 25.0, 30.0, 40.0, 60.0, 80.0, 120.0)
#: the lead family's zero and pole (filter_lead_x_act, filter_tau_f_x_act) when the law file's
#: C(s) is not a lead (then its own): the knee of docs/PARETO.md
LEAD_X_ACT = (0.4, 0.05)
#: each L1 family's C(s), the settings it replaces in the law file's
SHAPES = {"l1": {"filter_shape": "poles", "filter_order": 1},
          "l1-order2": {"filter_shape": "poles", "filter_order": 2},
          "l1-lead": {"filter_shape": "lead", "filter_order": 1}}
#: the MRAC's observer gain L tau_act (the shipped -1.8 among them)
MRAC_L_X_ACT = (-0.36, -0.9, -1.8, -3.6, -7.2)
#: largest extra delay the bisection tries first, s (the baseline's margin is 24.5 ms on
#: paper-load), and how far the bracket may double while that is stable (quad-450's baseline:
#: 52.5 ms), s
HI_S = 0.05
HI_MAX_S = 0.4
#: the knee's margin, a fraction of the baseline's
KNEE_MARGIN = 2.0 / 3.0
#: the aims at the knee, multiples of the floor
AIM_PEAK, AIM_AVG = 2.5, 4.0
FAMILIES = ("l1", "l1-order2", "l1-lead", "mrac")


@dataclass(frozen=True)
class Point:
    """One law setting on paper-load: knob, indicators (s, deg), delay margin (s), certificate."""

    family: str
    knob: float               # K (1/s) for L1, l_gain_x_act for the MRAC
    shipped: bool
    reaction_s: float
    max_error_deg: float
    avg_error_deg: float
    delay_margin_s: float
    capped: bool
    eq28_holds: bool | None = None       # None: not an L1 point
    eq28_max_real_1_s: float | None = None
    small_gain: float | None = None      # with the actuator, worst of lam = 1 and its lower end

    def as_dict(self) -> dict:
        """The point as plain types.

        Returns
        -------
        dict
            Every field by name (s, deg, 1/s).
        """
        return dataclasses.asdict(self)


def _law_file(sc, family: str, knob: float | None):
    if family == "mrac":
        lf = law_for("mrac", sc)
        if knob is not None:
            lf = dataclasses.replace(lf, law=dataclasses.replace(lf.law, l_gain_x_act=knob))
        return lf
    lf = law_for("l1", sc)
    law = lf.law
    if family == "l1-lead" and l1_family(law) != "l1-lead":
        law = dataclasses.replace(law, filter_lead_x_act=LEAD_X_ACT[0],
                                  filter_tau_f_x_act=LEAD_X_ACT[1])
    law = dataclasses.replace(law, **SHAPES[family])
    if knob is not None:
        law = with_filter_k(law, sc.nominal, knob)
    return dataclasses.replace(lf, law=law)


def l1_family(law) -> str:
    """The family of an L1 law's C(s): ``l1-lead``, ``l1-order2`` or ``l1``.

    Parameters
    ----------
    law : L1Settings
        The law's settings.

    Returns
    -------
    str
        The family's name.
    """
    if law.filter_shape == "lead":
        return "l1-lead"
    return "l1-order2" if law.filter_order == 2 else "l1"


def _point_job(args) -> dict:
    """One point: (scenario name or :class:`~mavaug.config.ScenarioSource`, family, knob or None
    for the law file's own setting) -> Point.as_dict."""
    name, family, knob = args
    sc = load_scenario(name)
    lf = _law_file(sc, family, knob)
    des = engine.run(sc, law_for(OFF_LAW, sc), events=False, record=False)
    r = engine.run(sc, lf, record=False)
    c = sc.config
    row = metrics.indicators(r.t_s, r.theta_rad, des.theta_rad, c.disturbance_t_s, c.window_s)
    dm = delay_margin(sc, lf, hi_s=HI_S, hi_max_s=HI_MAX_S)
    cert = {}
    if family != "mrac":
        from mavaug.analysis.certificate import certify   # scipy.signal: imported when needed
        ce = certify(lf.law, sc.nominal)
        cert = {"eq28_holds": ce.eq28_holds, "eq28_max_real_1_s": ce.eq28_max_real_1_s,
                "small_gain": max(ce.small_gain_actuator, ce.small_gain_actuator_lam_lo)}
        knob = ce.k_filter_1_s
    elif knob is None:
        knob = lf.law.l_gain_x_act
    # a filter not shipped: its point at the shipped k_filter_x_act is one more K
    shipped = args[2] is None and family in ("mrac", l1_family(law_for("l1", sc).law))
    return Point(family=family, knob=knob, shipped=shipped,
                 reaction_s=row.reaction_s, max_error_deg=row.max_error_deg,
                 avg_error_deg=row.avg_error_deg, delay_margin_s=dm.margin_s,
                 capped=dm.capped, **cert).as_dict()


def _reference_job(args) -> dict:
    """The floor (the oracle's row) or the baseline's delay margin, s."""
    name, what = args
    sc = load_scenario(name)
    off = law_for(OFF_LAW, sc)
    if what == "baseline":
        return {"baseline_margin_s": delay_margin(sc, off, hi_s=HI_S,
                                                  hi_max_s=HI_MAX_S).margin_s}
    des = engine.run(sc, off, events=False, record=False)
    o = oracle.run(sc, off, record=False)
    c = sc.config
    row = metrics.indicators(o.t_s, o.theta_rad, des.theta_rad, c.disturbance_t_s, c.window_s)
    return {"floor": row.as_dict()}


@dataclass
class Chart:
    """The chart's points, the floor (deg, s), the baseline's margin (s) and the knees;
    ``source``: what paper-load was loaded with, when its vehicle or a law file was replaced
    (None: its own files)."""

    points: list[dict]
    floor: dict
    baseline_margin_s: float
    knees: dict
    source: ScenarioSource | None = None

    def as_dict(self) -> dict:
        """The chart as ``mavaug pareto --json`` prints it.

        Returns
        -------
        dict
            The scenario (and the files that replaced its own), the points, the floor, the
            baseline's margin (s), the knee rule, the knees and the paper's figures.
        """
        extra = {} if self.source is None else {"inputs": self.source.inputs()}
        return {"scenario": SCENARIO, **extra, "points": self.points, "floor": self.floor,
                "baseline_margin_s": self.baseline_margin_s,
                "knee_margin_fraction": KNEE_MARGIN, "aim_peak_x_floor": AIM_PEAK,
                "aim_avg_x_floor": AIM_AVG, "knees": self.knees,
                "paper": {"mrac": study.PAPER_MRAC.as_dict(), "l1": study.PAPER_L1.as_dict(),
                          "table3": study.PAPER_TABLE3}}


def label(ch: Chart) -> str:
    """What the chart was flown on: ``paper-load``, and the vehicle and law files that replaced
    its own (file names).

    Parameters
    ----------
    ch : Chart
        A flown chart.

    Returns
    -------
    str
        The label.
    """
    return SCENARIO if ch.source is None else f"{SCENARIO}, {ch.source.label()}"


def with_multiples(p: dict, floor: dict, baseline_margin_s: float) -> dict:
    """``p`` with its peak and average as multiples of the floor's and its margin as a fraction
    of the baseline's.

    Parameters
    ----------
    p : dict
        A point (``max_error_deg``, ``avg_error_deg``, ``delay_margin_s``).
    floor : dict
        The oracle's indicators.
    baseline_margin_s : float
        The baseline's delay margin, s.

    Returns
    -------
    dict
        ``p`` with ``peak_x_floor``, ``avg_x_floor`` and ``margin_x_baseline``.
    """
    return {**p, "peak_x_floor": p["max_error_deg"] / floor["max_error_deg"],
            "avg_x_floor": p["avg_error_deg"] / floor["avg_error_deg"],
            "margin_x_baseline": p["delay_margin_s"] / baseline_margin_s}


def knee(points: list[dict], family: str, baseline_margin_s: float) -> dict | None:
    """The family's knee: of its points with delay margin >= KNEE_MARGIN of the baseline's and
    (L1) Eq. 28 holding, the one of least peak error (ties: least average); None if none.

    Parameters
    ----------
    points : list of dict
        The chart's points.
    family : str
        A family of :data:`FAMILIES`.
    baseline_margin_s : float
        The baseline's delay margin, s.

    Returns
    -------
    dict or None
        The knee's point.
    """
    ok = [p for p in points if p["family"] == family
          and p["delay_margin_s"] >= KNEE_MARGIN * baseline_margin_s - 1e-12
          and p["eq28_holds"] is not False]
    if not ok:
        return None
    return min(ok, key=lambda p: (p["max_error_deg"], p["avg_error_deg"]))


def jobs(name: str | ScenarioSource = SCENARIO, ks1=KS_ORDER1, ks2=KS_ORDER2,
         mrac=MRAC_L_X_ACT, ks_lead=KS_LEAD) -> list:
    """The point jobs: each family over its knob, and each at the law file's knob (None).

    Parameters
    ----------
    name : str or ScenarioSource
        The scenario.
    ks1, ks2, ks_lead : sequence of float
        The K grid (1/s) of the first-order, second-order and lead C(s).
    mrac : sequence of float
        MRAC's ``l_gain_x_act`` grid (-1.8, the shipped value, is flown once).

    Returns
    -------
    list of tuple
        (scenario, family, knob or None) per point.
    """
    out = [(name, f, None) for f in FAMILIES]
    out += [(name, "l1", k) for k in ks1] + [(name, "l1-order2", k) for k in ks2]
    out += [(name, "l1-lead", k) for k in ks_lead]
    out += [(name, "mrac", v) for v in mrac if v != -1.8]
    return out


def chart(name: str | ScenarioSource = SCENARIO, workers: int = 2, progress=None,
          ks1=KS_ORDER1, ks2=KS_ORDER2, mrac=MRAC_L_X_ACT, ks_lead=KS_LEAD) -> Chart:
    """Fly every point and the references on ``name`` (a scenario name or path, or a
    :class:`~mavaug.config.ScenarioSource`: the workers reload it with its vehicle and law
    files); the knees.

    ``progress`` is called once per finished job (``len(jobs(...)) + 2`` in all).

    Parameters
    ----------
    name : str or ScenarioSource
        The scenario.
    workers : int
        Processes.
    progress : callable, optional
        Called with 1 per finished job.
    ks1, ks2, ks_lead, mrac : sequence of float
        The grids, as :func:`jobs` takes them.

    Returns
    -------
    Chart
        The points with their multiples, the floor, the baseline's margin (s) and the knees.
    """
    refs = study._pool_map(_reference_job, [(name, "baseline"), (name, "floor")], workers,
                           progress)
    base = refs[0]["baseline_margin_s"]
    floor = refs[1]["floor"]
    pts = study._pool_map(_point_job, jobs(name, ks1, ks2, mrac, ks_lead), workers, progress)
    pts = sorted((with_multiples(p, floor, base) for p in pts),
                 key=lambda p: (FAMILIES.index(p["family"]), p["knob"]))
    knees = {f: knee(pts, f, base) for f in FAMILIES}
    src = name if isinstance(name, ScenarioSource) and name.replaced else None
    return Chart(points=pts, floor=floor, baseline_margin_s=base, knees=knees, source=src)


def plot(path, ch: Chart) -> None:
    """The two panels (peak, average, as multiples of the floor, against the margin as a
    fraction of the baseline's) into ``path``.

    Parameters
    ----------
    path : str or Path
        The figure to write.
    ch : Chart
        A flown chart.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    style = {"l1": ("C0", "o", "L1, C(s) = K lam / (s + K lam), over K"),
             "l1-order2": ("C1", "s", "L1, C(s) = (K lam)^2 / (s + K lam)^2, over K"),
             "l1-lead": ("C5", "D", "L1, C(s) = K lam (tau_l s + 1) / ((s + K lam)(tau_f s + 1)),"
                         " over K"),
             "mrac": ("C2", "^", "MRAC over l_gain_x_act")}
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2))
    base = ch.baseline_margin_s
    paper = {"l1": study.PAPER_L1, "mrac": study.PAPER_MRAC}
    for ax, key, yk, aim in ((axes[0], "max_error_deg", "peak_x_floor", AIM_PEAK),
                             (axes[1], "avg_error_deg", "avg_x_floor", AIM_AVG)):
        for fam in FAMILIES:
            col, mk, lab = style[fam]
            pts = [p for p in ch.points if p["family"] == fam]
            pts.sort(key=lambda p: p["margin_x_baseline"])
            ax.plot([p["margin_x_baseline"] for p in pts], [p[yk] for p in pts], "-", color=col,
                    marker=mk, label=lab)
            for p in pts:
                if p["eq28_holds"] is False:
                    ax.plot(p["margin_x_baseline"], p[yk], "x", color="k", ms=10)
                if p["shipped"]:
                    ax.plot(p["margin_x_baseline"], p[yk], marker=mk, ms=14, mfc="none",
                            color=col)
                txt = f"{p['knob']:.3g}"
                ax.annotate(txt, (p["margin_x_baseline"], p[yk]), fontsize=7,
                            xytext=(3, 3), textcoords="offset points")
            k = ch.knees.get(fam)
            if k is not None:
                ax.plot(k["margin_x_baseline"], k[yk], "*", color=col, ms=16, mec="k")
        ax.axhline(1.0, color="k", lw=1.2, label="oracle floor")
        ax.axhline(aim, color="gray", ls=":",
                   label=f"aim: peak {AIM_PEAK:g}x, average {AIM_AVG:g}x the floor")
        ax.axvline(1.0, color="k", ls="--", lw=0.8, label=f"baseline's margin {base * 1e3:.1f} ms")
        ax.axvline(KNEE_MARGIN, color="gray", ls="--", lw=0.8, label="2/3 of the baseline's")
        fl = ch.floor[key]
        # the paper's points: L1 at its Table 3 margin over its baseline's; the paper gives no
        # MRAC margin (a horizontal line)
        t3 = study.PAPER_TABLE3
        ax.plot(t3["l1_nominal_case_s"] / t3["baseline_s"], getattr(paper["l1"], key) / fl, "P",
                color="C3", ms=11, label="the paper's L1 (Tables 2-3)")
        ax.axhline(getattr(paper["mrac"], key) / fl, color="C4", ls="-.", lw=1,
                   label="the paper's MRAC (Table 1; no margin given)")
        ax.set_xlabel("delay margin / the baseline's")
        ax.set_ylabel(f"{'peak' if yk == 'peak_x_floor' else 'average'} error / the floor's "
                      f"({fl:.3f} deg)")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_title(f"{label(ch)}: peak error against delay margin")
    axes[1].set_title(f"{label(ch)}: average error against delay margin")
    axes[1].legend(fontsize=7, loc="upper left")
    fig.text(0.5, 0.005, "labels: K (1/s) or l_gain_x_act; ringed: shipped; x: Eq. 28 fails; "
             "star: the knee (margin >= 2/3 of the baseline's, certificate holding)",
             ha="center", fontsize=8)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
