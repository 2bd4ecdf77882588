"""The plant's stepping loop: sensors, baseline, torque delay, mixer, motors and rigid body.

One control tick k (period dt = 1 / control_rate_hz) is ``substeps`` physics steps
(dt_phys = dt / substeps):

1. :meth:`Plant.sense` measures the state at t_k = k dt (seeded Gaussian gyro and attitude noise,
   optional first-order sensor lag), reads the reference at t_k and runs the baseline -> u_b.
2. :meth:`Plant.advance` saturates u = sat(u_b + u_a) at the torque limit, mixes it to throttles
   (held over the period), pushes them through a FIFO of N = round(delay / dt_phys) physics steps
   (delay = input_delay_s + extra_input_delay_s), and integrates motors and rigid body for
   ``substeps`` physics steps; scenario events fire at their physics step (a delay event resizes
   the FIFO). An arm load adds its weight and inertia (about the pivot, or about the shifted
   centre of mass: dynamics.py). Plain floats on the hot path; noise in blocks from the
   ``numpy.random.Generator``.

| name                 | meaning                                               | unit  |
|----------------------|-------------------------------------------------------|-------|
| dt_s                 | control period                                        | s     |
| physics_dt_s         | physics step                                          | s     |
| u_b_nm, u_a_nm       | baseline and augmentation torque                      | N m   |
| u_cmd_nm             | saturated torque sent to the mixer                    | N m   |
| input_delay_steps    | FIFO length                                           | steps |
| accel_m_s2           | specific force of gravity in the body frame R^T[0,0,-g] | m/s^2 |
"""

from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple

import numpy as np

from mavaug.config import ScenarioConfig, VehicleConfig
from sitl_plant import dynamics as dyn
from sitl_plant.baseline import make_baseline
from sitl_plant.faults import FaultState, apply_event, load_points_m, loaded_rigid_body, \
    no_faults, resolved_events, thrust_moment_shift_nm, with_engine_fail, with_load, with_motor_d
from sitl_plant.mixer import Mixer
from sitl_plant.motors import MotorBank, motor_params
from sitl_plant.scenario import EventTimeline, Reference

Vec3 = tuple[float, float, float]

_NOISE_BLOCK = 4096


class Telemetry(NamedTuple):
    """What the flight controller reports at tick k (measured, not true, state).

    ``motor_throttle_pct`` is the throttle the motors see (after delay, SIM_ENGINE_MUL, d and
    clipping) at the end of the previous physics step. (A named tuple: one is made per tick.)
    """

    tick: int
    time_s: float
    q_wxyz: tuple[float, float, float, float]
    euler_rad: Vec3
    omega_rad_s: Vec3
    accel_m_s2: Vec3
    u_b_nm: Vec3
    ref_euler_rad: Vec3
    motor_speed_rad_s: tuple[float, ...]
    motor_throttle_pct: tuple[float, ...]


class StepInfo(NamedTuple):
    """What one :meth:`Plant.advance` applied."""

    u_cmd_nm: Vec3
    u_a_applied_nm: Vec3


class TrueState(NamedTuple):
    """The noise-free state."""

    euler_rad: Vec3
    omega_rad_s: Vec3
    q_wxyz: tuple[float, float, float, float]


class PitchConstants(NamedTuple):
    """What the test-bed's step reads, now (the events change the last three): the sensor lag's
    gain (-), attitude and gyro noise sigma (rad, rad/s), the damping (N m s/rad, per axis),
    per motor the pitch moment per Omega^2 (N m s^2) and the FIFO's fill (%), I_yy (kg m^2),
    the pendulum and the loads' moments (N m)."""

    sense_gain: float
    attitude_sigma_rad: float
    gyro_sigma_rad_s: float
    damping_nm_s_rad: Vec3
    k_pitch_nm_s2: tuple[float, ...]
    fifo_fill_pct: tuple[float, ...]
    iyy_kg_m2: float
    pendulum_nm: float
    load_pitch_nm: float


class AttitudeConstants(NamedTuple):
    """What the 3-DOF step reads, now (the events change the last three): the sensor lag's gain
    (-), attitude and gyro noise sigma (rad, rad/s), the principal inertia (kg m^2) and damping
    (N m s/rad), per motor the roll, pitch and yaw moments per Omega^2 (N m s^2) and the FIFO's
    fill (%), k_T (N s^2), and with loads c (m), J and J^-1 (row-major, kg m^2 and its
    inverse; None unloaded)."""

    sense_gain: float
    attitude_sigma_rad: float
    gyro_sigma_rad_s: float
    inertia_kg_m2: Vec3
    damping_nm_s_rad: Vec3
    k_roll_nm_s2: tuple[float, ...]
    k_pitch_nm_s2: tuple[float, ...]
    k_yaw_nm_s2: tuple[float, ...]
    fifo_fill_pct: tuple[float, ...]
    k_thrust_n_s2: float
    com_xy_m: tuple[float, float]
    inertia_matrix: tuple[float, ...] | None
    inertia_inv: tuple[float, ...] | None


class Plant:
    """The SITL multirotor plant (docs/CONTRACTS.md "Plant").

    Parameters
    ----------
    vehicle : VehicleConfig
        Physics, motors, baseline and sensors.
    scenario : ScenarioConfig or None
        Reference and fault events; None = zero reference, no events.
    rng : numpy.random.Generator or None
        Sensor-noise source; default ``default_rng(vehicle.sensors.seed)``.
    """

    def __init__(self, vehicle: VehicleConfig, scenario: ScenarioConfig | None = None,
                 rng: np.random.Generator | None = None):
        self.vehicle = vehicle
        self.scenario = scenario
        self.rng = rng if rng is not None else np.random.default_rng(vehicle.sensors.seed)
        self.pitch_mode = vehicle.mode == "pitch"
        self.dt_s = vehicle.control_dt_s
        self.substeps = vehicle.substeps
        self.physics_dt_s = self.dt_s / self.substeps
        self.tick = 0

        self.motor = motor_params(vehicle)
        self.mixer = Mixer(vehicle.frame, vehicle.arm_length_m, self.motor,
                           pitch_only=self.pitch_mode)
        self.n_motors = self.mixer.n
        self.motors = MotorBank(self.motor, self.physics_dt_s, self.n_motors)
        self.thrust_total_n = vehicle.mass_kg * dyn.GRAVITY_M_S2
        self.torque_limit_nm = tuple(vehicle.torque_limit_nm)
        self.baseline = make_baseline(vehicle, self.dt_s,
                                      axes=(1,) if self.pitch_mode else (0, 1, 2))
        self.reference = Reference(scenario.reference if scenario else None)
        self.timeline = EventTimeline(resolved_events(scenario, self.motor), self.physics_dt_s)
        #: (time_s, event) of every event applied so far
        self.fired_events: list[tuple[float, object]] = []

        # rotor moment coefficients: thrust k_T Omega^2 at (x, y), drag s k_Q Omega^2
        kt, kq = self.motor.k_thrust_n_s2, self.motor.k_drag_nm_s2
        self._k_roll = [-y * kt for _, y in self.mixer.arm_xy_m]
        self._k_pitch = [x * kt for x, _ in self.mixer.arm_xy_m]
        self._k_yaw = [s * kq for s in self.mixer.spin_sign]

        # rigid-body state
        self._inertia = tuple(vehicle.inertia_kg_m2)
        self._damping = tuple(vehicle.damping_nm_s_rad)
        self._theta_rad = 0.0
        self._q_rad_s = 0.0
        self._quat = (1.0, 0.0, 0.0, 0.0)
        self._omega = (0.0, 0.0, 0.0)

        # faults
        self._faults = no_faults(self.n_motors)
        self._apply_faults()  # sets the load and pendulum moments and the loaded rigid body

        # torque delay FIFO of mixed throttles, one entry per physics step
        hover = self.mixer.throttle_pct((0.0, 0.0, 0.0), self.thrust_total_n)
        self._motor_command_pct = tuple(hover)
        self._fifo: deque = deque()
        self._fifo_fill = hover
        self._extra_delay_s = 0.0
        self._resize_fifo()

        # sensors
        sc = vehicle.sensors
        self._gyro_sigma = sc.gyro_noise_rad_s
        self._att_sigma = sc.attitude_noise_rad
        self._sense_gain = 1.0 if sc.lag_s <= 0.0 else 1.0 - math.exp(-self.dt_s / sc.lag_s)
        self._meas_euler = [0.0, 0.0, 0.0]
        self._meas_omega = [0.0, 0.0, 0.0]
        self._noise: list[float] = []
        self._noise_i = 0
        self._tel: Telemetry | None = None
        self._tel_tick = -1

    # -- properties ---------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Time of the current tick, k dt, s."""
        return self.tick * self.dt_s

    @property
    def extra_input_delay_s(self) -> float:
        """Extra delay on the torque command (physics-rate FIFO), s."""
        return self._extra_delay_s

    @extra_input_delay_s.setter
    def extra_input_delay_s(self, value: float) -> None:
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"extra_input_delay_s {value!r}: allowed a finite number >= 0")
        self._extra_delay_s = float(value)
        self._resize_fifo()

    @property
    def input_delay_steps(self) -> int:
        """Length of the torque FIFO, physics steps."""
        return self._delay_steps

    @property
    def truth(self) -> TrueState:
        """The noise-free state."""
        if self.pitch_mode:
            th = self._theta_rad
            return TrueState((0.0, th, 0.0), (0.0, self._q_rad_s, 0.0),
                             (math.cos(0.5 * th), 0.0, math.sin(0.5 * th), 0.0))
        return TrueState(dyn.quat_to_euler(self._quat), self._omega, self._quat)

    @property
    def motor_command_pct(self) -> tuple[float, ...]:
        """The flight controller's per-motor throttle from the last advance, %: the mixer's
        output before the delay and before any fault (d, SIM_ENGINE_*) acts on it. This is what
        an ESC bus carries as the command (RawCommand)."""
        return self._motor_command_pct

    @property
    def pitch_constants(self) -> PitchConstants:
        """The constants of the test-bed's step (for the campaign's batch core)."""
        return PitchConstants(self._sense_gain, self._att_sigma, self._gyro_sigma, self._damping,
                              tuple(self._k_pitch), tuple(self._fifo_fill), self._iyy,
                              self._pendulum_nm, self._load_pitch_nm)

    @property
    def attitude_constants(self) -> AttitudeConstants:
        """The constants of the 3-DOF step (for the campaign's batch core)."""
        return AttitudeConstants(
            self._sense_gain, self._att_sigma, self._gyro_sigma, self._inertia, self._damping,
            tuple(self._k_roll), tuple(self._k_pitch), tuple(self._k_yaw),
            tuple(self._fifo_fill), self.motor.k_thrust_n_s2, self._com_xy, self._j, self._j_inv)

    def fire_due(self, physics_step: int) -> list:
        """Apply the events due at ``physics_step`` (and those before), as advance does.

        Parameters
        ----------
        physics_step : int
            The physics step counted from t = 0.

        Returns
        -------
        list of EventConfig
            The events fired now, in time order (a ``"delay"`` one has resized the torque
            FIFO to ``input_delay_steps``).
        """
        return self._fire(physics_step)

    @property
    def faults(self) -> FaultState:
        """The faults acting now."""
        return self._faults

    # -----------------------------------------------------------------------------------------
    # faults

    def set_motor_d(self, motor: int, d_pct: float) -> None:
        """Throttle offset d of ``motor`` (1-based), in [-100, 100] % (Eq. 39).

        Parameters
        ----------
        motor : int
            The motor, 1-based.
        d_pct : float
            The offset d, %.

        Raises
        ------
        ValueError
            ``motor`` or ``d_pct`` out of range.
        """
        self._faults = with_motor_d(self._faults, motor, d_pct)
        self._apply_faults()

    def set_engine_fail(self, mask: int, mul: float) -> None:
        """ArduPilot SIM_ENGINE_FAIL (bit i-1 = motor i) and SIM_ENGINE_MUL.

        Parameters
        ----------
        mask : int
            SIM_ENGINE_FAIL, bit i - 1 for motor i.
        mul : float
            SIM_ENGINE_MUL, the masked motors' throttle multiplier (>= 0), -.

        Raises
        ------
        ValueError
            ``mask`` or ``mul`` out of range.
        """
        self._faults = with_engine_fail(self._faults, mask, mul)
        self._apply_faults()

    def set_load(self, arm: int, mass_kg: float, arm_fraction: float = 1.0) -> None:
        """A point mass ``mass_kg`` on ``arm`` (1-based), at ``arm_fraction`` of it (1 = tip).

        Parameters
        ----------
        arm : int
            The arm, 1-based.
        mass_kg : float
            The load, kg (>= 0).
        arm_fraction : float
            Where on the arm, in [0, 1] of its length from the centre.

        Raises
        ------
        ValueError
            ``arm``, ``mass_kg`` or ``arm_fraction`` out of range.
        """
        self._faults = with_load(self._faults, arm, mass_kg, arm_fraction)
        self._apply_faults()

    def clear_faults(self) -> None:
        """Remove every fault."""
        self._faults = no_faults(self.n_motors)
        self._apply_faults()

    def _apply_faults(self) -> None:
        f = self._faults
        self.motors.set_faults(f.d_pct, f.engine_fail_mask, f.engine_mul)
        g = dyn.GRAVITY_M_S2
        at = load_points_m(self.mixer.arm_xy_m, f)   # the arm tips, bit for bit, at fraction 1
        self._load_pitch_nm = -g * sum(x * m for (x, _), m in zip(at, f.load_kg))
        m_total = self.vehicle.mass_kg + sum(f.load_kg)
        self._pendulum_nm = m_total * g * self.vehicle.com_offset_m
        # test-bed: I_yy about the pivot; 3-DOF: c, J about c and J^-1 (None when unloaded)
        self._iyy, self._com_xy, self._j, self._j_inv = loaded_rigid_body(
            self.vehicle, at, f.load_kg)

    def _resize_fifo(self) -> None:
        n = int(round((self.vehicle.input_delay_s + self._extra_delay_s) / self.physics_dt_s))
        fifo = self._fifo
        while len(fifo) > n:
            fifo.popleft()
        fill = fifo[0] if fifo else self._fifo_fill
        while len(fifo) < n:
            fifo.appendleft(fill)
        self._delay_steps = n

    # -----------------------------------------------------------------------------------------
    # stepping

    def _refill_noise(self) -> None:
        self._noise = self.rng.standard_normal(_NOISE_BLOCK).tolist()
        self._noise_i = 0

    def sense(self) -> Telemetry:
        """Measure tick k, read the reference at k dt, run the baseline (idempotent per tick).

        Returns
        -------
        Telemetry
            The flight controller's report of tick k.
        """
        if self._tel_tick == self.tick:
            return self._tel
        t_s = self.tick * self.dt_s
        a = self._sense_gain
        me, mo = self._meas_euler, self._meas_omega
        gs, asg = self._gyro_sigma, self._att_sigma
        g = dyn.GRAVITY_M_S2
        if self.pitch_mode:
            th = self._theta_rad
            me[1] += a * (th - me[1])
            mo[1] += a * (self._q_rad_s - mo[1])
            th_m, q_m = me[1], mo[1]
            if gs > 0.0 or asg > 0.0:
                if self._noise_i + 2 > len(self._noise):
                    self._refill_noise()
                i = self._noise_i
                nz = self._noise
                th_m += asg * nz[i]
                q_m += gs * nz[i + 1]
                self._noise_i = i + 2
            euler = (0.0, th_m, 0.0)
            omega = (0.0, q_m, 0.0)
            quat = (math.cos(0.5 * th_m), 0.0, math.sin(0.5 * th_m), 0.0)
            accel = (g * math.sin(th), 0.0, -g * math.cos(th))
        else:
            e_true = dyn.quat_to_euler(self._quat)
            w_true = self._omega
            for k in range(3):
                me[k] += a * (e_true[k] - me[k])
                mo[k] += a * (w_true[k] - mo[k])
            e, w = list(me), list(mo)
            if gs > 0.0 or asg > 0.0:
                if self._noise_i + 6 > len(self._noise):
                    self._refill_noise()
                i = self._noise_i
                nz = self._noise
                for k in range(3):
                    e[k] += asg * nz[i + k]
                    w[k] += gs * nz[i + 3 + k]
                self._noise_i = i + 6
            euler = (e[0], e[1], e[2])
            omega = (w[0], w[1], w[2])
            quat = dyn.euler_to_quat(euler)
            gx, gy, gz = dyn.gravity_body_down(self._quat)
            accel = (-g * gx, -g * gy, -g * gz)
        ref = self.reference.euler_rad(t_s)
        u_b = self.baseline.step(euler, omega, ref)
        tel = Telemetry(self.tick, t_s, quat, euler, omega, accel, u_b, ref,
                        tuple(self.motors.omega_rad_s), tuple(self.motors.throttle_eff_pct))
        self._tel, self._tel_tick = tel, self.tick
        return tel

    def advance(self, u_a_nm=(0.0, 0.0, 0.0)) -> StepInfo:
        """Apply u = sat(u_b + u_a) and integrate one control period; tick += 1. Returns the
        :class:`StepInfo`: the saturated command and the part of u_a that was applied.

        Parameters
        ----------
        u_a_nm : sequence of 3 float
            Augmentation torque (roll, pitch, yaw), N m.

        Returns
        -------
        StepInfo
            The saturated command u (N m) and the u_a applied, sat(u_b + u_a) - u_b (N m).
        """
        tel = self._tel if self._tel_tick == self.tick else self.sense()
        ub = tel.u_b_nm
        lim = self.torque_limit_nm
        u = [0.0, 0.0, 0.0]
        for k in range(3):
            v = ub[k] + u_a_nm[k]
            m = lim[k]
            u[k] = m if v > m else (-m if v < -m else v)
        u_cmd = (u[0], u[1], u[2])
        thr = self.mixer.throttle_pct(u_cmd, self.thrust_total_n)
        self._motor_command_pct = tuple(thr)
        if self.pitch_mode:
            self._pitch_substeps(thr)
        else:
            self._attitude_substeps(thr)
        self.tick += 1
        return StepInfo(u_cmd, (u_cmd[0] - ub[0], u_cmd[1] - ub[1], u_cmd[2] - ub[2]))

    def _pitch_substeps(self, thr) -> None:
        """The physics steps of one control period in pitch mode: the throttles ``thr`` (%)
        through the FIFO and the motors, the pitch dynamics (theta rad, q rad/s) integrated,
        the events fired at their physics step."""
        fifo = self._fifo
        step_motors = self.motors.step
        tl = self.timeline
        j0 = self.tick * self.substeps
        dt = self.physics_dt_s
        kp = self._k_pitch
        th, q = self._theta_rad, self._q_rad_s
        iyy, ayy = self._iyy, self._damping[1]
        pend, load = self._pendulum_nm, self._load_pitch_nm
        sin, cos = math.sin, math.cos
        nxt = tl.next_step           # changes only when an event fires
        for s in range(self.substeps):
            if j0 + s >= nxt:
                self._theta_rad, self._q_rad_s = th, q
                self._fire(j0 + s)
                iyy, pend, load = self._iyy, self._pendulum_nm, self._load_pitch_nm
                nxt = tl.next_step
            fifo.append(thr)
            om = step_motors(fifo.popleft())
            tau = 0.0
            for k, w in zip(kp, om):
                tau += k * w * w
            # dyn.pitch_step inline, the same operations in order (tests/unit/test_lean_tick)
            tau = tau + (-pend * sin(th) + load * cos(th))
            q = q + dt * (ayy * q + tau) / iyy
            th = th + dt * q
        self._theta_rad, self._q_rad_s = th, q

    def _attitude_substeps(self, thr) -> None:
        """The physics steps of one control period in attitude mode: the throttles ``thr`` (%)
        through the FIFO and the motors, the rotor moments (N m; shifted with a load's centre
        of mass), the 3-DOF rigid body (quaternion, omega rad/s) stepped, the events fired."""
        fifo = self._fifo
        step_motors = self.motors.step
        tl = self.timeline
        j0 = self.tick * self.substeps
        dt = self.physics_dt_s
        kp = self._k_pitch
        n = self.n_motors
        kr, ky = self._k_roll, self._k_yaw
        quat, omega = self._quat, self._omega
        inertia, damping = self._inertia, self._damping
        nxt = tl.next_step
        for s in range(self.substeps):
            if j0 + s >= nxt:
                self._quat, self._omega = quat, omega
                self._fire(j0 + s)
                nxt = tl.next_step
            fifo.append(thr)
            om = step_motors(fifo.popleft())
            tr = tp = ty = w2_sum = 0.0
            for i in range(n):
                w2 = om[i] * om[i]
                tr += kr[i] * w2
                tp += kp[i] * w2
                ty += ky[i] * w2
                w2_sum += w2
            if self._j is not None:  # rotor moments about the shifted centre of mass
                dr, dp = thrust_moment_shift_nm(self._com_xy, self.motor.k_thrust_n_s2 * w2_sum)
                tr, tp = tr + dr, tp + dp
            quat, omega = dyn.attitude_step(quat, omega, (tr, tp, ty), dt, inertia, damping,
                                            self._j, self._j_inv)
        self._quat, self._omega = quat, omega

    def _fire(self, physics_step: int) -> list:
        due = self.timeline.pop_due(physics_step)
        for ev in due:
            if ev.kind == "delay":           # the torque FIFO grows (or shrinks) from here
                self.extra_input_delay_s = ev.delay_s
            else:
                self._faults = apply_event(self._faults, ev)
            self.fired_events.append((physics_step * self.physics_dt_s, ev))
        self._apply_faults()
        return due
