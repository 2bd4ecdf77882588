"""The safety wrapper around a law: the only thing the runtime (engine, companion) calls.

What it guarantees, whatever the law or the input does:

- dt clamp: the step length is the real time between samples, clamped to [dt_min_s, dt_max_s];
  a sample whose time does not advance is ignored (counted).
- non-finite guard: a sample with NaN/inf in omega or u_b never reaches the law; it counts as a
  missing sample.
- u_a limit: |u_a| <= u_a_limit_frac * torque limit per axis, and u_a is always finite.
- bumpless switching: engage/disengage move a gain between 0 and 1 over ``ramp_s``; while a
  transition lasts (ramp, stale fade, fault fade) the output also moves at most
  ``rate_limit_frac_per_s`` * torque limit per second (5/s = 1 % per step at 500 Hz), and at
  most that much per nominal control period in any one output, however late the call.
- stale input (no fresh sample for ``stale_s``): adaptation freezes, u_a fades to 0 at the rate
  limit; when samples return before the fade reached 0, u_a moves back from where it got to at
  the rate limit (a late datagram costs a few steps, not a new ramp); after a fade to 0 the
  gain ramps in again from 0.
- exploding or non-finite law state: the law is reset to its safe state, a fault is latched in
  the status, and u_a fades to 0 at the rate limit and stays 0 (the vehicle on its baseline)
  while the latch holds. ``engage()`` clears the latch.
- a law that chatters (u_a alternating tick to tick, or swinging between its limits: the chatter
  guard of :mod:`mavaug.chatter`): the same fault latch and fade, with one line in the status
  saying what was seen and which law setting to lower.

The law keeps adapting while disengaged (the predictor is told the applied u_a is 0), so engaging
ramps in an estimate that is already converged.

Torques in N m, times in s. The plant's saturation u = sat(u_b + u_a) is mirrored here so the
predictor sees the augmentation that was actually applied.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from mavaug.chatter import ChatterGuard
from mavaug.laws import Law, LawInput, Vec3, make_law

if TYPE_CHECKING:
    from mavaug.config import AugmenterConfig, LawFile, VehicleConfig

_ZERO3: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class AugmenterStatus:
    """A snapshot for status lines, telemetry and logs."""

    law: str
    engaged: bool           # commanded state
    gain: float             # engage ramp position, 0..1
    stale: bool
    fault_latched: bool
    fault_reason: str
    u_a_nm: Vec3
    estimates: dict = field(default_factory=dict)
    samples: int = 0
    rejected_nonfinite: int = 0
    rejected_time: int = 0
    dt_clamped: int = 0
    law_resets: int = 0


def _finite3(v) -> bool:
    # x - x is 0.0 only for finite x (NaN and inf give NaN)
    return (v[0] - v[0]) == 0.0 and (v[1] - v[1]) == 0.0 and (v[2] - v[2]) == 0.0


class Augmenter:
    """Wrap a law from ``law_file`` for ``vehicle``; see the module docstring for guarantees.

    Parameters
    ----------
    law_file : mavaug.config.LawFile
        The law (``law_file.law``, built through :func:`mavaug.laws.make_law`) and the
        augmenter's own limits (``law_file.augmenter``).
    vehicle : mavaug.config.VehicleConfig
        Torque limits (N m) and the nominal control period.
    engaged : bool
        Start ramping in (True) or disengaged.
    """

    def __init__(self, law_file: LawFile, vehicle: VehicleConfig, engaged: bool = True):
        self._cfg = law_file.augmenter
        self._law = make_law(law_file.law, vehicle)
        self.torque_limit_nm = tuple(vehicle.torque_limit_nm)
        self.limit_nm = tuple(f * t for f, t in zip(self._cfg.u_a_limit_frac,
                                                    vehicle.torque_limit_nm))
        self.rate_nm_s = tuple(self._cfg.rate_limit_frac_per_s * t for t in self.torque_limit_nm)
        self.nominal_dt_s = vehicle.control_dt_s
        hint = getattr(self._law, "chatter_hint", "the law's adaptation bandwidths")
        self._guard = (ChatterGuard(self._cfg.chatter(), self.limit_nm, hint)
                       if self._cfg.chatter_guard else None)
        self.engaged = engaged
        self.gain = 0.0
        self.transition = True
        self.stale = False
        self.fault_latched = False
        self.fault_reason = ""
        self.u_a_nm: Vec3 = _ZERO3
        self._u_b_prev: Vec3 = _ZERO3
        self.t_last_s: float | None = None
        self._t_out_s: float | None = None
        self.samples = self.rejected_nonfinite = self.rejected_time = 0
        self.dt_clamped = self.law_resets = 0

    # -- what the runtime reads ---------------------------------------------------------------
    @property
    def config(self) -> AugmenterConfig:
        """The augmenter's settings (the ``[augmenter]`` table of the law file), read-only."""
        return self._cfg

    @property
    def kind(self) -> str:
        """The wrapped law's name (``l1``, ``mrac``, ``off`` ...)."""
        return self._law.kind

    @property
    def stale_s(self) -> float:
        """Input older than this freezes adaptation and fades u_a out, s."""
        return self._cfg.stale_s

    @property
    def ramp_s(self) -> float:
        """Duration of the engage and disengage ramps, s."""
        return self._cfg.ramp_s

    def estimates(self) -> dict[str, Vec3]:
        """The law's current estimates, name -> (roll, pitch, yaw); empty for the off law.

        Returns
        -------
        dict of str to Vec3
            Each estimate's (roll, pitch, yaw) values, in the units of the law's module docstring.
        """
        return self._law.estimates()

    @property
    def law(self) -> Law:
        """The wrapped law (for tests and tools; the runtime goes through this class)."""
        return self._law

    # -- commands -----------------------------------------------------------------------------
    def engage(self) -> None:
        """Ramp the adaptive layer in (clears a latched fault)."""
        self.engaged = True
        self.fault_latched = False
        self.fault_reason = ""
        self.transition = True

    def disengage(self) -> None:
        """Ramp the adaptive layer out; the baseline keeps flying."""
        self.engaged = False
        self.transition = True

    def latch_fault(self, reason: str) -> None:
        """Latch a fault from outside the law (an attitude limit, a chatter guard, an abort).

        u_a fades to 0 at the rate limit and stays 0 while the latch holds; ``reason`` is one
        line for the status (what was seen, and what to change). ``engage()`` clears it.

        Parameters
        ----------
        reason : str
            One line: what was seen, and what to change (the status's ``fault_reason``).
        """
        self._fault(reason)

    def reset(self) -> None:
        """Reset the law to its safe state (estimates at their initial values)."""
        self._law.reset()
        self.law_resets += 1

    # -- stepping -----------------------------------------------------------------------------
    def step(self, t_s: float, omega_rad_s: Vec3, u_b_nm: Vec3,
             u_a_applied_nm: Vec3 | None = None) -> Vec3:
        """Process a fresh sample taken at ``t_s``; return u_a (N m) to apply until the next.

        ``u_a_applied_nm``: the augmentation the vehicle reports it applied over the previous
        step, sat(u_b + u_a) - u_b, N m; the predictor integrates that. None (a vehicle that does
        not report, or a non-finite report): the saturation mirror of the last u_a.

        Parameters
        ----------
        t_s : float
            When the sample was taken, s (the vehicle's clock; dt is the difference to the last).
        omega_rad_s : Vec3
            Body rates (roll, pitch, yaw), rad/s.
        u_b_nm : Vec3
            The baseline's torque command, N m.
        u_a_applied_nm : Vec3, optional
            The augmentation applied over the previous step, N m (see above).

        Returns
        -------
        Vec3
            u_a (roll, pitch, yaw), N m: finite, within the limit, rate-limited; the held u_a
            for a sample at or before the last one, a fade to 0 for a non-finite sample.
        """
        if not (_finite3(omega_rad_s) and _finite3(u_b_nm)) or t_s - t_s != 0.0:
            self.rejected_nonfinite += 1
            return self.step_stale(t_s if t_s - t_s == 0.0 else (self._t_out_s or 0.0))
        if self.t_last_s is None:
            dt = self.nominal_dt_s
        else:
            dt = t_s - self.t_last_s
            if dt <= 0.0:
                self.rejected_time += 1
                return self.u_a_nm
        cfg = self._cfg
        if dt < cfg.dt_min_s or dt > cfg.dt_max_s:
            self.dt_clamped += 1
            dt = min(max(dt, cfg.dt_min_s), cfg.dt_max_s)
        if self.stale:
            # fresh again: from where the fade got to, at the rate limit (a short gap costs a
            # few steps, not a new ramp); a fade that reached zero left the gain at 0, so after
            # a real outage the gain ramps in again from 0
            self.stale = False
            self.transition = True
        self.t_last_s = t_s
        self.samples += 1
        if u_a_applied_nm is not None and _finite3(u_a_applied_nm):
            applied = (u_a_applied_nm[0], u_a_applied_nm[1], u_a_applied_nm[2])
        else:
            applied = self._applied(self._u_b_prev, self.u_a_nm)
        self._u_b_prev = tuple(u_b_nm)
        try:
            raw = self._law.step(LawInput(omega_rad_s, u_b_nm, applied), dt).u_a_nm
            ok = _finite3(raw) and self._law.state_ok(cfg.explode_limit)
        except (ArithmeticError, ValueError) as exc:   # e.g. overflow inside the law
            ok, raw = False, _ZERO3
            self.fault_reason = f"law raised {type(exc).__name__}"
        if not ok:
            self._fault(self.fault_reason or "non-finite or exploding law state")
            raw = _ZERO3
        elif self.fault_latched:
            # latched: the reset law keeps running (engage() ramps in a fresh estimate) but its
            # output is not used: u_a fades to 0 at the rate limit and stays there
            raw = _ZERO3
        elif self._guard is not None:
            l0, l1, l2 = self.limit_nm
            r0, r1, r2 = raw
            why = self._guard.push((l0 if r0 > l0 else (-l0 if r0 < -l0 else r0),
                                    l1 if r1 > l1 else (-l1 if r1 < -l1 else r1),
                                    l2 if r2 > l2 else (-l2 if r2 < -l2 else r2)))
            if why is not None:
                self._fault(why)
                raw = _ZERO3
        target_gain = 1.0 if (self.engaged and not self.fault_latched) else 0.0
        return self._output(raw, target_gain, dt, t_s)

    def step_stale(self, t_s: float, force: bool = False) -> Vec3:
        """No fresh sample by ``t_s``: once ``stale_s`` has passed, freeze and fade u_a to 0.
        ``force``: stale now, whatever the time (the vehicle says it is not applying u_a).

        Parameters
        ----------
        t_s : float
            The time now, s (the clock of :meth:`step`'s ``t_s``).
        force : bool
            Stale now, not after ``stale_s``.

        Returns
        -------
        Vec3
            u_a (roll, pitch, yaw), N m: held before ``stale_s``, then fading to 0 at the rate
            limit.
        """
        if force or self.t_last_s is None or t_s - self.t_last_s >= self._cfg.stale_s:
            self.stale = True
        if not self.stale:
            self._t_out_s = t_s      # the output is held up to now: no rate budget builds up
            return self.u_a_nm
        dt = self.nominal_dt_s if self._t_out_s is None else max(0.0, t_s - self._t_out_s)
        dt = min(dt, self._cfg.dt_max_s)
        self.transition = True
        u = self._output(_ZERO3, 0.0, dt, t_s, fade_only=True)
        if u[0] == 0.0 and u[1] == 0.0 and u[2] == 0.0:
            self.gain = 0.0  # faded out: like a disengage, fresh samples ramp in from 0
        return u

    # -- internals ----------------------------------------------------------------------------
    def _applied(self, u_b: Vec3, u_a: Vec3) -> Vec3:
        """The u_a the plant actually applied: sat(u_b + u_a) - u_b."""
        out = []
        for ub, ua, lim in zip(u_b, u_a, self.torque_limit_nm):
            u = ub + ua
            u = lim if u > lim else (-lim if u < -lim else u)
            out.append(u - ub)
        return (out[0], out[1], out[2])

    def _fault(self, reason: str) -> None:
        self.fault_latched = True
        self.fault_reason = reason
        self.transition = True
        self.reset()
        if self._guard is not None:
            self._guard.reset()

    def _output(self, raw: Vec3, target_gain: float, dt: float, t_s: float,
                fade_only: bool = False) -> Vec3:
        if not fade_only:
            ramp = self._cfg.ramp_s
            step = dt / ramp if ramp > 0.0 else 1.0
            if self.gain < target_gain:
                self.gain = min(target_gain, self.gain + step)
            elif self.gain > target_gain:
                self.gain = max(target_gain, self.gain - step)
        g = self.gain
        # the rate budget is the time since the last output, never the (clamped) law dt, and at
        # most one nominal period: a late or missed sample never buys a bigger step (each output
        # moves at most 1 % of the limit at 500 Hz; the transition then takes a little longer)
        if not self.transition:
            # no transition: no rate limit, so the loop below reduces to this (the same
            # operations, unrolled: the steady per-tick case)
            l0, l1, l2 = self.limit_nm
            r0, r1, r2 = raw
            t0 = g * (l0 if r0 > l0 else (-l0 if r0 < -l0 else r0))
            t1 = g * (l1 if r1 > l1 else (-l1 if r1 < -l1 else r1))
            t2 = g * (l2 if r2 > l2 else (-l2 if r2 < -l2 else r2))
            self.u_a_nm = (0.0 if t0 - t0 != 0.0 else t0, 0.0 if t1 - t1 != 0.0 else t1,
                           0.0 if t2 - t2 != 0.0 else t2)
            self._t_out_s = t_s
            return self.u_a_nm
        dt_out = dt if self._t_out_s is None else min(dt, max(0.0, t_s - self._t_out_s))
        if dt_out > self.nominal_dt_s:
            dt_out = self.nominal_dt_s
        new = []
        done = g == target_gain
        for i in range(3):
            lim = self.limit_nm[i]
            r = raw[i]
            r = lim if r > lim else (-lim if r < -lim else r)
            tgt = g * r
            if self.transition:
                d_max = self.rate_nm_s[i] * dt_out
                prev = self.u_a_nm[i]
                if tgt > prev + d_max:
                    tgt, done = prev + d_max, False
                elif tgt < prev - d_max:
                    tgt, done = prev - d_max, False
            if tgt - tgt != 0.0:
                tgt = 0.0
            new.append(tgt)
        if done and not self.stale:
            self.transition = False
        self.u_a_nm = (new[0], new[1], new[2])
        self._t_out_s = t_s
        return self.u_a_nm

    def status(self) -> AugmenterStatus:
        """The current status: engagement, ramp, stale/fault flags, estimates, counters.

        Returns
        -------
        AugmenterStatus
            The law's name, engaged, the ramp's gain (0..1), stale, the fault latch and its reason,
            u_a (N m), the estimates and the counters of samples rejected and dt clamped.
        """
        return AugmenterStatus(
            law=self._law.kind, engaged=self.engaged, gain=self.gain, stale=self.stale,
            fault_latched=self.fault_latched, fault_reason=self.fault_reason,
            u_a_nm=self.u_a_nm, estimates=self._law.estimates(), samples=self.samples,
            rejected_nonfinite=self.rejected_nonfinite, rejected_time=self.rejected_time,
            dt_clamped=self.dt_clamped, law_resets=self.law_resets)
