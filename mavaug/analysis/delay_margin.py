"""Time-delay margin by bisection on an extra input delay injected at the plant.

The instability test (stated, and checked against slow bounded transients in the tests):
a run with extra delay tau is **unstable** when either

1. the attitude leaves +-``bound_deg`` of the reference or any signal turns non-finite, or
2. the deviation from the same run without extra delay, dev(t) = theta_tau(t) - theta_0(t),
   still carries a sustained oscillation at the end: its peak over the last ``window_s`` is above
   ``amp_deg`` and at least ``growth`` times its peak over the window before.

A stable loop's delay-induced oscillation decays, so its last-window peak is below the previous
one (ratio < 1); a slowly converging but bounded transient (integrator wind-down, adaptation
settling) is common to both runs and cancels in dev(t). A growing or saturated limit cycle keeps
its amplitude, ratio >= 1. The margin is the smallest unstable delay, bisected between a
stable and an unstable delay until the bracket is narrower than ``tol_s`` (1 ms).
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
    amp_deg: float = 0.5
    window_s: float = 2.0
    growth: float = 1.0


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
    dev = np.abs(th - ref0.theta_rad) * RAD2DEG
    t = res.t_s
    t_end = t[-1]
    last = dev[t > t_end - test.window_s]
    prev = dev[(t > t_end - 2 * test.window_s) & (t <= t_end - test.window_s)]
    a_last, a_prev = float(last.max()), float(prev.max())
    return a_last > test.amp_deg and a_last >= test.growth * a_prev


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
