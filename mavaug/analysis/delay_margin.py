"""Time-delay margin by bisection on an extra input delay injected at the plant.

The instability test (stated, and checked against slow bounded transients in the tests):
a run with extra delay tau is **unstable** when either

1. the attitude leaves +-``bound_deg`` of the reference or any signal turns non-finite, or
2. the body-rate deviation from the same run without extra delay,
   dev(t) = omega_tau(t) - omega_0(t) on the scenario's axis, still oscillates at the end: its
   peak over the last ``window_s`` is above ``amp_rad_s``.

The last window of paper-load lies 2-4 s after the last reference edge (and far after the
disturbance); when an edge falls inside the final window, the window ends at that edge instead.
A stable loop's delay-induced ringing has died out there; an unstable loop is either diverging or
held in a limit cycle by the torque saturation, and keeps oscillating. Both runs share every
slow bounded transient (integrator wind-down, adaptation settling), so it cancels in dev(t); the
rate, not the angle, shows a fast cycle clearly (a 45 rad/s cycle of 0.45 rad/s is only 0.6
deg). A loop just below its margin rings for longer than 2 s, so the test errs on the safe
side: the margin it finds is, if anything, slightly small.

The margin is the smallest unstable delay, bisected between a stable and an unstable delay
until the bracket is narrower than ``tol_s`` (1 ms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mavaug import engine
from mavaug.config import LawFile, Scenario
from mavaug.metrics import RAD2DEG


@dataclass(frozen=True)
class InstabilityTest:
    bound_deg: float = 90.0
    amp_rad_s: float = 0.02
    window_s: float = 2.0


@dataclass(frozen=True)
class DelayMargin:
    """The result: margin_s is the smallest delay found unstable (to within tol_s)."""

    margin_s: float
    stable_s: float
    tol_s: float
    evaluations: int
    law: str
    capped: bool          # True when even the largest delay tried was stable

    def as_dict(self) -> dict:
        return {"margin_s": self.margin_s, "stable_s": self.stable_s, "tol_s": self.tol_s,
                "evaluations": self.evaluations, "law": self.law, "capped": self.capped}


def is_unstable(res: engine.RunResult, ref0: engine.RunResult,
                test: InstabilityTest = InstabilityTest()) -> bool:
    """Apply the stated instability test to ``res`` against the no-delay run ``ref0``."""
    th = res.theta_rad
    if not np.all(np.isfinite(th)) or not np.all(np.isfinite(res.u_cmd_nm)):
        return True
    if np.max(np.abs(th - res.theta_ref_rad)) * RAD2DEG > test.bound_deg:
        return True
    ax = res.axis
    dev = np.abs(res.omega_rad_s[:, ax] - ref0.omega_rad_s[:, ax])
    t = res.t_s
    t_end = t[-1]
    # a reference edge inside the final window would excite even a stable loop: end the window
    # at the last edge instead
    edges = np.flatnonzero(np.diff(res.theta_ref_rad) != 0.0)
    if edges.size and t[edges[-1]] > t_end - test.window_s:
        t_end = t[edges[-1]]
    win = (t > t_end - test.window_s) & (t <= t_end)
    return float(dev[win].max()) > test.amp_rad_s


def delay_margin(scenario: Scenario, law_file: LawFile, *, hi_s: float = 0.2,
                 tol_s: float = 0.001, test: InstabilityTest = InstabilityTest(),
                 vehicle=None, progress=None) -> DelayMargin:
    """Bisect the extra input delay at which the closed loop turns unstable.

    Parameters
    ----------
    scenario, law_file
        What to run (the scenario's events are kept: the margin is of the disturbed loop).
    hi_s : float
        Largest delay tried, s. If that is stable the result is ``capped``.
    tol_s : float
        Bisection tolerance, s.
    """
    ref0 = engine.run(scenario, law_file, vehicle=vehicle, record=False)
    evals = 1

    def unstable(tau):
        nonlocal evals
        evals += 1
        if progress is not None:
            progress(1)
        r = engine.run(scenario, law_file, extra_delay_s=tau, vehicle=vehicle, record=False)
        return is_unstable(r, ref0, test)

    lo, hi = 0.0, hi_s
    if not unstable(hi):
        return DelayMargin(hi, hi, tol_s, evals, law_file.law.kind, True)
    while hi - lo > tol_s:
        mid = 0.5 * (lo + hi)
        if unstable(mid):
            hi = mid
        else:
            lo = mid
    return DelayMargin(hi, lo, tol_s, evals, law_file.law.kind, False)
