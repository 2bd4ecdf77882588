"""mavaug tune: a law fitted to one vehicle, chosen on a grid and checked three ways.

The law's settings are already stated so that they fit any vehicle (mavaug/laws/settings.py);
what is left to choose for a given vehicle is how hard to push, one knob per law:

- L1: ``k_filter_x_act``, the filter C(s)'s bandwidth against the actuator's (performance and
  robustness trade on it alone; the adaptation rates leave the peak where it is);
- MRAC: a factor on its three adaptation bandwidths (theta_sigma, theta_omega, theta_ub) together,
  the observer and the shape of the shipped file kept.

Each candidate on the grid (multiples of the shipped value, :data:`GRID`) is checked on the
vehicle's own model (the vehicle file: inertia, damping, motor lag, delay, tick and baseline):

1. the preflight (:func:`mavaug.analysis.preflight.preflight`): the discrete adaptation stable at
   the tick with a factor 2 on Gamma, and for L1 the certificate's Eq. 28 on every axis;
2. the delay margin (:func:`mavaug.analysis.delay_margin.delay_margin_for`, on pitch) at least
   MARGIN_FRACTION (2/3) of the baseline's;
3. the discrete check again at the tick (part of 1; reported on its own line).

and flown against the family's faults (mavaug/family.py: a load of 10 % of the weight at half an
arm and a 20 % thrust loss on one motor, after a 5 deg roll+pitch step), its average error
against the baseline alone's. The choice is the strongest candidate that passes every check;
the table shows what the others gave up or broke.

The result is a law file: the shipped file (or the law file the tuning started from,
``law_file``) with the knob set, and a header stating the vehicle, the checks and the figures of
the choice.
"""

from __future__ import annotations

import dataclasses
import math
import re
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mavaug import engine
from mavaug import family
from mavaug.analysis.delay_margin import delay_margin_for
from mavaug.analysis.preflight import preflight, with_bandwidths_scaled
from mavaug.config import CONFIG_DIR, ConfigError, LawFile, as_off, law_for, load_law, load_vehicle

#: the candidates, as multiples of the shipped knob
GRID = (0.25, 0.35, 0.5, 0.7, 0.85, 1.0, 1.2, 1.5, 2.0)
#: the delay margin a choice keeps, as a fraction of the baseline's
MARGIN_FRACTION = 2.0 / 3.0
#: the faults a candidate is flown against (mavaug/family.py)
FAULTS = ("load", "thrust-loss")
TUNED_LAWS = ("l1", "mrac")


@dataclass(frozen=True)
class Candidate:
    """One point of the grid: the knob, its checks and its figures."""

    scale: float                      # multiple of the shipped knob
    knob: float                       # the law file's value (k_filter_x_act, or the factor)
    preflight_ok: bool
    preflight_lines: tuple[str, ...]
    discrete_spare: float             # the smallest factor on Gamma left to the limit
    eq28_worst_1_s: float             # the certificate's worst pole (nan for the MRAC)
    margin_s: float
    margin_ratio: float               # against the baseline's
    error_cut: dict = field(default_factory=dict)   # fault -> off / on average error

    @property
    def margin_ok(self) -> bool:
        return self.margin_ratio >= MARGIN_FRACTION

    @property
    def ok(self) -> bool:
        return self.preflight_ok and self.margin_ok

    def as_dict(self) -> dict:
        """The candidate as plain types (``--json``).

        Returns
        -------
        dict
            Its fields (margins s, error cuts as factors), ``margin_ok``, ``ok`` and the
            preflight's lines.
        """
        d = dataclasses.asdict(self)
        d.update(margin_ok=self.margin_ok, ok=self.ok, preflight_lines=list(self.preflight_lines))
        return d


@dataclass(frozen=True)
class Tuning:
    """What :func:`tune` found: the grid, the baseline's margin and the choice (None: none
    passes)."""

    law: str
    vehicle: str
    knob_name: str
    baseline_margin_s: float
    off_error_deg: dict
    candidates: tuple[Candidate, ...]
    chosen: Candidate | None
    law_file: LawFile | None
    #: the law file the grid started from (None: configs/<law>.toml, the shipped one)
    base_law_path: str | None = None

    def as_dict(self) -> dict:
        """The tuning as plain types (``mavaug tune --json``).

        Returns
        -------
        dict
            The law, its starting file if not the shipped one, the vehicle, the knob, the
            baseline's margin (s), the grid and the choice (None: none passes).
        """
        start = {} if self.base_law_path is None else {"law_file": self.base_law_path}
        return {"law": self.law, **start, "vehicle": self.vehicle, "knob": self.knob_name,
                "baseline_margin_s": self.baseline_margin_s,
                "margin_fraction": MARGIN_FRACTION, "off_error_deg": self.off_error_deg,
                "candidates": [c.as_dict() for c in self.candidates],
                "chosen": None if self.chosen is None else self.chosen.as_dict()}


def knob_name(law: str) -> str:
    """The law file key ``mavaug tune`` turns for ``law``.

    Parameters
    ----------
    law : str
        A registered law name.

    Returns
    -------
    str
        ``law.k_filter_x_act`` for L1, else the factor on every adaptation bandwidth.
    """
    return "law.k_filter_x_act" if law == "l1" else "law.adaptation_x_act (factor on all)"


def base_law(law: str, path=None) -> LawFile:
    """The law file a tuning starts from: ``path``, else the shipped ``configs/<law>.toml``.

    Parameters
    ----------
    law : str
        A registered law name.
    path : str or Path, optional
        A law file to start from instead of the shipped one.

    Returns
    -------
    LawFile
        The law and augmenter settings.

    Raises
    ------
    ConfigError
        The file does not load.
    """
    return law_for(law) if path is None else load_law(path)


def candidate_law(law: str, scale: float, path=None) -> LawFile:
    """The law of ``law`` (the file ``path``, else the shipped one) with its knob at ``scale``
    times the file's value.

    Parameters
    ----------
    law : str
        A registered law name.
    scale : float
        The factor on the knob (L1's K in multiples of 1 / tau_act, or every bandwidth), -.
    path : str or Path, optional
        A law file to start from instead of the shipped one.

    Returns
    -------
    LawFile
        The law file with the knob scaled.
    """
    lf = base_law(law, path)
    if law == "l1":
        return dataclasses.replace(lf, law=dataclasses.replace(
            lf.law, k_filter_x_act=lf.law.k_filter_x_act * scale))
    return with_bandwidths_scaled(lf, scale)


def _knob(law: str, scale: float, path=None) -> float:
    return base_law("l1", path).law.k_filter_x_act * scale if law == "l1" else scale


def load_tunable(path) -> tuple[Path, object]:
    """The vehicle file and its config; ConfigError unless it is a 3-DOF vehicle.

    Parameters
    ----------
    path : str or Path
        A vehicle file, by path or by name in ``configs/``.

    Returns
    -------
    path : Path
        The file found.
    vehicle : VehicleConfig
        Its vehicle.

    Raises
    ------
    ConfigError
        The file does not load, or its ``mode`` is not "attitude".
    """
    from mavaug.config import resolve
    p = resolve(path)
    v = load_vehicle(p)
    if v.mode != "attitude":
        raise ConfigError(str(p), "vehicle.mode", v.mode,
                          "mavaug tune flies the 3-DOF family scenario: allowed 'attitude'")
    return p, v


def _desired(path, v) -> np.ndarray:
    sc = family.family_scenario(path, v, "none")
    return engine.run(sc, as_off(law_for("off")), record=False,
                      reference=family.REFERENCE).euler_rad


def _avg_error(path, v, lf, fault, desired) -> float:
    sc = family.family_scenario(path, v, fault)
    r = engine.run(sc, lf, reference=family.REFERENCE)
    return family.indicators(r, desired, vehicle=path.stem, baseline=v.baseline.kind, fault=fault,
                             law=lf.law.kind).avg_error_deg


def _evaluate(job) -> Candidate:
    path, law, scale, base_margin_s, off, law_path = job
    path, v = load_tunable(path)
    lf = candidate_law(law, scale, law_path)
    pf = preflight(lf, v)
    spare = min((a.scale_limit for a in pf.discrete.axes), default=math.inf) \
        if pf.discrete is not None else math.inf
    eq28 = max((c.eq28_max_real_1_s for c in pf.certificates.values()), default=math.nan)
    dm = delay_margin_for(v, lf, axis="pitch").margin_s
    desired = _desired(path, v)
    cut = {f: off[f] / max(_avg_error(path, v, lf, f, desired), 1e-12) for f in FAULTS}
    return Candidate(scale=scale, knob=_knob(law, scale, law_path), preflight_ok=pf.ok,
                     preflight_lines=pf.lines, discrete_spare=spare, eq28_worst_1_s=eq28,
                     margin_s=dm, margin_ratio=dm / base_margin_s, error_cut=cut)


def tune(vehicle_path, law: str = "l1", *, grid=GRID, workers: int = 2,
         law_file=None) -> Tuning:
    """Tune ``law`` for the vehicle file ``vehicle_path`` (module docstring).

    Parameters
    ----------
    vehicle_path : str or Path
        A 3-DOF vehicle file (``mavaug identify --out`` writes one).
    law : {"l1", "mrac"}
    grid : sequence of float
        The candidates, multiples of the shipped knob.
    workers : int
        Processes for the grid (1 = in this process).
    law_file : str or Path, optional
        The law file the candidates start from (its kind must be ``law``); default the shipped
        ``configs/<law>.toml``.

    Returns
    -------
    Tuning
    """
    if law not in TUNED_LAWS:
        raise ConfigError("<tune>", "--law", law, "one of 'l1', 'mrac'")
    law_path = None
    if law_file is not None:
        from mavaug.config import resolve
        law_path = str(resolve(law_file).absolute())
        kind = load_law(law_path).law.kind
        if kind != law:
            raise ConfigError(law_path, "law.kind", kind, f"tuning {law!r}: allowed {law!r}")
    path, v = load_tunable(vehicle_path)
    base = delay_margin_for(v, None, axis="pitch").margin_s
    desired = _desired(path, v)
    off_lf = as_off(law_for("l1"))
    off = {f: _avg_error(path, v, off_lf, f, desired) for f in FAULTS}
    jobs = [(str(path), law, s, base, off, law_path) for s in grid]
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            cands = tuple(ex.map(_evaluate, jobs))
    else:
        cands = tuple(map(_evaluate, jobs))
    passing = [c for c in cands if c.ok]
    chosen = max(passing, key=lambda c: c.scale) if passing else None
    lf = candidate_law(law, chosen.scale, law_path) if chosen is not None else None
    return Tuning(law=law, vehicle=str(path), knob_name=knob_name(law), baseline_margin_s=base,
                  off_error_deg=off, candidates=cands, chosen=chosen, law_file=lf,
                  base_law_path=law_path)


# ---------------------------------------------------------------------------------------------
# output


def format_table(t: Tuning) -> str:
    """The grid as a table, the choice marked, and one line on the trade-off.

    Parameters
    ----------
    t : Tuning
        A finished tuning.

    Returns
    -------
    str
        The lines of ``mavaug tune``'s report (margins in ms, error cuts as factors).
    """
    lines = [f"mavaug tune: {t.law} for {t.vehicle}", f"  knob: {t.knob_name}; baseline delay "
             f"margin {t.baseline_margin_s * 1e3:.1f} ms; a choice keeps >= "
             f"{MARGIN_FRACTION:.3g} of it, passes the preflight (discrete adaptation with a "
             "factor 2 on Gamma; L1: Eq. 28 on every axis)",
             f"  {'':2s}{'knob':>8s} {'x shipped':>9s} {'Gamma spare':>11s} {'Eq.28 1/s':>10s} "
             f"{'margin ms':>9s} {'/ base':>7s} {'load cut':>8s} {'loss cut':>8s}  verdict"]
    for c in t.candidates:
        why = "ok" if c.ok else ", ".join(
            w for w, bad in (("preflight", not c.preflight_ok), ("margin", not c.margin_ok))
            if bad)
        mark = "->" if t.chosen is c else "  "
        lines.append(f"  {mark}{c.knob:8.4g} {c.scale:9.3g} {c.discrete_spare:11.3g} "
                     f"{c.eq28_worst_1_s:10.3g} {c.margin_s * 1e3:9.1f} {c.margin_ratio:7.2f} "
                     f"{c.error_cut['load']:7.2f}x {c.error_cut['thrust-loss']:7.2f}x  {why}")
    lines.append(trade_off(t))
    return "\n".join(lines)


def trade_off(t: Tuning) -> str:
    """One line: what the choice gives, and what the next step up would have cost.

    Parameters
    ----------
    t : Tuning
        A finished tuning.

    Returns
    -------
    str
        The line, indented (it says so when no candidate passes).
    """
    if t.chosen is None:
        return ("  no candidate passes every check: the vehicle's model (inertia, lag, delay, "
                "baseline) leaves no margin for this law; fly it off, or fix the model first")
    c = t.chosen
    up = [x for x in t.candidates if x.scale > c.scale]
    nxt = min(up, key=lambda x: x.scale) if up else None
    s = (f"  chosen {t.knob_name.split(' ')[0]} = {c.knob:.4g}: delay margin "
         f"{c.margin_ratio:.2f} of the baseline's, the load's average error cut "
         f"{c.error_cut['load']:.2f}x, the thrust loss's {c.error_cut['thrust-loss']:.2f}x")
    if nxt is not None:
        s += (f"; the next step ({nxt.knob:.4g}) cuts {nxt.error_cut['load']:.2f}x at a margin "
              f"of {nxt.margin_ratio:.2f}" + ("" if nxt.preflight_ok else
                                              " and fails the preflight"))
    return s


def _set_in_table(src: str, table: str, key: str, value) -> tuple[str, int]:
    """``src`` (TOML text) with ``key = value`` set in the table ``[table]`` alone (a key of
    the same name in another table, e.g. the MRAC's ``theta_ub`` bound, is left), and how many
    lines were set."""
    head = re.search(rf"(?m)^\[{re.escape(table)}\][ \t]*(#.*)?$", src)
    if head is None:
        return src, 0
    nxt = re.compile(r"(?m)^\[").search(src, head.end())
    end = nxt.start() if nxt else len(src)
    body, n = re.subn(rf"(?m)^{re.escape(key)}[ \t]*=.*$", f"{key} = {value!r}",
                      src[head.end():end])
    return src[:head.end()] + body + src[end:], n


def law_file_text(t: Tuning) -> str:
    """The law file of the choice: the file it started from (the shipped one, or
    ``t.base_law_path``) with the knob set, and a header.

    Parameters
    ----------
    t : Tuning
        A finished tuning with a choice.

    Returns
    -------
    str
        The TOML text: the header's comment lines (the checks the choice passed), then the file.

    Raises
    ------
    ConfigError
        The starting file does not state the knob's keys (they are rewritten in place).
    """
    c = t.chosen
    start = Path(t.base_law_path) if t.base_law_path else CONFIG_DIR / f"{t.law}.toml"
    src = start.read_text()
    lf = t.law_file
    table, keys = (("law", {"k_filter_x_act": c.knob}) if t.law == "l1" else
                   ("law.adaptation_x_act", dataclasses.asdict(lf.law.adaptation_x_act)))
    for k, v in keys.items():
        src, n = _set_in_table(src, table, k, v)
        if n == 0:
            raise ConfigError(str(start), f"{table}.{k}", "<not stated>", "mavaug tune --out "
                              "rewrites the knob in place: allowed a law file that states it")
    start_name = str(start) if t.base_law_path else f"configs/{t.law}.toml"
    rest = ("The rest of this file is the shipped one; its comments describe the test-bed."
            if t.base_law_path is None else f"The rest of this file is {start_name}.")
    of = "the shipped value" if t.base_law_path is None else f"the value in {start_name}"
    head = [f"# Written by `mavaug tune {t.vehicle} --law {t.law}` from {start_name}.",
            f"# {t.knob_name} = {c.knob:.6g} ({c.scale:g} x {of}), the strongest "
            "candidate that passes:",
            f"# - preflight: discrete adaptation with {c.discrete_spare:.3g}x to spare on Gamma"
            + ("" if math.isnan(c.eq28_worst_1_s) else
               f"; L1 certificate Eq. 28 worst pole {c.eq28_worst_1_s:.3g} 1/s"),
            f"# - delay margin {c.margin_s * 1e3:.1f} ms = {c.margin_ratio:.2f} of the baseline's "
            f"{t.baseline_margin_s * 1e3:.1f} ms (>= {MARGIN_FRACTION:.3g})",
            f"# - average error after a load cut {c.error_cut['load']:.2f}x, after a 20 % "
            f"thrust loss {c.error_cut['thrust-loss']:.2f}x (mavaug/family.py's faults)",
            f"# {rest}",
            ""]
    return "\n".join(head) + src


def plot(t: Tuning, path) -> None:
    """Margin and error cut against the knob, the 2/3 line and the choice marked.

    Parameters
    ----------
    t : Tuning
        A finished tuning.
    path : str or Path
        The figure to write (a PNG).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    x = [c.knob for c in t.candidates]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(x, [c.margin_ratio for c in t.candidates], "o-", label="delay margin / baseline")
    ax[0].axhline(MARGIN_FRACTION, color="k", ls="--", lw=0.8, label="2/3 of the baseline's")
    for f in FAULTS:
        ax[1].plot(x, [c.error_cut[f] for c in t.candidates], "o-", label=f"{f}: off / on")
    bad = [c for c in t.candidates if not c.preflight_ok]
    if bad:
        ax[0].plot([c.knob for c in bad], [c.margin_ratio for c in bad], "rx", ms=10,
                   label="fails the preflight")
    shipped = _knob(t.law, 1.0, t.base_law_path)
    for a in ax:
        a.set_xlabel(f"{t.knob_name.split(' ')[0]} (-)")
        a.axvline(shipped, color="0.5", ls=":", lw=1.0, label="shipped")
        if t.chosen is not None:
            a.axvline(t.chosen.knob, color="g", lw=1.0, label="chosen")
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    ax[0].set_ylabel("delay margin / baseline's (-)")
    ax[1].set_ylabel("average error cut, off / on (-)")
    fig.suptitle(f"mavaug tune: {t.law} on {Path(t.vehicle).stem}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
