"""Online per-motor throttle-offset estimate d_hat from ESC speed against the commanded throttle.

Pure: no I/O, no clock (times are passed in), no logging.

Model (the plant's, sitl_plant/motors.py): the motor sees the command T delayed by D, adds the
unknown offset d (Eq. 39), and its speed follows the throttle map through a first-order lag:

    Omega_ss = m (T(t - D) + d) + q            (Eq. 39; Eq. 38 is d = 0)
    tau dOmega/dt = Omega_ss - Omega

The map is affine and the lag linear, so passing the *command* through the same delay and lag
(d = 0) gives a model speed Omega_model, and

    lag(d) = (Omega_meas - Omega_model) / m

exactly: the motor's lag and the command's own transients cancel, and what is left converges to d
with time constant tau. A first-order filter (time constant tau_f) on that raw value rejects rpm
quantisation and noise. One command period dt (ZOH, exact discretisation a = exp(-dt / tau)):

    T_D,k        = (1 - f) T_{k-n} + f T_{k-n-1}          D = (n + f) dt, 0 <= f < 1
    Omega_model <- a Omega_model + (1 - a) (m T_D,k + q)  on each command, predicting the speed at
                                                          the end of the period it starts
    d_raw        = (Omega_meas - Omega_model) / m         on each speed sample of that period
    d_hat       <- d_hat + b (d_raw - d_hat)              b = 1 - exp(-dt_sample / tau_f)

The model starts at the steady state of the first command, so an offset present from the start
is found too. Where T + d leaves [T_min, T_max] the motor clips and d_hat reads the clipped part
only (the true effective offset).

Symbols
-------
============  ============================  =====================================  ============
symbol        name here                     meaning                                unit
============  ============================  =====================================  ============
T             throttle_pct                  commanded throttle (RawCommand)        %
d, d_hat      d_pct, d_hat_pct              true / estimated throttle offset       %
m             slope_rad_s_pct               throttle map slope                     rad/s per %
q             offset_rad_s                  throttle map offset                    rad/s
tau           lag_s                         motor time constant                    s
D             command_delay_s               command-to-motor delay                 s
dt            command_period_s              command period                         s
tau_f         filter_s                      d_hat filter time constant             s
============  ============================  =====================================  ============
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class EstimatorParams:
    """Constants of :class:`ThrustLossEstimator` (symbols in the module docstring).

    Attributes
    ----------
    slope_rad_s_pct, offset_rad_s : float
        Throttle map m, q (Eq. 38).
    lag_s : float
        Motor time constant tau.
    command_period_s : float
        Nominal period dt between RawCommands (default: VehicleConfig's 500 Hz). A wrong value
        only slows the transient: the steady state of d_hat does not depend on dt or D.
    command_delay_s : float
        Delay D from the command to the motor (default: VehicleConfig.input_delay_s).
    filter_s : float
        Time constant tau_f of the d_hat filter.
    fault_threshold_pct : float
        |d_hat| at or above this names the motor faulty.
    fault_clear_pct : float
        A faulty motor is cleared when |d_hat| falls below this (hysteresis).
    silent_after_s : float
        A node with no message for longer than this is reported silent.
    n_motors : int
        Number of motors.
    """

    slope_rad_s_pct: float = 6.06
    offset_rad_s: float = 78.9
    lag_s: float = 0.015
    command_period_s: float = 1.0 / 500.0
    command_delay_s: float = 0.002
    filter_s: float = 0.03
    fault_threshold_pct: float = 5.0
    fault_clear_pct: float = 3.0
    silent_after_s: float = 0.2
    n_motors: int = 4

    def __post_init__(self):
        checks = (
            ("slope_rad_s_pct", self.slope_rad_s_pct > 0.0),
            ("lag_s", self.lag_s >= 0.0),
            ("command_period_s", self.command_period_s > 0.0),
            ("command_delay_s", self.command_delay_s >= 0.0),
            ("filter_s", self.filter_s >= 0.0),
            ("fault_threshold_pct", self.fault_threshold_pct > 0.0),
            ("fault_clear_pct", 0.0 <= self.fault_clear_pct <= self.fault_threshold_pct),
            ("silent_after_s", self.silent_after_s > 0.0),
            ("n_motors", 1 <= self.n_motors <= 20),
        )
        for name, ok in checks:
            v = getattr(self, name)
            if not ok or (isinstance(v, float) and not math.isfinite(v)):
                raise ValueError(f"EstimatorParams.{name} = {v!r} is not allowed")

    @classmethod
    def from_vehicle(cls, vehicle, **overrides) -> EstimatorParams:
        """Parameters from a ``mavaug.config.VehicleConfig`` (map, lag, rate, input delay).

        Parameters
        ----------
        vehicle : VehicleConfig
            The vehicle.
        **overrides
            Fields that replace the vehicle's.

        Returns
        -------
        EstimatorParams
            m (rad/s/%), q (rad/s), the lag (s), the command period and delay (s).
        """
        mc = vehicle.motors
        kw = dict(slope_rad_s_pct=mc.throttle_slope_rad_s_pct,
                  offset_rad_s=mc.throttle_offset_rad_s, lag_s=mc.lag_s,
                  command_period_s=vehicle.control_dt_s, command_delay_s=vehicle.input_delay_s)
        kw.update(overrides)
        return cls(**kw)


@dataclass(frozen=True)
class EstimatorSnapshot:
    """What the estimator knows at ``time_s``.

    Attributes
    ----------
    time_s : float
        Time of the snapshot.
    d_hat_pct : tuple of float or None
        Estimated offset per motor (index 0 = motor 1); None before the motor's first sample.
    faulty_motor : int or None
        1-based motor with the largest |d_hat| among those latched faulty, else None.
    faulty_motors : tuple of int
        Every 1-based motor latched faulty (|d_hat| >= threshold, until < clear).
    silent_motors : tuple of int
        1-based motors with no speed sample for longer than ``silent_after_s``.
    command_silent : bool
        No command for longer than ``silent_after_s``.
    commands, samples : int, tuple of int
        Commands and speed samples used so far.
    """

    time_s: float
    d_hat_pct: tuple
    faulty_motor: int | None
    faulty_motors: tuple
    silent_motors: tuple
    command_silent: bool
    commands: int
    samples: tuple


class ThrustLossEstimator:
    """Per-motor d_hat from commands and measured speeds (model in the module docstring).

    Call :meth:`on_command` for every RawCommand and :meth:`on_speed` for every ESC speed sample,
    in bus order; read :meth:`snapshot`. Non-finite inputs are ignored and counted.

    Parameters
    ----------
    params : EstimatorParams
    start_s : float
        Time from which silence is measured for nodes never heard.
    """

    def __init__(self, params: EstimatorParams, start_s: float = 0.0):
        self.p = params
        n = params.n_motors
        dt = params.command_period_s
        self._a = math.exp(-dt / params.lag_s) if params.lag_s > 0.0 else 0.0
        steps = params.command_delay_s / dt
        self._delay_n = int(math.floor(steps + 1e-9))
        self._delay_f = max(0.0, steps - self._delay_n)
        self._hist: list[list[float]] = []  # newest last, delay_n + 2 entries
        self._model: list[float] | None = None
        self._d_hat: list[float | None] = [None] * n
        self._last_speed_t: list[float | None] = [None] * n
        self._last_cmd_t: float | None = None
        self._faulty = [False] * n
        self._start_s = start_s
        self.commands = 0
        self.samples = [0] * n
        self.rejected = 0

    def reset(self, start_s: float = 0.0) -> None:
        """Forget everything (a new flight).

        Parameters
        ----------
        start_s : float
            The new flight's start time, s (the clock of :meth:`on_command`'s ``t_s``).
        """
        self.__init__(self.p, start_s)

    def on_command(self, t_s: float, throttle_pct) -> None:
        """A command period starts at ``t_s`` with per-motor throttle ``throttle_pct`` (%).

        Steps the model over that period, so it predicts the speed at the period's end.

        Parameters
        ----------
        t_s : float
            The period's start, s.
        throttle_pct : sequence of float
            Throttle per motor, %; a short or non-finite one is counted and skipped.
        """
        n = self.p.n_motors
        if len(throttle_pct) < n or not all(math.isfinite(x) for x in throttle_pct[:n]):
            self.rejected += 1
            return
        cmd = [float(x) for x in throttle_pct[:n]]
        m, q = self.p.slope_rad_s_pct, self.p.offset_rad_s
        if self._model is None:
            self._hist = [cmd] * (self._delay_n + 2)
            self._model = [m * x + q for x in cmd]
        self._hist.append(cmd)
        del self._hist[0]
        f = self._delay_f
        t_a = self._hist[-1 - self._delay_n]
        t_b = self._hist[-2 - self._delay_n]
        a = self._a
        model = self._model
        for i in range(n):
            t_d = (1.0 - f) * t_a[i] + f * t_b[i]
            model[i] = a * model[i] + (1.0 - a) * (m * t_d + q)
        self._last_cmd_t = t_s
        self.commands += 1

    def on_speed(self, t_s: float, motor: int, omega_rad_s: float) -> None:
        """A speed sample of ``motor`` (1-based), rad/s, at ``t_s``.

        Parameters
        ----------
        t_s : float
            The sample's time, s.
        motor : int
            The motor, 1-based.
        omega_rad_s : float
            Its speed, rad/s; an unknown motor or a non-finite speed is counted and skipped.
        """
        i = motor - 1
        if not (0 <= i < self.p.n_motors) or not math.isfinite(omega_rad_s):
            self.rejected += 1
            return
        prev_t = self._last_speed_t[i]
        self._last_speed_t[i] = t_s
        self.samples[i] += 1
        if self._model is None:
            return
        raw = (omega_rad_s - self._model[i]) / self.p.slope_rad_s_pct
        d = self._d_hat[i]
        if d is None or self.p.filter_s <= 0.0:
            d = raw
        else:
            dt = self.p.command_period_s if prev_t is None else max(t_s - prev_t, 0.0)
            # several samples stamped alike (a burst read at one poll) each count one period
            dt = dt if dt > 0.0 else self.p.command_period_s
            d += (1.0 - math.exp(-dt / self.p.filter_s)) * (raw - d)
        self._d_hat[i] = d
        mag = abs(d)
        if mag >= self.p.fault_threshold_pct:
            self._faulty[i] = True
        elif mag < self.p.fault_clear_pct:
            self._faulty[i] = False

    def silent_motors(self, now_s: float) -> tuple:
        """1-based motors with no speed sample for longer than ``silent_after_s``.

        Parameters
        ----------
        now_s : float
            The time now, s.

        Returns
        -------
        tuple of int
            The silent motors.
        """
        lim = self.p.silent_after_s
        return tuple(i + 1 for i, t in enumerate(self._last_speed_t)
                     if now_s - (self._start_s if t is None else t) > lim)

    def snapshot(self, now_s: float) -> EstimatorSnapshot:
        """The estimate at ``now_s`` (see :class:`EstimatorSnapshot`).

        Parameters
        ----------
        now_s : float
            The time now, s.

        Returns
        -------
        EstimatorSnapshot
            d per motor (%), the faulty and silent motors, the counters.
        """
        faulty = tuple(i + 1 for i, f in enumerate(self._faulty) if f)
        worst = max(faulty, key=lambda mo: abs(self._d_hat[mo - 1])) if faulty else None
        t_cmd = self._start_s if self._last_cmd_t is None else self._last_cmd_t
        return EstimatorSnapshot(
            time_s=now_s, d_hat_pct=tuple(self._d_hat), faulty_motor=worst,
            faulty_motors=faulty, silent_motors=self.silent_motors(now_s),
            command_silent=now_s - t_cmd > self.p.silent_after_s, commands=self.commands,
            samples=tuple(self.samples))
