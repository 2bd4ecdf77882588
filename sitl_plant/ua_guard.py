"""The plant's last word on the augmentation: no transition of the applied u_a is a step.

The companion may be stalled, late, restarted or dead, so the vehicle itself limits how the u_a
it applies changes across a transition. Per axis i, with the torque limit T_i (N m), the control
period dt (s) and the slew rate r (fraction of the torque limit per second):

==============  ============================================================  ======
symbol          meaning                                                       unit
==============  ============================================================  ======
u_cmd           the companion's u_a for this tick, or None (no valid u_a)     N m
u_app           the u_a the plant applies this tick                           N m
s_i = r T_i dt  the largest change of u_app per tick while in a transition    N m
==============  ============================================================  ======

- **Tracking**: the companion's u_a is applied as it is, up to a per-tick change of
  t_i = max(q, r) T_i dt (q: ``track_frac_per_s``), so the law's own response to a disturbance
  (at most 0.93 % of T per tick over the vehicle family and its faults, 3.9 % at the
  paper-load's 0.5 kg step: docs/MAVLINK.md) is not slowed, and a spoofed or glitched u_a (a
  jump to the limit) moves u_app by at most t_i a tick (5 % of T at q = 25 /s, 500 Hz).
  Tracking goes on while that bound holds it back.
- **Fallback**: a tick with no valid u_a (lockstep miss, real-time timeout, companion dead or
  not yet heard) starts a transition: u_app moves towards 0 by at most s_i per tick.
- **Resume**: while in a transition, a valid u_cmd is approached by at most s_i per tick; once
  u_app is within s_i of u_cmd on every axis it is taken as it is, and tracking resumes.
- **The companion's own transitions**: a u_cmd flagged as in a transition (controls[7] = 1:
  its engage or disengage ramp, stale fade or fault fade) is approached by at most s_i per tick
  too, and never resumes tracking: the companion limits its outputs, but in real time the
  vehicle may fly only every other one, and this keeps each tick's change within s_i.

At r = 5 /s and 500 Hz, s_i is 1 % of T_i per tick: a companion killed while it holds 70 % of
the limit hands over to the baseline in 70 ticks (0.14 s), never in one. Pure: no clock, no I/O.
"""

from __future__ import annotations

Vec3 = tuple[float, float, float]
_ZERO: Vec3 = (0.0, 0.0, 0.0)


class AppliedTorqueGuard:
    """Rate-limit every transition of the applied u_a (module docstring).

    Parameters
    ----------
    torque_limit_nm : Vec3
        T_i per axis, N m.
    dt_s : float
        The control period, s.
    slew_frac_per_s : float
        r: the largest change per second in a transition, as a fraction of T_i.

    Attributes
    ----------
    applied_nm : Vec3
        u_app of the last tick, N m.
    tracking : bool
        True while the companion's u_a passes unchanged.
    limited_ticks : int
        Ticks on which the guard moved u_app less far than asked (a transition in progress).
    """

    __slots__ = ("step_nm", "track_step_nm", "applied_nm", "tracking", "limited_ticks",
                 "track_limited_ticks")

    def __init__(self, torque_limit_nm: Vec3, dt_s: float, slew_frac_per_s: float = 5.0,
                 track_frac_per_s: float | None = None):
        if not slew_frac_per_s > 0.0:
            raise ValueError(f"slew_frac_per_s {slew_frac_per_s!r}: must be > 0")
        if track_frac_per_s is not None and not track_frac_per_s > 0.0:
            raise ValueError(f"track_frac_per_s {track_frac_per_s!r}: must be > 0 (or None)")
        self.step_nm = tuple(slew_frac_per_s * t * dt_s for t in torque_limit_nm)
        #: t_i, the largest change per tick while tracking, N m (None: unbounded)
        self.track_step_nm = (None if track_frac_per_s is None else
                              tuple(max(track_frac_per_s, slew_frac_per_s) * t * dt_s
                                    for t in torque_limit_nm))
        self.applied_nm: Vec3 = _ZERO
        self.tracking = False
        self.limited_ticks = 0
        self.track_limited_ticks = 0

    def apply(self, u_cmd_nm: Vec3 | None, transition: bool = False) -> Vec3:
        """u_app for this tick, given the companion's u_a (None: no valid u_a) and whether it
        says that u_a is in a transition, N m.

        Parameters
        ----------
        u_cmd_nm : Vec3 or None
            The companion's u_a (roll, pitch, yaw), N m; None without a valid one.
        transition : bool
            The companion says u_a is ramping (engage, disengage, fade).

        Returns
        -------
        Vec3
            u_app, N m: ``u_cmd_nm`` while tracking within its step, else moved towards it (or 0)
            by at most the guard's step per axis.
        """
        if u_cmd_nm is not None and self.tracking and not transition:
            ts = self.track_step_nm
            if ts is None:
                self.applied_nm = u_cmd_nm
                return u_cmd_nm
            a0, a1, a2 = self.applied_nm
            c0, c1, c2 = u_cmd_nm
            s0, s1, s2 = ts
            if (-s0 <= c0 - a0 <= s0 and -s1 <= c1 - a1 <= s1 and -s2 <= c2 - a2 <= s2):
                self.applied_nm = u_cmd_nm
                return u_cmd_nm
            self.track_limited_ticks += 1
            self.applied_nm = applied = (
                a0 + (s0 if c0 - a0 > s0 else (-s0 if c0 - a0 < -s0 else c0 - a0)),
                a1 + (s1 if c1 - a1 > s1 else (-s1 if c1 - a1 < -s1 else c1 - a1)),
                a2 + (s2 if c2 - a2 > s2 else (-s2 if c2 - a2 < -s2 else c2 - a2)))
            return applied
        target = _ZERO if u_cmd_nm is None else u_cmd_nm
        if u_cmd_nm is None or transition:
            self.tracking = False
        out = []
        limited = False
        for x, t, s in zip(self.applied_nm, target, self.step_nm):
            d = t - x
            if d > s:
                out.append(x + s)
                limited = True
            elif d < -s:
                out.append(x - s)
                limited = True
            else:
                out.append(t)
        if limited:
            self.limited_ticks += 1
        elif u_cmd_nm is not None and not transition:
            self.tracking = True
        self.applied_nm = applied = (out[0], out[1], out[2])
        return applied
