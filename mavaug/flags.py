"""Flags on a run that its indicators do not show: what ``simulate`` and ``reproduce`` print under
their tables (text only; their ``--json`` is unchanged).

A small error can hide a law that works against its limits. Each flag is named in one line:

- **on its bound**: an estimate within 1 % of its projection bound's half-width (the rule of
  :mod:`mavaug.family`) on some axis, on more than ``SHARE_MAX`` (10 %) of the indicator window;
- **u_a saturated**: the applied u_a at its limit (the augmenter's ``u_a_limit_frac`` of the
  torque limit) on some axis, on more than ``SHARE_MAX`` of the window;
- **chatter**: the run latched a fault; the reason is the chatter guard's own line
  (:mod:`mavaug.chatter`, replayed on the run's u_a), or "a fault latched" when the guard does not
  trip on the replay (a non-finite or exploding law state);
- **loss of control**: roll or pitch beyond +-``LOSS_OF_CONTROL_DEG`` (45 deg) at any time of the
  run, inside the window or not.

==============  ============================================================  ======
symbol          meaning                                                       unit
==============  ============================================================  ======
window          [t0, t0 + window_s]: the scenario's indicator window          s
share           ticks of the window with the condition / ticks of the window  -
==============  ============================================================  ======
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mavaug.augmenter import Augmenter
from mavaug.chatter import ChatterGuard
from mavaug.engine import RunResult, law_vehicle
from mavaug.metrics import RAD2DEG

#: a condition held on more than this share of the window is flagged
SHARE_MAX = 0.10
#: an estimate is on its bound within this share of the bound's half-width (mavaug/family.py)
BOUND_TOL = 0.01
#: |roll| or |pitch| beyond this is a loss of control, deg
LOSS_OF_CONTROL_DEG = 45.0
AXES = ("roll", "pitch", "yaw")
#: the chatter flag's reason when the guard does not trip on the replayed u_a
FAULT_LATCHED = "a fault latched (a non-finite or exploding law state)"


@dataclass(frozen=True)
class RunFlags:
    """What :func:`run_flags` found in one run (shares in [0, 1], angles in deg, times in s)."""

    law: str
    on_bound: dict = field(default_factory=dict)     # "sigma (pitch)" -> share, flagged only
    ua_saturated_share: float = 0.0
    chatter: str = ""                                 # the reason, "" = none
    loss_of_control: str = ""                         # "pitch -48.1 deg at t = 9.20 s", "" = none

    @property
    def ua_saturated(self) -> bool:
        return self.ua_saturated_share > SHARE_MAX

    @property
    def any(self) -> bool:
        return bool(self.on_bound or self.ua_saturated or self.chatter or self.loss_of_control)

    def lines(self) -> list[str]:
        """One line per flag, or one saying there is none.

        Returns
        -------
        list of str
            The flags' lines (shares in %, angles in deg).
        """
        out = []
        for name, share in self.on_bound.items():
            out.append(f"estimate {name} on its bound {100.0 * share:.0f} % of the window")
        if self.ua_saturated:
            out.append(f"u_a saturated {100.0 * self.ua_saturated_share:.0f} % of the window")
        if self.chatter:
            out.append(f"chatter: {self.chatter}")
        if self.loss_of_control:
            out.append(f"LOSS OF CONTROL: {self.loss_of_control} (beyond +-"
                       f"{LOSS_OF_CONTROL_DEG:g} deg)")
        return out or [f"none (bounds, u_a saturation, chatter, +-{LOSS_OF_CONTROL_DEG:g} deg)"]


def window_mask(t_s: np.ndarray, t0_s: float, window_s: float) -> np.ndarray:
    """The ticks of [t0_s, t0_s + window_s] (the whole run when that holds none).

    Parameters
    ----------
    t_s : numpy.ndarray, shape (n,)
        The ticks' times, s.
    t0_s : float
        The window's start, s.
    window_s : float
        Its length, s.

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        True on the window's ticks.
    """
    m = (t_s >= t0_s) & (t_s <= t0_s + window_s)
    return m if m.any() else np.ones(len(t_s), dtype=bool)


def loss_of_control(result: RunResult) -> str:
    """Where roll or pitch first left +-LOSS_OF_CONTROL_DEG ("" when never), e.g.
    ``pitch -48.1 deg at t = 9.20 s``.

    Parameters
    ----------
    result : RunResult
        A run (its true attitude).

    Returns
    -------
    str
        The axis, the angle (deg) and the time (s), or "".
    """
    att_deg = result.euler_rad[:, :2] * RAD2DEG
    out = np.abs(att_deg) > LOSS_OF_CONTROL_DEG
    if not out.any():
        return ""
    k = int(np.argmax(out.any(axis=1)))
    i = int(np.argmax(np.abs(att_deg[k])))
    return f"{AXES[i]} {att_deg[k, i]:+.1f} deg at t = {result.t_s[k]:.2f} s"


def on_bound_shares(result: RunResult, bounds: dict, mask: np.ndarray) -> dict[str, float]:
    """Each estimate's share of the ``mask`` ticks within BOUND_TOL of its bound, per axis
    (``"sigma (pitch)"`` -> share); estimates with a zero-width bound are left out.

    Parameters
    ----------
    result : RunResult
        A recorded run (its estimates).
    bounds : dict
        Estimate name -> (lo, hi) per axis, the law's :meth:`bounds`.
    mask : numpy.ndarray of bool
        The ticks to judge over.

    Returns
    -------
    dict of str to float
        ``"<name> (<axis>)"`` -> share of the ticks, in [0, 1].
    """
    out = {}
    for name, (lo, hi) in bounds.items():
        x = result.estimates.get(name)
        if x is None:
            continue
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        for i in range(3):
            if not (math.isfinite(half[i]) and half[i] > 0.0):
                continue
            hit = np.abs(x[mask, i] - centre[i]) >= (1.0 - BOUND_TOL) * half[i]
            out[f"{name} ({AXES[i]})"] = float(hit.mean())
    return out


def saturated(u_a_nm: np.ndarray, limit_nm: np.ndarray) -> np.ndarray:
    """Per tick, whether the applied u_a (n, 3), N m, is at its limit (3,), N m, on some axis
    (an axis whose limit is 0 is never at it).

    Parameters
    ----------
    u_a_nm : numpy.ndarray, shape (n, 3)
        The applied u_a, N m.
    limit_nm : numpy.ndarray, shape (3,)
        The u_a limit per axis, N m.

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        True on the ticks at the limit.
    """
    return np.any((np.abs(u_a_nm) >= limit_nm * (1.0 - 1e-9)) & (limit_nm > 0.0), axis=1)


def chatter_reason(result: RunResult, limit_nm, hint: str, settings) -> str:
    """The chatter guard's line on the run's u_a replayed tick by tick ("" when it does not
    trip).

    Parameters
    ----------
    result : RunResult
        A run (its u_a).
    limit_nm : sequence of 3 float
        The u_a limit per axis, N m.
    hint : str
        What to lower, for the line (the law's adaptation bandwidths).
    settings : ChatterSettings
        The guard's thresholds.

    Returns
    -------
    str
        The guard's line at its first trip, or "".
    """
    guard = ChatterGuard(settings, limit_nm, hint)
    for u in result.u_a_nm:
        why = guard.push(u)
        if why:
            return why
    return ""


def run_flags(result: RunResult, scenario, law_file, mask: np.ndarray | None = None) -> RunFlags:
    """The flags of one run of ``scenario`` flown with ``law_file`` (module docstring).

    Parameters
    ----------
    result : RunResult
        A recorded run (its estimates).
    scenario : mavaug.config.Scenario
        The scenario flown (its window, its nominal and true vehicles).
    law_file : mavaug.config.LawFile
        The law file flown; ``off`` gets only the loss-of-control flag.
    mask : array of bool, optional
        The ticks to judge shares over; default the scenario's indicator window.

    Returns
    -------
    RunFlags
        The estimates on their bounds, u_a's saturated share, chatter and loss of control.
    """
    c = scenario.config
    if mask is None:
        mask = window_mask(result.t_s, c.disturbance_t_s, c.window_s)
    lost = loss_of_control(result)
    if law_file.law.kind == "off":
        return RunFlags(law="off", loss_of_control=lost)
    aug = Augmenter(law_file, law_vehicle(scenario.nominal, scenario.vehicle), engaged=True)
    get = getattr(aug.law, "bounds", None)
    bounds = get() if callable(get) else {}
    shares = on_bound_shares(result, bounds or {}, mask)
    lim = np.asarray(aug.limit_nm, dtype=float)
    sat = saturated(result.u_a_nm[mask], lim)
    chatter = ""
    if result.fault_latched:
        hint = getattr(aug.law, "chatter_hint", "the law's adaptation bandwidths")
        chatter = (chatter_reason(result, aug.limit_nm, hint, law_file.augmenter.chatter())
                   or FAULT_LATCHED)
    return RunFlags(law=law_file.law.kind,
                    on_bound={k: v for k, v in shares.items() if v > SHARE_MAX},
                    ua_saturated_share=float(sat.mean()), chatter=chatter,
                    loss_of_control=lost)


def flag_text(flags: list[tuple[str, RunFlags]]) -> str:
    """The flags of several runs, labelled: ``  flags, l1: ...`` one line each.

    Parameters
    ----------
    flags : list of (str, RunFlags)
        Each run's label (a law name) and its flags.

    Returns
    -------
    str
        One line a flag, indented and labelled; "" when no run has a flag.
    """
    out = []
    for label, f in flags:
        for ln in f.lines():
            out.append(f"  flags, {label}: {ln}")
    return "\n".join(out)
