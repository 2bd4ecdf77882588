"""The in-process closed loop: Plant -> Augmenter -> Plant, no MAVLink in between.

Used by ``mavaug simulate``, ``mavaug reproduce``, the delay margin, sweeps and most tests. One
control tick k: ``tel = plant.sense()`` (sensors, reference, baseline u_b), ``u_a =
augmenter.step(t_k, tel.omega_rad_s, tel.u_b_nm)``, ``plant.advance(u_a)``. The MAVLink path in
lockstep does exactly the same per tick, so both give the same numbers.

Nominal model and true vehicle are kept apart: the plant flies the true vehicle (the scenario's
vehicle with its overrides, or the ``vehicle`` argument); the law is built from the nominal
vehicle (the vehicle file alone, ``Scenario.nominal``), of which only what the companion learns
from the vehicle over the wire is replaced by the true vehicle's: the torque limits and the
control rate (:func:`law_vehicle`, as ``mavaug.companion.vehicle_info.vehicle_from_params`` does).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mavaug.augmenter import Augmenter
from mavaug.config import LawFile, Scenario, ScenarioConfig, VehicleConfig
from sitl_plant.sim import Plant

AXIS_INDEX = {"roll": 0, "pitch": 1, "yaw": 2}


@dataclass
class RunResult:
    """Sampled signals of one run, one row per control tick (arrays (n,) or (n, 3))."""

    scenario: str
    law: str
    dt_s: float
    axis: int
    t_s: np.ndarray
    euler_rad: np.ndarray          # true attitude
    ref_rad: np.ndarray            # attitude reference
    omega_rad_s: np.ndarray        # measured body rate
    u_b_nm: np.ndarray
    u_a_nm: np.ndarray
    u_cmd_nm: np.ndarray           # the saturated sum applied
    estimates: dict = field(default_factory=dict)   # name -> (n, 3)
    fault_latched: bool = False
    #: the latched fault's one line (the augmenter's ``fault_reason``), "" when none
    fault_reason: str = ""
    #: the flight controller's per-motor throttle command after each tick's advance, % (the
    #: mixer's output before delay and faults: ``Plant.motor_command_pct``); (n, motors), or
    #: None when the run was not recorded
    motor_command_pct: np.ndarray | None = None

    @property
    def theta_rad(self) -> np.ndarray:
        """The attitude angle on the scenario's axis (pitch for the paper's cases)."""
        return self.euler_rad[:, self.axis]

    @property
    def theta_ref_rad(self) -> np.ndarray:
        return self.ref_rad[:, self.axis]

    def column(self, name: str) -> np.ndarray:
        """An estimate on the scenario's axis.

        Parameters
        ----------
        name : str
            An estimate of the run's law (a key of ``estimates``).

        Returns
        -------
        numpy.ndarray, shape (n,)
            Its values on the scenario's axis, one a tick.
        """
        return self.estimates[name][:, self.axis]


def without_events(cfg: ScenarioConfig) -> ScenarioConfig:
    """The same scenario with no disturbance: what defines the desired response.

    Parameters
    ----------
    cfg : ScenarioConfig
        A scenario's settings.

    Returns
    -------
    ScenarioConfig
        The same settings with no events.
    """
    return dataclasses.replace(cfg, events=())


def law_vehicle(nominal: VehicleConfig, true: VehicleConfig) -> VehicleConfig:
    """The vehicle a law is built for: ``nominal`` (inertia, damping: the nominal model) with the
    torque limits (N m) and the control and physics rates (Hz) of ``true``, which a companion
    reads from the vehicle.

    Parameters
    ----------
    nominal : VehicleConfig
        The vehicle the law's nominal model is built from.
    true : VehicleConfig
        The vehicle that flies.

    Returns
    -------
    VehicleConfig
        ``nominal`` with ``true``'s torque limits and rates.
    """
    return dataclasses.replace(nominal, torque_limit_nm=tuple(true.torque_limit_nm),
                               control_rate_hz=true.control_rate_hz,
                               physics_rate_hz=true.physics_rate_hz)


def setup(scenario: Scenario, law_file: LawFile, cfg: ScenarioConfig | None = None,
          vehicle: VehicleConfig | None = None,
          nominal_vehicle: VehicleConfig | None = None) -> tuple[Plant, Augmenter]:
    """The plant (the true vehicle) and the augmenter (the nominal model) of one run.

    Parameters
    ----------
    scenario : Scenario
        Its ``vehicle`` is the true vehicle, its ``nominal`` the law's nominal vehicle.
    law_file : LawFile
        The law and augmenter settings.
    cfg : ScenarioConfig, optional
        Reference and events for the plant; default the scenario's.
    vehicle, nominal_vehicle : VehicleConfig, optional
        Replace the true vehicle (the plant only) and the nominal vehicle (the law only).

    Returns
    -------
    plant : Plant
        The true vehicle's plant, its sensor noise seeded from the vehicle's ``sensors.seed``.
    augmenter : Augmenter
        The law for the nominal vehicle (with the true vehicle's torque limits and rates,
        :func:`law_vehicle`), engaged.
    """
    veh = vehicle or scenario.vehicle
    plant = Plant(veh, cfg or scenario.config, rng=np.random.default_rng(veh.sensors.seed))
    nominal = law_vehicle(nominal_vehicle or scenario.nominal, veh)
    return plant, Augmenter(law_file, nominal, engaged=True)


def run(scenario: Scenario, law_file: LawFile, *, events: bool = True,
        extra_delay_s: float = 0.0, extra_delay_onset_s: float = 0.0,
        vehicle: VehicleConfig | None = None, duration_s: float | None = None,
        record: bool = True, nominal_vehicle: VehicleConfig | None = None,
        controller: Callable[[Plant], Callable] | None = None,
        progress: Callable[[int], None] | None = None, reference=None) -> RunResult:
    """Run ``scenario`` in one process with the law of ``law_file``.

    Parameters
    ----------
    scenario : Scenario
        The loaded scenario (its vehicle unless ``vehicle`` is given).
    law_file : LawFile
        The law and augmenter settings; ``law.kind == "off"`` flies the baseline alone.
    events : bool
        False drops the scenario's fault events (the desired response).
    extra_delay_s : float
        Extra input delay injected at the plant, s (for the time-delay margin).
    extra_delay_onset_s : float
        When that delay starts: from the first tick at or after this time, s (0 = from the start).
    vehicle : VehicleConfig, optional
        The true vehicle the plant flies instead of the scenario's; the law's nominal model
        does not follow it (:func:`setup`).
    duration_s : float, optional
        Override the scenario's duration, s.
    record : bool
        False skips the estimates (faster sweeps).
    nominal_vehicle : VehicleConfig, optional
        The law's nominal vehicle instead of ``scenario.nominal``.
    controller : callable, optional
        ``controller(plant)`` returns ``u_a(telemetry) -> (3 floats, N m)``, which then replaces
        the augmenter's output (the oracle of :mod:`mavaug.oracle`; the augmenter still runs,
        its law told nothing was applied). None = the augmenter flies.
    progress : callable, optional
        Called with the number of ticks done, every 1000 ticks.
    reference : object, optional
        Replaces the scenario's attitude reference: anything with ``euler_rad(t_s)`` returning
        (roll, pitch, yaw) in rad (a reference on several axes, as mavaug/family.py flies).

    Returns
    -------
    RunResult
        One row per control tick: time (s), true attitude and reference (rad), measured rates
        (rad/s), u_b, u_a and the saturated command (N m), the estimates when ``record``, and
        whether a fault latched.
    """
    cfg = scenario.config if events else without_events(scenario.config)
    if duration_s is not None:
        cfg = dataclasses.replace(cfg, duration_s=duration_s)
    plant, aug = setup(scenario, law_file, cfg, vehicle, nominal_vehicle)
    if reference is not None:
        plant.reference = reference
    override = controller(plant) if controller is not None else None
    n = int(round(cfg.duration_s / plant.dt_s))
    k_delay = max(0, int(math.ceil(extra_delay_onset_s / plant.dt_s - 1e-9)))
    rows = _fly(plant, aug, n, override, (k_delay, extra_delay_s), record, progress)
    return RunResult(scenario=cfg.name, law=law_file.law.kind, dt_s=plant.dt_s,
                     axis=AXIS_INDEX[cfg.reference.axis], **rows,
                     fault_latched=aug.fault_latched,
                     fault_reason=aug.fault_reason if aug.fault_latched else "")


def _fly(plant: Plant, aug: Augmenter, n: int, override, delay: tuple[int, float], record: bool,
         progress) -> dict:
    """The tick loop of :func:`run`: ``n`` control ticks of ``plant`` flown by ``aug`` (or by
    ``override(telemetry)``, N m), the extra input delay ``delay[1]`` (s) from tick ``delay[0]``
    on, ``progress(1000)`` every 1000 ticks. Returns :class:`RunResult`'s arrays by field name:
    time (s), true attitude and reference (rad), rates (rad/s), u_b, u_a, the saturated command
    (N m), and with ``record`` the estimates and the motor commands (%)."""
    k_delay, extra_delay_s = delay
    t = np.empty(n)
    eul = np.empty((n, 3))
    ref = np.empty((n, 3))
    om = np.empty((n, 3))
    ub = np.empty((n, 3))
    ua = np.empty((n, 3))
    uc = np.empty((n, 3))
    names = list(aug.estimates()) if record else []
    est = {k: np.empty((n, 3)) for k in names}
    mc = np.empty((n, plant.n_motors)) if record else None
    estimates = aug.estimates
    for k in range(n):
        if k == k_delay:
            plant.extra_input_delay_s = extra_delay_s
        tel = plant.sense()
        u_a = aug.step(tel.time_s, tel.omega_rad_s, tel.u_b_nm)
        if override is not None:
            u_a = override(tel)
        truth = plant.truth
        t[k] = tel.time_s
        eul[k] = truth.euler_rad
        ref[k] = tel.ref_euler_rad
        om[k] = tel.omega_rad_s
        ub[k] = tel.u_b_nm
        ua[k] = u_a
        info = plant.advance(u_a)
        uc[k] = info.u_cmd_nm
        if mc is not None:
            mc[k] = plant.motor_command_pct
        if names:
            e = estimates()
            for name in names:
                est[name][k] = e[name]
        if progress is not None and k % 1000 == 999:
            progress(1000)
    return dict(t_s=t, euler_rad=eul, ref_rad=ref, omega_rad_s=om, u_b_nm=ub, u_a_nm=ua,
                u_cmd_nm=uc, estimates=est, motor_command_pct=mc)
