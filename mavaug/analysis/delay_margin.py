"""Time-delay margin by bisection on an extra input delay injected at the plant.

Resolution: the plant applies its input delay (the vehicle's own plus the extra one) as a FIFO
of whole physics steps, the total rounded to the nearest step (``sitl_plant/sim.py``). A delay
between two steps is therefore one of them, and the bisection runs on whole physics steps: the
margin is reported at that resolution (``tol_s``, 0.5 ms at 2 kHz), the smallest unstable
multiple of the step with the largest stable one beside it.

The instability test judges growth, not residual amplitude. A run with extra delay tau is
**unstable** when either

1. the attitude leaves +-``bound_deg`` of the reference or any signal turns non-finite, or
2. the body-rate deviation from the same run without extra delay,
   dev(t) = omega_tau(t) - omega_0(t) on the scenario's axis, does not decay over the last
   ``window_s`` of the run: that span is cut into ``n_windows`` windows, each window's linear
   trend is removed (the slow parts both runs share, integrator wind-down and adaptation, which
   differ only by a slowly decaying offset), and the peak |residual| p_k of each is the envelope
   of the oscillation. The growth rate r (1/s) is the least-squares slope of ln p_k against the
   window centres. Unstable when r > -``min_decay_1_s``, unless every p_k is below
   ``floor_rad_s`` (0.005 rad/s = 0.3 deg/s: the deviation has died out, or is a small cycle
   the delay did not cause: on paper-pulse-thrust-loss the runs at 0 and at 1-2 ms differ by
   a steady 5e-4 rad/s after the last edge), or
3. a p_k is above ``big_rad_s`` (0.5 rad/s, 2 s and more after the last edge): a large
   oscillation, whose slow cycle (its period grows with the delay, 0.5 s and more at 0.05 s)
   windows of 0.5 s cannot resolve. Without this the verdict at large delays is erratic and
   the bisection, which assumes it monotone, can land there.

A loop below its margin rings with an envelope that falls exponentially (r < 0); one at or past
it grows, or is held in a limit cycle by the torque saturation (r ~ 0: the envelope stays). The
threshold min_decay_1_s = 0.2 1/s separates the two with room for the scatter of a limit
cycle's window peaks (|r| < 0.1 1/s on paper-load); a loop that decays more slowly than e^-0.2t
counts as unstable, which errs on the safe side by well under one resolution step on paper-load.
When a reference edge falls inside the final span, the span ends at that edge. tau = 0 is
checked too (dev = 0: stable); if even tau = 0 were unstable, the margin is 0.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from mavaug import engine
from mavaug.config import LawFile, Scenario
from mavaug.metrics import RAD2DEG

#: the nominal run of :func:`delay_margin_for`: a step of the attitude reference on one axis
#: (deg, at s), the run's length (s); long enough for the test's final 2 s window to start
#: 2.5 s after the step, short enough for a bisection of ~10 runs in about a second
NOMINAL_STEP_DEG = 10.0
NOMINAL_STEP_S = 0.5
NOMINAL_DURATION_S = 5.0


@dataclass(frozen=True)
class InstabilityTest:
    """The thresholds of the test (see the module docstring); angles deg, rates rad/s, s."""

    bound_deg: float = 90.0
    window_s: float = 2.0
    n_windows: int = 4
    min_decay_1_s: float = 0.2
    floor_rad_s: float = 0.005
    big_rad_s: float = 0.5


@dataclass(frozen=True)
class DelayMargin:
    """The result: margin_s is the smallest delay found unstable, stable_s the largest found
    stable, both whole multiples of the physics step tol_s (s)."""

    margin_s: float
    stable_s: float
    tol_s: float
    evaluations: int
    law: str
    capped: bool          # True when even the largest delay tried was stable
    growth_at_margin_1_s: float = math.nan
    growth_at_stable_1_s: float = math.nan

    def as_dict(self) -> dict:
        """The result as plain types (``--json``).

        Returns
        -------
        dict
            Every field by name (times s, growth rates 1/s).
        """
        return {"margin_s": self.margin_s, "stable_s": self.stable_s, "tol_s": self.tol_s,
                "evaluations": self.evaluations, "law": self.law, "capped": self.capped,
                "growth_at_margin_1_s": self.growth_at_margin_1_s,
                "growth_at_stable_1_s": self.growth_at_stable_1_s}


def envelope(t_s: np.ndarray, dev: np.ndarray, t_end_s: float,
             test: InstabilityTest = InstabilityTest()) -> tuple[np.ndarray, np.ndarray]:
    """Window centres (s) and detrended peak |dev| per window over [t_end - window_s, t_end].

    Parameters
    ----------
    t_s : numpy.ndarray, shape (n,)
        Sample times, s.
    dev : numpy.ndarray, shape (n,)
        The rate's deviation from the no-delay run, rad/s.
    t_end_s : float
        End of the span, s.
    test : InstabilityTest
        Its ``window_s`` (s) and ``n_windows`` split the span.

    Returns
    -------
    cen : numpy.ndarray
        The centres of the windows with at least 3 samples, s.
    pk : numpy.ndarray
        Each one's peak |dev| about its linear trend, rad/s.
    """
    edges = np.linspace(t_end_s - test.window_s, t_end_s, test.n_windows + 1)
    cen, pk = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        w = (t_s > a) & (t_s <= b)
        if np.count_nonzero(w) < 3:
            continue
        x, y = t_s[w], dev[w]
        c = np.polyfit(x - x[0], y, 1)
        pk.append(float(np.max(np.abs(y - np.polyval(c, x - x[0])))))
        cen.append(0.5 * (a + b))
    return np.array(cen), np.array(pk)


def growth_rate(cen: np.ndarray, pk: np.ndarray) -> float:
    """Least-squares slope of ln(peak) against time, 1/s (-inf when every peak is 0).

    Parameters
    ----------
    cen : numpy.ndarray
        Window centres, s (:func:`envelope`).
    pk : numpy.ndarray
        Their peaks, rad/s.

    Returns
    -------
    float
        The growth rate, 1/s: inf for fewer than 2 peaks or a non-finite one.
    """
    if pk.size < 2 or not np.all(np.isfinite(pk)):
        return math.inf
    if np.max(pk) <= 0.0:
        return -math.inf
    return float(np.polyfit(cen, np.log(np.maximum(pk, 1e-300)), 1)[0])


def growth(res: engine.RunResult, ref0: engine.RunResult,
           test: InstabilityTest = InstabilityTest()) -> tuple[float, float]:
    """(growth rate r in 1/s, largest window peak in rad/s) of dev(t) over the final span.

    Parameters
    ----------
    res : engine.RunResult
        The run with the extra delay.
    ref0 : engine.RunResult
        The same run without it.
    test : InstabilityTest
        The span (``window_s``, s) and its windows.

    Returns
    -------
    rate_1_s : float
        The growth rate r, 1/s (:func:`growth_rate`).
    peak_rad_s : float
        The largest window peak, rad/s (inf without a window).
    """
    ax = res.axis
    dev = res.omega_rad_s[:, ax] - ref0.omega_rad_s[:, ax]
    t = res.t_s
    t_end = float(t[-1])
    # a reference edge inside the final span would excite even a stable loop: end it there
    edges = np.flatnonzero(np.diff(res.theta_ref_rad) != 0.0)
    if edges.size and t[edges[-1]] > t_end - test.window_s:
        t_end = float(t[edges[-1]])
    cen, pk = envelope(t, dev, t_end, test)
    return growth_rate(cen, pk), float(np.max(pk)) if pk.size else math.inf


def is_unstable(res: engine.RunResult, ref0: engine.RunResult,
                test: InstabilityTest = InstabilityTest()) -> bool:
    """Apply the stated instability test to ``res`` against the no-delay run ``ref0``.

    Parameters
    ----------
    res : engine.RunResult
        The run with the extra delay.
    ref0 : engine.RunResult
        The same run without it.
    test : InstabilityTest
        The test's thresholds (angles deg, rates rad/s, times s).

    Returns
    -------
    bool
        True for a non-finite run, an attitude error past ``bound_deg``, a peak past
        ``big_rad_s``, or a peak at or above ``floor_rad_s`` that decays slower than
        ``min_decay_1_s``.
    """
    return _judge(res, ref0, test)[0]


def _judge(res, ref0, test) -> tuple[bool, float]:
    th = res.theta_rad
    if not np.all(np.isfinite(th)) or not np.all(np.isfinite(res.u_cmd_nm)) \
            or not np.all(np.isfinite(res.omega_rad_s)):
        return True, math.inf
    if np.max(np.abs(th - res.theta_ref_rad)) * RAD2DEG > test.bound_deg:
        return True, math.inf
    r, peak = growth(res, ref0, test)
    if peak > test.big_rad_s:
        return True, r
    if peak < test.floor_rad_s:
        return False, r
    return r > -test.min_decay_1_s, r


def delay_margin(scenario: Scenario, law_file: LawFile, *, hi_s: float = 0.2,
                 hi_max_s: float | None = None, test: InstabilityTest = InstabilityTest(),
                 vehicle=None, progress=None) -> DelayMargin:
    """Bisect, in whole physics steps, the extra input delay at which the loop turns unstable.

    Parameters
    ----------
    scenario, law_file
        What to run (the scenario's events are kept: the margin is of the disturbed loop).
    hi_s : float
        Largest delay tried first, s (rounded down to a whole step). If that is stable the
        result is ``capped``, unless ``hi_max_s`` lets the bracket grow.
    hi_max_s : float, optional
        While ``hi_s`` is stable, double it up to this, s, the stable end becoming the bracket's
        low end; capped only when this is stable too (default: ``hi_s``, no growth).
    test : InstabilityTest
        The growth test's thresholds (angles deg, rates rad/s, times s).
    vehicle : VehicleConfig, optional
        The true vehicle instead of the scenario's (the law's nominal model does not follow).
    progress : callable, optional
        Called with 1 before each delayed run of the bisection.

    Returns
    -------
    DelayMargin
        margin_s the smallest unstable extra delay, stable_s the largest stable one, s, whole
        physics steps apart; ``capped`` when ``hi_s`` was stable (both then ``hi_s``, rounded
        down to a whole step).
    """
    veh = vehicle or scenario.vehicle
    step_s = 1.0 / veh.physics_rate_hz
    # the law's own margin: the chatter guard would end a growing oscillation by fading the law
    # out (the loop is then the baseline's, whose margin it would report)
    law_file = dataclasses.replace(law_file, augmenter=dataclasses.replace(
        law_file.augmenter, chatter_guard=False))
    ref0 = engine.run(scenario, law_file, vehicle=vehicle, record=False)
    evals = 1
    rates: dict[int, float] = {}

    def unstable(n: int) -> bool:
        nonlocal evals
        evals += 1
        if progress is not None:
            progress(1)
        r = engine.run(scenario, law_file, extra_delay_s=n * step_s, vehicle=vehicle,
                       record=False)
        bad, rates[n] = _judge(r, ref0, test)
        return bad

    kind = law_file.law.kind
    if unstable(0):
        return DelayMargin(0.0, 0.0, step_s, evals, kind, False, rates[0], math.nan)
    lo, hi = 0, max(1, int(math.floor(hi_s / step_s + 1e-9)))
    top = max(hi, int(math.floor((hi_max_s or hi_s) / step_s + 1e-9)))
    while not unstable(hi):
        if hi >= top:
            return DelayMargin(hi * step_s, hi * step_s, step_s, evals, kind, True, math.nan,
                               rates[hi])
        lo, hi = hi, min(2 * hi, top)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if unstable(mid):
            hi = mid
        else:
            lo = mid
    return DelayMargin(hi * step_s, lo * step_s, step_s, evals, kind, False, rates[hi],
                       rates[lo])


def nominal_scenario(vehicle, *, axis: str = "pitch", amplitude_deg: float = NOMINAL_STEP_DEG,
                     step_s: float = NOMINAL_STEP_S, duration_s: float = NOMINAL_DURATION_S,
                     events=(), nominal_vehicle=None, name: str = "nominal") -> Scenario:
    """A scenario made in code for ``vehicle``: a step of ``amplitude_deg`` on ``axis`` at
    ``step_s``, ``duration_s`` long, ``events`` (EventConfig) if any, no scenario file.

    ``nominal_vehicle`` is the law's nominal vehicle (default ``vehicle``). Raises ValueError
    for an axis the vehicle does not fly (a pitch-mode vehicle flies pitch only) or a step
    outside the run.

    Parameters
    ----------
    vehicle : VehicleConfig
        The true vehicle.
    axis : str
        "roll", "pitch" or "yaw".
    amplitude_deg : float
        The step, deg.
    step_s, duration_s : float
        When the step comes and the run's length, s.
    events : sequence of EventConfig
        Faults to fly.
    nominal_vehicle : VehicleConfig, optional
        The law's nominal vehicle.
    name : str
        The scenario's name (its path is ``configs/<name>.toml``, not read).

    Returns
    -------
    Scenario
        The scenario, its disturbance time t0 at the step.

    Raises
    ------
    ValueError
        An axis the vehicle does not fly, or ``step_s`` outside [0, ``duration_s``).
    """
    import dataclasses
    from pathlib import Path

    from mavaug.config import CONFIG_DIR, ScenarioConfig
    from mavaug.config.scenario import ReferenceConfig

    if axis not in engine.AXIS_INDEX:
        raise ValueError(f"axis = {axis!r}: one of {', '.join(map(repr, engine.AXIS_INDEX))}")
    if vehicle.mode == "pitch" and axis != "pitch":
        raise ValueError(f"axis = {axis!r}: a pitch-mode vehicle flies the pitch axis only "
                         f"(mode = 'attitude' for roll and yaw)")
    if not 0.0 <= step_s < duration_s:
        raise ValueError(f"step_s = {step_s!r}: must be in [0, duration_s = {duration_s!r})")
    cfg = ScenarioConfig(name=name, duration_s=duration_s, events=tuple(events),
                         reference=ReferenceConfig(kind="step", axis=axis,
                                                   amplitude_deg=amplitude_deg, start_s=step_s))
    cfg = dataclasses.replace(cfg, t0_s=step_s)
    return Scenario(path=Path(CONFIG_DIR) / f"{name}.toml", config=cfg, vehicle=vehicle,
                    nominal_vehicle=nominal_vehicle)


def delay_margin_for(vehicle, law_file=None, *, axis: str = "pitch",
                     amplitude_deg: float = NOMINAL_STEP_DEG,
                     duration_s: float = NOMINAL_DURATION_S, hi_s: float = 0.2,
                     test: InstabilityTest = InstabilityTest(), nominal_vehicle=None, events=(),
                     progress=None) -> DelayMargin:
    """The delay margin of the nominal loop (law + baseline) of ``vehicle``, no scenario file.

    The run is :func:`nominal_scenario`: a step of ``amplitude_deg`` on ``axis`` at
    NOMINAL_STEP_S, ``duration_s`` long (default 5 s: ~0.1 s a run in process, ~10 runs a
    bisection), judged by :func:`delay_margin`'s growth test over the final ``test.window_s``.

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle that flies (and, unless ``nominal_vehicle``, the law's nominal model).
    law_file : LawFile, str or Path, optional
        The law and augmenter; a path is loaded (:func:`mavaug.config.load_law`); None = the
        baseline alone (the shipped L1 file switched off).
    axis : str
        "roll", "pitch" or "yaw" (a pitch-mode vehicle: "pitch" only).
    amplitude_deg, duration_s : float
        The step (deg) and the run's length (s; > NOMINAL_STEP_S + test.window_s).
    hi_s : float
        The largest extra delay tried, s (``capped`` if stable there).
    test : InstabilityTest
        The growth test's thresholds (angles deg, rates rad/s, times s).
    nominal_vehicle : VehicleConfig, optional
        The law's nominal vehicle if it is not ``vehicle``.
    events : sequence of EventConfig
        Faults to fly as well (none: the nominal loop).
    progress : callable, optional
        Called with 1 before each delayed run of the bisection.

    Returns
    -------
    DelayMargin
        As :func:`delay_margin`: margin_s the smallest unstable extra delay, stable_s the largest
        stable one, in whole physics steps.

    Raises
    ------
    ValueError
        ``duration_s`` does not exceed NOMINAL_STEP_S + ``test.window_s``.
    """
    from mavaug.config import as_off, law_for, load_law
    from mavaug.laws import DEFAULT_LAW

    if law_file is None:
        law_file = as_off(law_for(DEFAULT_LAW))
    elif not isinstance(law_file, LawFile):
        law_file = load_law(law_file)
    if not duration_s > NOMINAL_STEP_S + test.window_s:
        raise ValueError(f"duration_s = {duration_s!r}: must exceed the step time "
                         f"{NOMINAL_STEP_S} s plus the test window {test.window_s} s")
    sc = nominal_scenario(vehicle, axis=axis, amplitude_deg=amplitude_deg,
                          duration_s=duration_s, events=events, nominal_vehicle=nominal_vehicle)
    return delay_margin(sc, law_file, hi_s=hi_s, test=test, progress=progress)
