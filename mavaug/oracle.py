"""The oracle: the floor no augmentation law can beat, beside every table of ``mavaug reproduce``.

It is not a law: a law sees omega and u_b only, while the oracle reads the plant's true
disturbance torque d (which is why it lives in the studies layer) and from t0 on commands

    u_a = -d,   clamped to the torque limit,

through the same path as any augmentation (u = sat(u_b + u_a), the mixer, the input delay, the
motors' lag). What is left, the response to d arriving before -d has made it through the
actuator, and to what the disturbance does besides its torque (a load's inertia), is the floor.

d is, per tick, on the scenario's true vehicle:

- a load on an arm: on the test-bed its weight's moment ``-g cos(theta) sum_i x_i m_i``
  (sitl_plant/dynamics.py); in 3-DOF the moment ``(c_y F, -c_x F)`` of the rotors' thrust F
  about the shifted centre of mass c (sitl_plant/faults.py);
- a throttle offset d on a motor or SIM_ENGINE_FAIL: the rotor moments of the faulted motors
  minus those of a fault-free copy of the motors fed the same delayed throttle (exact: the copy
  shares the plant's motor model and state).

An event due within tick k is already known at tick k (the oracle knows the timeline from t0),
so the load's moment is cancelled from the tick it appears in; a motor fault's moment grows
through the motors' lag and is read one physics step late.

==========  ==========================================================  =====
symbol      meaning                                                     unit
==========  ==========================================================  =====
d_nm        the true disturbance torque (roll, pitch, yaw)              N m
u_a_nm      the oracle's augmentation, -d_nm clamped                    N m
==========  ==========================================================  =====
"""

from __future__ import annotations

from mavaug import engine
from mavaug.config import LawFile, Scenario, as_off
from sitl_plant import dynamics as dyn
from sitl_plant.faults import apply_event, load_points_m, loaded_body, thrust_moment_shift_nm
from sitl_plant.motors import MotorBank
from sitl_plant.sim import Plant

#: the oracle's name in tables and JSON (not a registered law: no law may read the plant)
ORACLE = "oracle"


class _TwinMotors:
    """The plant's motor bank with a fault-free copy stepped on the same throttle."""

    def __init__(self, bank: MotorBank):
        self.bank = bank
        self.free = MotorBank(bank.p, bank.dt_s, bank.n)
        self.free.omega_rad_s = list(bank.omega_rad_s)
        self.omega_free_rad_s = list(bank.omega_rad_s)

    def step(self, throttle_pct):
        self.omega_free_rad_s = list(self.free.step(throttle_pct))
        return self.bank.step(throttle_pct)

    def __getattr__(self, name):
        return getattr(self.bank, name)


class Oracle:
    """The oracle of one plant (module docstring): call it with each tick's telemetry.

    Parameters
    ----------
    plant : sitl_plant.sim.Plant
        The plant it flies, read (its faults, timeline, motors, attitude) but never changed,
        except that its motor bank is wrapped to step a fault-free copy beside it.
    """

    def __init__(self, plant: Plant):
        self.plant = plant
        self.twin = _TwinMotors(plant.motors)
        plant.motors = self.twin
        kt, kq = plant.motor.k_thrust_n_s2, plant.motor.k_drag_nm_s2
        arms = plant.mixer.arm_xy_m
        self._k = ([-y * kt for _, y in arms], [x * kt for x, _ in arms],
                   [s * kq for s in plant.mixer.spin_sign])

    def disturbance_nm(self) -> tuple[float, float, float]:
        """The true disturbance torque acting over the current tick (module docstring), N m.

        Returns
        -------
        tuple of 3 float
            (roll, pitch, yaw), N m.
        """
        p = self.plant
        faults = p.faults
        j = p.tick * p.substeps
        tl = p.timeline
        k = len(tl.fired)                        # the events still to fire, in time order
        for s, ev in zip(tl.steps[k:], tl.events[k:]):
            if s >= j + p.substeps:              # not within this tick
                break
            faults = apply_event(faults, ev)
        om, om0 = self.twin.bank.omega_rad_s, self.twin.omega_free_rad_s
        d = [sum(k[i] * (om[i] * om[i] - om0[i] * om0[i]) for i in range(len(om)))
             for k in self._k]
        arms, loads = load_points_m(p.mixer.arm_xy_m, faults), faults.load_kg
        if p.pitch_mode:
            th = p.truth.euler_rad[1]
            load0 = -dyn.GRAVITY_M_S2 * sum(x * m for (x, _), m in zip(arms, loads))
            d[1] += dyn.pitch_external_nm(th, 0.0, load0)
        elif any(m > 0.0 for m in loads):
            com, _ = loaded_body(p.vehicle.inertia_kg_m2, p.vehicle.mass_kg, arms, loads)
            thrust = p.motor.k_thrust_n_s2 * sum(w * w for w in om)
            dr, dp = thrust_moment_shift_nm(com, thrust)
            d[0] += dr
            d[1] += dp
        return (d[0], d[1], d[2])

    def __call__(self, tel) -> tuple[float, float, float]:
        d = self.disturbance_nm()
        lim = self.plant.torque_limit_nm
        return tuple(max(-m, min(m, -x)) for x, m in zip(d, lim))


def run(scenario: Scenario, law_file: LawFile, **kw) -> engine.RunResult:
    """Fly ``scenario`` with the oracle (keywords as :func:`mavaug.engine.run`).

    ``law_file`` only supplies the augmenter settings of the run's record (its law is switched
    off); the result's ``law`` is ``"oracle"``.

    Parameters
    ----------
    scenario : Scenario
        The loaded scenario.
    law_file : LawFile
        Its augmenter settings are the record's; its law is not flown.
    **kw
        Any keyword of :func:`mavaug.engine.run` but ``controller``.

    Returns
    -------
    mavaug.engine.RunResult
        The oracle's run, ``law = "oracle"``.
    """
    r = engine.run(scenario, as_off(law_file), controller=Oracle, **kw)
    r.law = ORACLE
    return r
