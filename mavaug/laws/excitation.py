"""The excitation law (``sysid``): u_a is a known excitation, for system identification.

"Excitation is a law": ``mavaug sysid`` injects its excitation through u_a like any law, so the
augmenter's engage ramp, u_a limit, rate limit, stale fade and fault latch apply unchanged, and
the vehicle's baseline keeps holding attitude around it. The law reads nothing of its input: it
counts its own time by summing the ``dt_s`` it is stepped with, and plays a schedule
(:class:`ExcitationPlan`): a rest of ``lead_s`` (the engage ramp happens there), then one window
of ``duration_s`` per axis in turn (roll, pitch, yaw for ``all``) with ``rest_s`` between them,
then ``tail_s`` of rest. In a window the one axis gets

- ``chirp``: a logarithmic sweep from f0 = ``f_min_hz`` to f1 = ``f_max_hz`` over the window,
  with scipy.signal.chirp's ``method="logarithmic"`` semantics and phi = -90 deg (a sine, so it
  starts at 0), computed here in closed form:

      f(tau) = f0 k^(tau / T),   phase(tau) = 2 pi f0 T (k^(tau / T) - 1) / ln k,   k = f1 / f0,

      u(tau) = A w(tau) sin(phase(tau)),

  where w is a cosine taper: 0.5 (1 - cos(pi tau / T_w)) over the first T_w = min(``taper_s``,
  T / 4) of the window, 1 in the middle, the mirror image over its last T_w, so u starts and
  ends at 0 with zero slope of the envelope;
- ``3211``: the 3-2-1-1 multistep +A for 3 D, -A for 2 D, +A for D, -A for D, then a rest of
  7 D, repeated with alternating sign while a whole repetition (14 D) fits in the window. Each
  step edge is a raised cosine over D / 8 (no one-tick jump of 2 A). D is chosen so that the
  multistep's half-power band (:data:`BAND_3211`: 0.0448 / D to 0.4208 / D, from its energy
  spectrum) is centred, geometrically, on that of [f_min, f_max]: D = 0.1373 / sqrt(f_min
  f_max). At half power a 3211 covers a ratio of 9.4 (less than a decade); the chirp covers
  any band.

The amplitude on axis i is A_i = ``amplitude_frac`` x the vehicle's torque limit on that axis,
with 0 < amplitude_frac <= :data:`FRAC_MAX`; |u| <= A_i always.

==============  ==========================================================  ======
symbol          meaning                                                     unit
==============  ==========================================================  ======
t               law time: the sum of the dt it was stepped with             s
tau             time into the current axis window                           s
T               window length (``duration_s``)                              s
T_w             taper length, min(``taper_s``, T / 4)                       s
f0, f1          the chirp's start and end frequency (f_min, f_max)          Hz
f(tau)          the chirp's instantaneous frequency                         Hz
D               the 3211's unit pulse width                                 s
A               amplitude on the axis, amplitude_frac x torque limit        N m
u_a             the excitation torque (``LawOutput.u_a_nm``)                N m
==============  ==========================================================  ======

Parameters the law file cannot carry (axes, band, duration) come from the plan set with
:func:`set_plan` before the law is built; the factory :meth:`ExcitationLaw.from_config` reads
it, and without one it plays :data:`DEFAULT_PLAN`. ``mavaug sysid`` sets the plan and registers
the factory under ``sysid`` for its run (:func:`mavaug.companion.sysid.excitation_law`), then
builds the augmenter as for any law. Pure math: standard library only, no I/O, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from mavaug.laws.types import LawInput, LawOutput, Vec3

#: the axes by index, as in every Vec3
AXES = ("roll", "pitch", "yaw")
#: the largest amplitude, as a fraction of the axis's torque limit
FRAC_MAX = 0.3
#: the excitation signals
SIGNALS = ("chirp", "3211")
#: the 3211's half-power band is [BAND_3211[0] / D, BAND_3211[1] / D]: where the energy
#: spectrum |U(f)|^2 of :func:`multistep_3211` (its D / 8 edges included) is at least half its
#: peak, which is at 0.101 / D (tests/unit/test_excitation_law.py recomputes it)
BAND_3211 = (0.0448, 0.4208)
#: D = CENTRE_3211 / f_c centres that band geometrically on f_c: sqrt(0.0448 * 0.4208)
CENTRE_3211 = 0.1373
#: the 3211's step edges last D / EDGE_3211
EDGE_3211 = 8.0
#: the 3211's levels: (start, in units of D), level; it ends at 7 D
_STEPS_3211 = ((0.0, 1.0), (3.0, -1.0), (5.0, 1.0), (6.0, -1.0), (7.0, 0.0))
_ZERO: Vec3 = (0.0, 0.0, 0.0)


class PlanError(ValueError):
    """A plan setting that is out of place: ``key``, the value and what is allowed."""

    def __init__(self, key: str, value, allowed: str):
        super().__init__(f"{key} = {value!r}: {allowed}")
        self.key, self.value, self.allowed = key, value, allowed


@dataclass(frozen=True)
class ExcitationPlan:
    """What the excitation law plays (module docstring); all times in s, frequencies in Hz.

    Attributes
    ----------
    axes : tuple of int
        The axes to excite, in order (0 roll, 1 pitch, 2 yaw), each once.
    signal : str
        ``chirp`` or ``3211``.
    amplitude_frac : float
        A / torque limit, in (0, FRAC_MAX].
    f_min_hz, f_max_hz : float
        The band, 0 < f_min < f_max.
    duration_s : float
        One axis window, T.
    taper_s : float
        The chirp's cosine taper at each end of a window (at most T / 4 is used).
    rest_s : float
        Rest between two axis windows.
    lead_s : float
        Rest before the first window (the augmenter's engage ramp runs there).
    tail_s : float
        Rest after the last window.
    """

    axes: tuple = (1,)
    signal: str = "chirp"
    amplitude_frac: float = 0.1
    f_min_hz: float = 0.5
    f_max_hz: float = 10.0
    duration_s: float = 20.0
    taper_s: float = 1.0
    rest_s: float = 3.0
    lead_s: float = 1.0
    tail_s: float = 1.0

    def check(self) -> ExcitationPlan:
        """The plan itself if every setting is allowed, else :class:`PlanError` (one line).

        Returns
        -------
        ExcitationPlan
            ``self``.

        Raises
        ------
        PlanError
            A setting that is not allowed (its name, value and what is allowed).
        """
        ax = self.axes
        if not (isinstance(ax, tuple) and ax and all(a in (0, 1, 2) for a in ax)
                and len(set(ax)) == len(ax)):
            raise PlanError("axes", ax, "1 to 3 distinct axes of 0 (roll), 1 (pitch), 2 (yaw)")
        if self.signal not in SIGNALS:
            raise PlanError("signal", self.signal, "one of " + ", ".join(SIGNALS))
        fin = {k: getattr(self, k) for k in ("amplitude_frac", "f_min_hz", "f_max_hz",
                                             "duration_s", "taper_s", "rest_s", "lead_s",
                                             "tail_s")}
        for k, v in fin.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise PlanError(k, v, "a finite number")
        if not 0.0 < self.amplitude_frac <= FRAC_MAX:
            raise PlanError("amplitude_frac", self.amplitude_frac,
                            f"0 < FRAC <= {FRAC_MAX:g} (a fraction of the axis's torque limit)")
        if not 0.0 < self.f_min_hz < self.f_max_hz:
            raise PlanError("f_min_hz", self.f_min_hz,
                            f"0 < f_min < f_max (f_max = {self.f_max_hz!r} Hz)")
        if self.duration_s <= 0.0:
            raise PlanError("duration_s", self.duration_s, "> 0 s")
        for k in ("taper_s", "rest_s", "lead_s", "tail_s"):
            if fin[k] < 0.0:
                raise PlanError(k, fin[k], ">= 0 s")
        if self.signal == "3211" and self.repeats_3211 < 1:
            raise PlanError("duration_s", self.duration_s,
                            f"at least one 3211 repetition, 14 D = {14.0 * self.delta_3211_s:.3g}"
                            f" s for the band {self.f_min_hz:g}-{self.f_max_hz:g} Hz")
        return self

    # -- the schedule -------------------------------------------------------------------------
    @property
    def taper_used_s(self) -> float:
        """T_w = min(taper_s, T / 4), s."""
        return min(self.taper_s, 0.25 * self.duration_s)

    @property
    def delta_3211_s(self) -> float:
        """The 3211's unit pulse width D = 0.1373 / sqrt(f_min f_max), s."""
        return CENTRE_3211 / math.sqrt(self.f_min_hz * self.f_max_hz)

    @property
    def repeats_3211(self) -> int:
        """Whole 3211 repetitions (14 D each: the multistep and its rest) in one window."""
        return int(self.duration_s / (14.0 * self.delta_3211_s) + 1e-9)

    def band_hz(self) -> tuple[float, float]:
        """The band the signal covers, Hz: [f_min, f_max] for the chirp, the 3211's half-power
        band for its D.

        Returns
        -------
        f_lo_hz, f_hi_hz : float
            The band's ends, Hz.
        """
        if self.signal == "3211":
            d = self.delta_3211_s
            return (BAND_3211[0] / d, BAND_3211[1] / d)
        return (self.f_min_hz, self.f_max_hz)

    @cached_property
    def windows(self) -> tuple:
        """``((axis, start_s, end_s), ...)``: each axis's window in law time."""
        out, t = [], self.lead_s
        for a in self.axes:
            out.append((a, t, t + self.duration_s))
            t += self.duration_s + self.rest_s
        return tuple(out)

    @property
    def total_s(self) -> float:
        """The whole schedule: lead, windows, rests and tail, s."""
        n = len(self.axes)
        return (self.lead_s + n * self.duration_s + (n - 1) * self.rest_s + self.tail_s)


#: what the factory plays when no plan was registered: a pitch chirp at 10 % of the limit
DEFAULT_PLAN = ExcitationPlan()
_plan: ExcitationPlan | None = None


def set_plan(plan: ExcitationPlan | None) -> None:
    """Set the plan the next laws built by :meth:`ExcitationLaw.from_config` play (None: the
    default). The plan is checked here (:class:`PlanError`).

    Parameters
    ----------
    plan : ExcitationPlan or None
        The plan, or None for :data:`DEFAULT_PLAN`.

    Raises
    ------
    PlanError
        A setting of ``plan`` that is not allowed.
    """
    global _plan
    _plan = None if plan is None else plan.check()


def current_plan() -> ExcitationPlan:
    """The plan :meth:`ExcitationLaw.from_config` uses now.

    Returns
    -------
    ExcitationPlan
        The plan last set by :func:`set_plan`, else :data:`DEFAULT_PLAN`.
    """
    return _plan if _plan is not None else DEFAULT_PLAN


# -- the signals, as pure functions -----------------------------------------------------------
def chirp_phase_rad(tau_s: float, f0_hz: float, f1_hz: float, t_s: float) -> float:
    """The logarithmic chirp's phase 2 pi f0 T (k^(tau / T) - 1) / ln k, k = f1 / f0, rad (the
    limit 2 pi f0 tau for k = 1).

    Parameters
    ----------
    tau_s : float
        Time into the window, s.
    f0_hz, f1_hz : float
        The start and end frequencies, Hz.
    t_s : float
        The window's length T, s.

    Returns
    -------
    float
        The phase, rad.
    """
    if f1_hz == f0_hz:
        return 2.0 * math.pi * f0_hz * tau_s
    ln_k = math.log(f1_hz / f0_hz)
    return 2.0 * math.pi * f0_hz * t_s * math.expm1(ln_k * tau_s / t_s) / ln_k


def chirp_freq_hz(tau_s: float, f0_hz: float, f1_hz: float, t_s: float) -> float:
    """The logarithmic chirp's instantaneous frequency f0 (f1 / f0)^(tau / T), Hz.

    Parameters
    ----------
    tau_s : float
        Time into the window, s.
    f0_hz, f1_hz : float
        The start and end frequencies, Hz.
    t_s : float
        The window's length T, s.

    Returns
    -------
    float
        The frequency, Hz.
    """
    return f0_hz * (f1_hz / f0_hz) ** (tau_s / t_s)


def taper(tau_s: float, t_s: float, taper_s: float) -> float:
    """The cosine taper w(tau) of a window of length ``t_s``: 0 outside [0, T], rising as
    0.5 (1 - cos(pi tau / T_w)) over the first ``taper_s``, falling as its mirror image over the
    last, 1 between.

    Parameters
    ----------
    tau_s : float
        Time into the window, s.
    t_s : float
        The window's length T, s.
    taper_s : float
        The taper's length T_w, s.

    Returns
    -------
    float
        w(tau), in [0, 1].
    """
    if tau_s <= 0.0 or tau_s >= t_s:
        return 0.0
    edge = min(tau_s, t_s - tau_s)
    if edge >= taper_s:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * edge / taper_s))


def multistep_3211(x: float) -> float:
    """The unit 3-2-1-1 multistep at ``x`` = time / D: +1 on [0, 3), -1 on [3, 5), +1 on [5, 6),
    -1 on [6, 7), 0 elsewhere, each edge a raised cosine over the 1 / EDGE_3211 after it (so
    the value is exact from 1/8 D after each edge to the next edge).

    Parameters
    ----------
    x : float
        Time over the pulse width D, -.

    Returns
    -------
    float
        The multistep's value, in [-1, 1].
    """
    if x <= 0.0 or x >= 7.0 + 1.0 / EDGE_3211:
        return 0.0
    prev = 0.0
    level = 0.0
    for start, lvl in _STEPS_3211:
        if x < start:
            break
        prev, level, at = level, lvl, start
    s = (x - at) * EDGE_3211
    if s >= 1.0:
        return level
    return prev + (level - prev) * 0.5 * (1.0 - math.cos(math.pi * s))


def excitation(plan: ExcitationPlan, t_s: float) -> tuple[int, float, float]:
    """The unit excitation of ``plan`` at law time ``t_s``: ``(axis, u, f_hz)`` with u in
    [-1, 1] (times A on that axis gives N m), the chirp's instantaneous frequency f_hz (0 for the
    3211 and at rest), and axis -1 at rest (u = 0).

    Parameters
    ----------
    plan : ExcitationPlan
        The schedule.
    t_s : float
        Law time, s.

    Returns
    -------
    axis : int
        0, 1, 2 (roll, pitch, yaw), or -1 at rest.
    u : float
        The unit excitation, in [-1, 1].
    f_hz : float
        The chirp's instantaneous frequency, Hz (0 for the 3211 and at rest).
    """
    for axis, start, end in plan.windows:
        if start < t_s < end:
            tau, big_t = t_s - start, plan.duration_s
            if plan.signal == "chirp":
                f0, f1 = plan.f_min_hz, plan.f_max_hz
                u = taper(tau, big_t, plan.taper_used_s) * math.sin(
                    chirp_phase_rad(tau, f0, f1, big_t))
                return axis, u, chirp_freq_hz(tau, f0, f1, big_t)
            d = plan.delta_3211_s
            rep = int(tau / (14.0 * d))
            if rep >= plan.repeats_3211:
                return axis, 0.0, 0.0
            x = (tau - rep * 14.0 * d) / d
            return axis, (1.0 if rep % 2 == 0 else -1.0) * multistep_3211(x), 0.0
    return -1, 0.0, 0.0


class ExcitationLaw:
    """A law whose u_a is the excitation of ``plan`` (module docstring).

    Parameters
    ----------
    plan : ExcitationPlan
        What to play (checked here: :class:`PlanError`).
    torque_limit_nm : Vec3
        The vehicle's torque limit per axis, N m: A_i = amplitude_frac x torque_limit_nm[i].
    """

    #: the name it is registered under (for a run: mavaug.companion.sysid.excitation_law)
    kind = "sysid"

    @classmethod
    def from_config(cls, law_config, vehicle) -> ExcitationLaw:
        """The factory: the plan of :func:`set_plan` (or :data:`DEFAULT_PLAN`) on
        ``vehicle``'s torque limits. ``law_config`` (the law file's ``[law]`` table) holds no
        excitation setting and is not read.

        Parameters
        ----------
        law_config : LawSettings
            The law file's ``[law]`` table (not read).
        vehicle : VehicleConfig
            The vehicle whose torque limits (N m) scale the excitation.

        Returns
        -------
        ExcitationLaw
            The law at law time 0.
        """
        return cls(current_plan(), vehicle.torque_limit_nm)

    def __init__(self, plan: ExcitationPlan, torque_limit_nm: Vec3):
        self.plan = plan.check()
        lim = tuple(float(x) for x in torque_limit_nm)
        if len(lim) != 3 or not all(math.isfinite(x) and x > 0.0 for x in lim):
            raise PlanError("torque_limit_nm", torque_limit_nm, "3 finite numbers > 0 (N m)")
        #: A per axis, N m
        self.amplitude_nm: Vec3 = tuple(plan.amplitude_frac * x for x in lim)
        self.reset()

    def reset(self) -> None:
        """Back to law time 0 (u_a = 0: the schedule starts with its rest)."""
        self._t = 0.0
        self._u: Vec3 = _ZERO
        self._f: Vec3 = _ZERO
        self._axis = -1

    @property
    def t_s(self) -> float:
        """Law time: the sum of the dt stepped so far, s."""
        return self._t

    @property
    def axis(self) -> int:
        """The axis being excited at the last step (-1 at rest)."""
        return self._axis

    @property
    def finished(self) -> bool:
        """The whole schedule (its tail included) has been played."""
        return self._t >= self.plan.total_s

    def step(self, inp: LawInput, dt_s: float) -> LawOutput:
        """Advance law time by ``dt_s`` and return the excitation there (``inp`` is not read).

        Parameters
        ----------
        inp : LawInput
            The measurement (not read).
        dt_s : float
            The real time since the previous step, s.

        Returns
        -------
        LawOutput
            The excitation u_a (roll, pitch, yaw) at the new law time, N m; 0 in the rests.
        """
        self._t = t = self._t + dt_s
        axis, u, f = excitation(self.plan, t)
        self._axis = axis
        if axis < 0:
            self._u = self._f = _ZERO
            return LawOutput(_ZERO)
        a = u * self.amplitude_nm[axis]
        if axis == 0:
            self._u, self._f = (a, 0.0, 0.0), (f, 0.0, 0.0)
        elif axis == 1:
            self._u, self._f = (0.0, a, 0.0), (0.0, f, 0.0)
        else:
            self._u, self._f = (0.0, 0.0, a), (0.0, 0.0, f)
        return LawOutput(self._u)

    def state_ok(self, limit: float) -> bool:
        """True while law time is finite (the output is bounded by A whatever it is).

        Parameters
        ----------
        limit : float
            The augmenter's ``explode_limit`` (not needed: the output is bounded by A).

        Returns
        -------
        bool
            True while law time is finite.
        """
        return self._t - self._t == 0.0

    def estimates(self) -> dict[str, Vec3]:
        """``exc_nm``: the excitation commanded (before the augmenter), N m; ``exc_f_hz``: the
        chirp's instantaneous frequency on the excited axis (0 elsewhere and for the 3211).

        Returns
        -------
        dict of str to Vec3
            ``exc_nm`` (N m) and ``exc_f_hz`` (Hz), per axis.
        """
        return {"exc_nm": self._u, "exc_f_hz": self._f}
