"""PyFlyt's QuadX (a Crazyflie 2.x on pybullet) as a MAVLink vehicle for ``mavaug connect``.

Written against mavaug's wire contract only (docs/INTEGRATION.md, "The contract, from the flight
controller's side", and docs/MAVLINK.md), with pymavlink: no mavaug import, so it runs in the
simulator's own environment. PyFlyt is not patched; two of its objects are wrapped:

- the innermost PID of its own cascade (angle P -> rate PID -> mixer, flight mode 3: roll, pitch,
  yaw angle and height). Its output, the normalised body torque command the mixer takes, is the
  baseline u_b. :class:`AugmentedRatePid` sends u_b with the gyro the PID used as one tick,
  waits for the companion's u_a echoing the tick (lockstep), and hands sat(u_b + u_a) to
  PyFlyt's mixer and motor saturation, which run as they always do;
- :class:`FaultyQuadX`, a QuadX that also applies a point load (a downward force at a point of
  the frame) each physics step. A thrust loss scales one motor's thrust and drag coefficients.

Symbols and units (body axes roll, pitch, yaw):

==============  ==========================================================  ======
symbol          meaning                                                     unit
==============  ==========================================================  ======
u_b, u_a        the baseline's and the companion's torque, normalised       1
T_i             TRQ_LIM_{R,P,Y}: the torque a normalised 1 stands for       N m
dt              the control period, 1 / SIM_RATE_HZ (one physics step)      s
t_k             HIGHRES_IMU / ACTUATOR_CONTROL_TARGET time_usec of tick k   us
==============  ==========================================================  ======

PyFlyt's body frame is FLU (x forward, y left, z up) in an ENU world; MAVLink's is FRD in NED.
The bridge sends rates and torques in FRD (y and z negated) and turns u_a back, so that mavaug
sees what a PX4 or ArduPilot vehicle would send. PyFlyt's mixer is not linear in the torque
(thrust ~ throttle^2): T_i is its slope at hover, the torque one unit of command adds there.

Run (docs: examples/pyflyt_bridge/README.md)::

    mavaug connect udp:127.0.0.1:14600 --law l1 --config examples/pyflyt_bridge/cf2x.toml
    python examples/pyflyt_bridge/bridge.py --companion 127.0.0.1:14600 --fault load

It prints one line ``bridge: {...}`` of JSON at the end: the attitude error and motor-command
figures over the window after the fault (:func:`window_metrics`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import sys
import time
from dataclasses import asdict, dataclass

os.environ.setdefault("MAVLINK20", "1")  # MAVLink 2 (docs/MAVLINK.md: MAVLink 2, common dialect)

import numpy as np  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

SYSID, COMPID = 1, 1             # the vehicle: mavaug takes telemetry from 1/1 only
COMPANION = (1, 191)             # mavaug: u_a is taken from 1/191 only
G_M_S2 = 9.81
#: ACTUATOR_CONTROL_TARGET controls[7]: the report on the u_a applied over the previous tick
APPLIED_COMPANION, APPLIED_DROPPED = 2.0, 3.0
#: the vehicle's guard: a transition of the applied u_a moves at most this many torque limits
#: per second (docs/INTEGRATION.md: 1 % of the limit a tick at 500 Hz)
GUARD_SLEW_FRAC_PER_S = 5.0
#: PyFlyt's rate PID clamps its output to +-1; the sum u_b + u_a is clamped the same way
U_NORM_MAX = 1.0
FLU_TO_FRD = np.array([1.0, -1.0, -1.0])
#: ENU -> NED: swap x and y, negate z (a rotation matrix, its own inverse)
ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


# ----------------------------------------------------------------------------------------------
# the pure parts: frames, the guard, the figures


def frd_from_enu_flu(r_enu_flu: np.ndarray) -> np.ndarray:
    """R_ned_frd (body FRD to NED) from PyFlyt's R_enu_flu (body FLU to ENU), both 3x3."""
    return ENU_TO_NED @ r_enu_flu @ np.diag(FLU_TO_FRD)


def euler_zyx_rad(r: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad, ZYX) of the rotation matrix ``r`` (body to world)."""
    pitch = -math.asin(max(-1.0, min(1.0, float(r[2, 0]))))
    return (math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0]))


def quat_wxyz(r: np.ndarray) -> tuple[float, float, float, float]:
    """The unit quaternion (w, x, y, z) of the rotation matrix ``r``, w >= 0."""
    tr = float(np.trace(r))
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s)
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1e-12, 1.0 + r[i, i] - r[j, j] - r[k, k]))
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (r[j, i] + r[i, j]) / s
        v[k] = (r[k, i] + r[i, k]) / s
        q = ((r[k, j] - r[j, k]) / s, *v)
    n = math.sqrt(sum(x * x for x in q))
    q = tuple(float(x) / n for x in q)
    return q if q[0] >= 0.0 else tuple(-x for x in q)


def attitude_error_rad(r: np.ndarray, r_sp: np.ndarray) -> float:
    """The angle of the rotation from the set point ``r_sp`` to the attitude ``r``, rad."""
    c = (float(np.trace(r_sp.T @ r)) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, c)))


class AppliedGuard:
    """The vehicle's guard on the applied u_a (docs/INTEGRATION.md, "What the flight controller
    must accept"), in normalised units per axis.

    While tracking, the companion's u_a passes unchanged. A tick with no valid u_a, and every
    u_a flagged as in a transition (controls[7] = 1), moves the applied value towards its target
    (0, or that u_a) by at most ``GUARD_SLEW_FRAC_PER_S * dt`` per tick; tracking resumes once
    an unflagged u_a is reached within one such step on every axis.
    """

    def __init__(self, dt_s: float):
        self.step = GUARD_SLEW_FRAC_PER_S * dt_s
        self.applied = np.zeros(3)
        self.tracking = False

    def apply(self, u_a: np.ndarray | None, transition: bool) -> np.ndarray:
        """The u_a to fly this tick (normalised), given the companion's (None: none valid)."""
        if u_a is not None and self.tracking and not transition:
            self.applied = u_a.copy()
            return self.applied
        target = np.zeros(3) if u_a is None else u_a
        if u_a is None or transition:
            self.tracking = False
        d = np.clip(target - self.applied, -self.step, self.step)
        limited = bool(np.any(np.abs(target - self.applied) > self.step))
        self.applied = self.applied + d
        if not limited and u_a is not None and not transition:
            self.tracking = True
        return self.applied


@dataclass(frozen=True)
class WindowMetrics:
    """The figures of one run over the window after the fault.

    Attributes
    ----------
    avg_err_deg, peak_err_deg : float
        Mean and largest attitude error (the angle from the set point), deg.
    motor_step_rms_pct : float
        RMS over the window and the four motors of the tick-to-tick change of the motor
        commands (PyFlyt's pwm, 0..1 of full throttle), in % of full throttle: the chatter.
    diff_step_rms_pct : float
        The same for the differential part of the commands (each motor's less the mean of the
        four), the part that makes torque; PyFlyt's height loop alone moves the common part.
    """

    avg_err_deg: float
    peak_err_deg: float
    motor_step_rms_pct: float
    diff_step_rms_pct: float


def window_metrics(t_s: np.ndarray, err_rad: np.ndarray, pwm: np.ndarray, t0_s: float,
                   span_s: float) -> WindowMetrics:
    """The :class:`WindowMetrics` over t0_s <= t < t0_s + span_s.

    Parameters
    ----------
    t_s : (n,) array
        Vehicle time of each tick, s.
    err_rad : (n,) array
        Attitude error after each tick, rad.
    pwm : (n, 4) array
        Motor commands of each tick, 0..1.
    """
    w = (t_s >= t0_s) & (t_s < t0_s + span_s)
    idx = np.flatnonzero(w)
    if idx.size < 2:
        raise ValueError(f"the window [{t0_s}, {t0_s + span_s}) s holds {idx.size} ticks")
    steps = pwm[idx] - pwm[idx - 1]
    diff = steps - steps.mean(axis=1, keepdims=True)
    return WindowMetrics(float(np.degrees(err_rad[idx].mean())),
                         float(np.degrees(err_rad[idx].max())),
                         float(100.0 * math.sqrt(np.mean(steps ** 2))),
                         float(100.0 * math.sqrt(np.mean(diff ** 2))))


# ----------------------------------------------------------------------------------------------
# the wire


class Wire:
    """The vehicle's MAVLink side on one UDP socket, towards the companion's ``udp:`` port.

    Parameters
    ----------
    companion : (host, port)
        Where ``mavaug connect udp:HOST:PORT`` listens.
    params : dict
        name -> (value, MAV_PARAM_TYPE, writable): what PARAM_REQUEST_READ / _LIST are answered.
    """

    def __init__(self, companion: tuple[str, int], params: dict):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.peer = companion
        self.tx = mavlink.MAVLink(None, srcSystem=SYSID, srcComponent=COMPID)
        self.rx = mavlink.MAVLink(None)
        self.rx.robust_parsing = True
        self.params = params
        self.names = list(params)
        #: the companion said MAV_STATE_ACTIVE or sent u_a since its last lockstep miss
        self.companion_live = False
        #: time_usec -> (u_a normalised FRD, transition) of echoes not yet used
        self.echoes: dict = {}

    def pack(self, msg) -> bytes:
        buf = msg.pack(self.tx)
        self.tx.seq = (self.tx.seq + 1) % 256
        return buf

    def send(self, *msgs) -> None:
        """Send ``msgs`` as one datagram to the companion."""
        self.sock.sendto(b"".join(self.pack(m) for m in msgs), self.peer)

    def heartbeat(self):
        base = (mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
                | mavlink.MAV_MODE_FLAG_HIL_ENABLED)
        return self.tx.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC,
                                        base, 0, mavlink.MAV_STATE_ACTIVE)

    def _param_value(self, name: str):
        value, ptype, _ = self.params[name]
        # an INT32 travels as its value cast to float (PARAM_ENCODE_C_CAST), as mavaug reads it
        return self.tx.param_value_encode(name.encode(), float(value), ptype, len(self.names),
                                          self.names.index(name))

    def poll(self, timeout_s: float) -> None:
        """Read what arrives within ``timeout_s`` (at least one datagram if one is waiting)."""
        self.sock.settimeout(max(0.0, timeout_s))
        try:
            data, addr = self.sock.recvfrom(65536)
        except (TimeoutError, BlockingIOError):
            return
        self._handle(data, addr)
        self.sock.setblocking(False)
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except BlockingIOError:
                return
            self._handle(data, addr)

    def _handle(self, data: bytes, addr) -> None:
        try:
            msgs = self.rx.parse_buffer(data) or []
        except mavlink.MAVError:
            return
        for m in msgs:
            src = (m.get_srcSystem(), m.get_srcComponent())
            t = m.get_type()
            if t == "SET_ACTUATOR_CONTROL_TARGET":
                if src != COMPANION or m.group_mlx != 0 or m.target_system not in (0, SYSID):
                    continue
                u = np.array(m.controls[:3], dtype=float)
                if not np.all(np.isfinite(u)) or np.any(np.abs(u) > U_NORM_MAX + 1e-6):
                    continue
                self.echoes[int(m.time_usec)] = (u, not m.controls[7] < 0.5)
                self.companion_live = True
                self.peer = addr
            elif t == "HEARTBEAT":
                if src == COMPANION:
                    self.peer = addr
                    if m.system_status == mavlink.MAV_STATE_ACTIVE:
                        self.companion_live = True
            elif t == "PARAM_REQUEST_READ" and m.target_system in (0, SYSID):
                name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode()
                name = name.rstrip("\x00")
                if name not in self.params and 0 <= m.param_index < len(self.names):
                    name = self.names[m.param_index]
                if name in self.params:
                    self.sock.sendto(self.pack(self._param_value(name)), addr)
            elif t == "PARAM_REQUEST_LIST" and m.target_system in (0, SYSID):
                for name in self.names:
                    self.sock.sendto(self.pack(self._param_value(name)), addr)
            elif t == "PARAM_SET" and m.target_system in (0, SYSID):
                name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode()
                name = name.rstrip("\x00")
                if name in self.params:
                    value, ptype, writable = self.params[name]
                    if writable and math.isfinite(m.param_value) and m.param_value > 0:
                        self.params[name] = (float(m.param_value), ptype, writable)
                    self.sock.sendto(self.pack(self._param_value(name)), addr)

    def wait_for_companion(self, timeout_s: float) -> bool:
        """Send HEARTBEAT at 1 Hz (wall) and answer parameter reads until the companion says
        MAV_STATE_ACTIVE (it reads TRQ_LIM_*, SIM_RATE_HZ and SIM_LOCKSTEP first)."""
        end = time.monotonic() + timeout_s
        next_hb = 0.0
        while not self.companion_live:
            now = time.monotonic()
            if now >= end:
                return False
            if now >= next_hb:
                self.send(self.heartbeat())
                next_hb = now + 1.0
            self.poll(min(0.05, end - now))
        self.echoes.clear()
        return True

    def wait_echo(self, t_us: int, timeout_s: float):
        """Lockstep: the companion's (u_a, transition) echoing ``t_us``, or None after
        ``timeout_s`` of wall time (a miss: the companion counts as lost until heard again)."""
        end = time.monotonic() + timeout_s
        while t_us not in self.echoes:
            now = time.monotonic()
            if now >= end:
                self.companion_live = False
                return None
            self.poll(end - now)
        got = self.echoes.pop(t_us)
        for old in [t for t in self.echoes if t < t_us]:  # late echoes of earlier ticks
            del self.echoes[old]
        return got


# ----------------------------------------------------------------------------------------------
# the simulator side


def make_quadx_class():
    """PyFlyt's QuadX with a point load and the u_a hook (imported here: the pure parts above
    run without PyFlyt)."""
    from PyFlyt.core.drones import QuadX

    class FaultyQuadX(QuadX):
        """A QuadX that applies ``load_force_n`` (world frame) at ``load_point_body_m`` each
        physics step, and whose rate PID is wrapped by ``rate_pid_wrapper`` after each mode
        change (PyFlyt builds new PIDs in ``set_mode``)."""

        load_force_n = np.zeros(3)
        load_point_body_m = np.zeros(3)
        rate_pid_wrapper = None

        def set_mode(self, mode: int) -> None:
            super().set_mode(mode)
            if self.rate_pid_wrapper is not None and self.PIDs:
                self.PIDs[0] = self.rate_pid_wrapper(self.PIDs[0])

        def update_physics(self) -> None:
            super().update_physics()
            if np.any(self.load_force_n):
                pos, orn = self.p.getBasePositionAndOrientation(self.Id)
                r = np.array(self.p.getMatrixFromQuaternion(orn)).reshape(3, 3)
                at = np.array(pos) + r @ self.load_point_body_m
                self.p.applyExternalForce(self.Id, -1, self.load_force_n.tolist(), at.tolist(),
                                          self.p.WORLD_FRAME)

    return FaultyQuadX


def motor_arms_body_m(drone) -> list:
    """Each motor's position from the centre of mass, body frame (FLU), m (PyFlyt's URDF)."""
    base, orn = drone.p.getBasePositionAndOrientation(drone.Id)
    r = np.array(drone.p.getMatrixFromQuaternion(orn)).reshape(3, 3)
    return [r.T @ (np.array(drone.p.getLinkState(drone.Id, i)[0]) - np.array(base))
            for i in drone.motors.motor_ids]


def hover_torque_per_unit_nm(drone, mass_kg: float) -> np.ndarray:
    """T_i: the body torque (N m, FLU axes) one unit of PyFlyt's roll / pitch / yaw command adds
    at hover, from its own motor model and mixer: thrust F = k_T (throttle w_max)^2 per motor,
    so dF/dthrottle = 2 F_max throttle_hover; drag torque k_Q / k_T times the thrust."""
    mot = drone.motors
    k_t = mot.thrust_coef[:, 0]
    k_q = mot.torque_coef[:, 0]
    f_max_n = k_t * mot.max_rpm ** 2
    throttle_hover = math.sqrt(mass_kg * G_M_S2 / float(f_max_n.sum()))
    df_n = 2.0 * f_max_n * throttle_hover
    arms = motor_arms_body_m(drone)
    out = np.zeros(3)
    for axis in range(3):
        tau = np.zeros(3)
        for i, r in enumerate(arms):
            c = drone.motor_map[i, axis] * df_n[i]
            tau += c * np.cross(r, [0.0, 0.0, 1.0]) + c * (k_q[i] / k_t[i]) * np.array([0, 0, 1.0])
        out[axis] = tau[axis]
    if not np.all(out > 0):
        raise RuntimeError(f"a unit command gives torques {out} N m: expected all positive")
    return out


@dataclass(frozen=True)
class Fault:
    """What happens at ``at_s`` of vehicle time.

    kind: "none", "load" (a downward force ``load_frac`` x the weight at ``arm_frac`` of arm
    ``motor``) or "thrust-loss" (motor ``motor``'s thrust and drag scaled by 1 - ``loss_frac``).
    ``motor`` is 1..4 = PyFlyt's motor 0..3 (front right, rear left, front left, rear right).
    """

    kind: str = "none"
    at_s: float = 1.0
    motor: int = 1
    load_frac: float = 0.10
    arm_frac: float = 0.5
    loss_frac: float = 0.20


@dataclass
class RunStats:
    """Counters of one bridge run."""

    ticks: int = 0
    ua_applied_ticks: int = 0
    lockstep_misses: int = 0
    companion: bool = False
    wall_s: float = 0.0
    torque_limit_nm: tuple = ()
    rate_hz: float = 0.0


class Bridge:
    """One PyFlyt QuadX flown in lockstep with ``mavaug connect`` (module docstring)."""

    def __init__(self, companion: tuple[str, int] | None, fault: Fault, rate_hz: int = 240,
                 seed: int = 1, ls_timeout_s: float = 0.5, gyro_noise_rad_s: float = 0.0):
        from PyFlyt.core import Aviary

        quad = make_quadx_class()
        quad.rate_pid_wrapper = staticmethod(lambda pid: AugmentedRatePid(pid, self))
        self.rate_hz = float(rate_hz)
        self.dt_s = 1.0 / rate_hz
        self.gyro_noise_rad_s = float(gyro_noise_rad_s)
        self.rng = np.random.default_rng(seed + 1000)
        self.guard = AppliedGuard(self.dt_s)
        self.report = (np.zeros(3), APPLIED_DROPPED)
        self.tick = 0
        self.wire = None
        self.env = Aviary(start_pos=np.array([[0.0, 0.0, 1.0]]), start_orn=np.zeros((1, 3)),
                          drone_type="mavaug_quadx", drone_type_mappings={"mavaug_quadx": quad},
                          drone_options=dict(control_hz=rate_hz), physics_hz=rate_hz, seed=seed)
        # warm-up: numba compiles PyFlyt's PID and motor model on their first call (seconds);
        # one step now, then a fresh world, so that no tick waits on it (in lockstep mavaug
        # goes stale after 1 s of wall time without a tick)
        self.env.set_mode(3)
        self.env.step()
        self.env.reset()
        self.rng = np.random.default_rng(seed + 1000)
        self.guard = AppliedGuard(self.dt_s)
        self.report = (np.zeros(3), APPLIED_DROPPED)
        self.tick = 0
        self.drone = self.env.drones[0]
        self.mass_kg = float(self.env.getDynamicsInfo(self.drone.Id, -1)[0])
        self.arms_body_m = motor_arms_body_m(self.drone)
        lim_flu = hover_torque_per_unit_nm(self.drone, self.mass_kg)
        self.torque_limit_nm = tuple(float(x) for x in lim_flu)  # |FRD| = |FLU| per axis
        self.fault = fault
        self.stats = RunStats(torque_limit_nm=self.torque_limit_nm, rate_hz=self.rate_hz)
        if companion is not None:
            r, p, y = self.torque_limit_nm
            i32, f32 = mavlink.MAV_PARAM_TYPE_INT32, mavlink.MAV_PARAM_TYPE_REAL32
            self.wire = Wire(companion, {
                "TRQ_LIM_R": (r, f32, False), "TRQ_LIM_P": (p, f32, False),
                "TRQ_LIM_Y": (y, f32, False), "SIM_RATE_HZ": (self.rate_hz, f32, False),
                "SIM_LOCKSTEP": (1, i32, False), "MAVAUG_LS_TOUT": (ls_timeout_s, f32, True)})
        self._v_world_prev = np.zeros(3)
        # mode 3: roll, pitch, yaw angle and height; hold the attitude level at 1 m
        self.env.set_mode(3)
        self.r_sp = np.eye(3)

    # -- one tick, called by the wrapped PID inside PyFlyt's control step ------------------------

    def measure_rate(self, omega_flu_rad_s: np.ndarray) -> np.ndarray:
        """The gyro: the body rate plus white noise of ``gyro_noise_rad_s`` per axis (seeded).
        The rate PID and the HIGHRES_IMU of the tick get the same sample."""
        omega = np.asarray(omega_flu_rad_s, dtype=float)
        if self.gyro_noise_rad_s > 0.0:
            omega = omega + self.rng.normal(0.0, self.gyro_noise_rad_s, 3)
        return omega

    def on_tick(self, u_b_flu: np.ndarray, gyro_flu_rad_s: np.ndarray) -> np.ndarray:
        """Publish tick k with u_b and the gyro sample the PID used, take the companion's u_a;
        return sat(u_b + u_a) (FLU, normalised)."""
        u_b = np.clip(np.asarray(u_b_flu, dtype=float) * FLU_TO_FRD, -U_NORM_MAX, U_NORM_MAX)
        t_us = int(round(self.tick * 1e6 / self.rate_hz))
        u_a, transition = None, False
        w = self.wire
        if w is not None:
            if self.tick % int(self.rate_hz) == 0:  # 1 Hz of vehicle time
                w.send(w.heartbeat())
            w.send(*self._tick_messages(t_us, u_b, gyro_flu_rad_s * FLU_TO_FRD))
            if w.companion_live:
                got = w.wait_echo(t_us, w.params["MAVAUG_LS_TOUT"][0])
                if got is None:
                    self.stats.lockstep_misses += 1
                else:
                    u_a, transition = got
            else:
                w.poll(0.0)   # answers parameter reads; a companion heard again is live again
        applied = self.guard.apply(u_a, transition)
        u_cmd = np.clip(u_b + applied, -U_NORM_MAX, U_NORM_MAX)
        self.report = (u_cmd - u_b, APPLIED_COMPANION if u_a is not None else APPLIED_DROPPED)
        if u_a is not None:
            self.stats.ua_applied_ticks += 1
        self.tick += 1
        return u_cmd * FLU_TO_FRD

    def _tick_messages(self, t_us: int, u_b: np.ndarray, gyro: np.ndarray):
        d, tx = self.drone, self.wire.tx
        _, orn = self.env.getBasePositionAndOrientation(d.Id)
        r_enu_flu = np.array(self.env.getMatrixFromQuaternion(orn)).reshape(3, 3)
        v_world, _ = self.env.getBaseVelocity(d.Id)
        v_world = np.array(v_world)
        a_world = (v_world - self._v_world_prev) / self.dt_s if self.tick else np.zeros(3)
        self._v_world_prev = v_world
        f_body = (r_enu_flu.T @ (a_world + [0.0, 0.0, G_M_S2])) * FLU_TO_FRD  # specific force
        r_ned_frd = frd_from_enu_flu(r_enu_flu)
        roll, pitch, yaw = euler_zyx_rad(r_ned_frd)
        q = quat_wxyz(r_ned_frd)
        ms = t_us // 1000
        applied, code = self.report
        controls = [*u_b, self._thrust_cmd(), *applied, code]
        return (
            tx.highres_imu_encode(t_us, *f_body, *gyro, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                  0b111111),
            tx.attitude_encode(ms, roll, pitch, yaw, *gyro),
            tx.attitude_quaternion_encode(ms, *q, *gyro),
            tx.actuator_control_target_encode(t_us, 0, controls),
        )

    def _thrust_cmd(self) -> float:
        """The collective command of the last tick (0..1): the mean motor command."""
        return float(np.clip(np.mean(self.drone.pwm), 0.0, 1.0)) if self.tick else 0.0

    # -- the run ---------------------------------------------------------------------------------

    def apply_fault(self) -> None:
        f, d = self.fault, self.drone
        i = f.motor - 1
        if f.kind == "load":
            d.load_point_body_m = f.arm_frac * self.arms_body_m[i]
            d.load_force_n = np.array([0.0, 0.0, -f.load_frac * self.mass_kg * G_M_S2])
        elif f.kind == "thrust-loss":
            d.motors.thrust_coef[i] *= 1.0 - f.loss_frac
            d.motors.torque_coef[i] *= 1.0 - f.loss_frac

    def run(self, duration_s: float, wait_companion_s: float = 30.0):
        """Fly ``duration_s`` of vehicle time; returns (t_s, err_rad, pwm) per tick."""
        d = self.drone
        if self.wire is not None:
            self.stats.companion = self.wire.wait_for_companion(wait_companion_s)
            if not self.stats.companion:
                print(f"bridge: no companion within {wait_companion_s:g} s; flying the "
                      "baseline alone", file=sys.stderr)
        n = int(round(duration_s * self.rate_hz))
        t_s, err, pwm = np.zeros(n), np.zeros(n), np.zeros((n, 4))
        faulted = False
        wall0 = time.monotonic()
        for k in range(n):
            if not faulted and self.fault.kind != "none" and k * self.dt_s >= self.fault.at_s:
                self.apply_fault()
                faulted = True
            self.env.step()   # one physics step = one control tick: on_tick runs inside
            _, orn = self.env.getBasePositionAndOrientation(d.Id)
            r = np.array(self.env.getMatrixFromQuaternion(orn)).reshape(3, 3)
            t_s[k] = (k + 1) * self.dt_s
            err[k] = attitude_error_rad(r, self.r_sp)
            pwm[k] = d.pwm
        self.stats.wall_s = time.monotonic() - wall0
        self.stats.ticks = self.tick
        return t_s, err, pwm


class AugmentedRatePid:
    """Stands in for PyFlyt's rate PID: its output is u_b; what it returns is sat(u_b + u_a)."""

    def __init__(self, pid, bridge: Bridge):
        self.pid = pid
        self.bridge = bridge

    def reset(self) -> None:
        self.pid.reset()

    def step(self, state: np.ndarray, setpoint: np.ndarray) -> np.ndarray:
        measured = self.bridge.measure_rate(state)
        return self.bridge.on_tick(self.pid.step(measured, setpoint), measured)


def parse_host_port(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"--companion {text!r}: expected HOST:PORT")
    return host, int(port)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--companion", type=parse_host_port, default=None,
                    help="HOST:PORT of `mavaug connect udp:HOST:PORT` (none: fly the baseline)")
    ap.add_argument("--fault", choices=("none", "load", "thrust-loss"), default="none")
    ap.add_argument("--fault-at", type=float, default=1.0, help="vehicle time of the fault, s")
    ap.add_argument("--motor", type=int, choices=(1, 2, 3, 4), default=1,
                    help="the motor (thrust loss) or arm (load), 1..4")
    ap.add_argument("--load-frac", type=float, default=0.10, help="load, fraction of the weight")
    ap.add_argument("--arm-frac", type=float, default=0.5, help="load point, fraction of the arm")
    ap.add_argument("--loss-frac", type=float, default=0.20, help="thrust loss, fraction")
    ap.add_argument("--window", type=float, default=3.0, help="figures over this long after "
                    "the fault, s")
    ap.add_argument("--rate", type=int, default=240, help="control = physics rate, Hz")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--gyro-noise", type=float, default=0.0,
                    help="white noise on the gyro the rate PID and mavaug read, rad/s (1 sigma)")
    ap.add_argument("--wait-companion", type=float, default=30.0)
    ap.add_argument("--ls-timeout", type=float, default=0.5,
                    help="MAVAUG_LS_TOUT: lockstep wait for a tick's u_a, wall s")
    ap.add_argument("--csv", help="write t_s, err_deg, pwm0..3 per tick")
    a = ap.parse_args(argv)
    fault = Fault(a.fault, a.fault_at, a.motor, a.load_frac, a.arm_frac, a.loss_frac)
    bridge = Bridge(a.companion, fault, rate_hz=a.rate, seed=a.seed, ls_timeout_s=a.ls_timeout,
                    gyro_noise_rad_s=a.gyro_noise)
    t_s, err, pwm = bridge.run(a.fault_at + a.window + 2.0 / a.rate, a.wait_companion)
    if a.csv:
        with open(a.csv, "w") as f:
            f.write("t_s,err_deg,pwm0,pwm1,pwm2,pwm3\n")
            for k in range(len(t_s)):
                f.write(f"{t_s[k]:.6f},{math.degrees(err[k]):.6f},"
                        + ",".join(f"{x:.6f}" for x in pwm[k]) + "\n")
    m = window_metrics(t_s, err, pwm, a.fault_at, a.window)
    print("bridge: " + json.dumps({"fault": a.fault, **asdict(m), **asdict(bridge.stats)}),
          flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
