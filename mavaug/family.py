"""The family study: every vehicle x baseline x law x fault, the law on against off.

Each run flies one vehicle of configs/vehicles/ (3-DOF, X frame) in one process
(:func:`mavaug.engine.run`), with the baseline of ``kind`` the rule of
sitl_plant/baseline_rules.py gives it, on a small attitude step on roll and pitch:

    t = 0 .. STEP_S          reference 0 (the law ramps in over its augmenter's ramp_s)
    t = STEP_S               roll and pitch references step to STEP_DEG
    t = FAULT_S              the fault (none, load or thrust-loss)
    t = FAULT_S + WINDOW_S   end of the run (6.5 s)

Faults, on arm / motor 1 (front right):

- ``load``: a point mass of LOAD_WEIGHT_FRACTION (10 %) of the vehicle's mass at half the arm
  (``arm_fraction`` 0.5). In 3-DOF the load moves the centre of mass to c = m_l r / (M + m_l); the
  collective thrust stays M g, so the rotors' moment about c changes by |c| M g =
  0.1 M g (L / 2) / 1.1, split equally on roll and pitch by the X frame's 45 deg arm.
- ``thrust-loss``: motor 1 loses THRUST_LOSS_PCT (20 %) of its thrust at hover
  (``thrust_loss_pct``: d = (sqrt(0.8) - 1) Omega_0 / m).

Indicators of one run (:class:`FamilyIndicators`), angles in deg, all three axes at once:

- e(t) = |theta(t) - theta_d(t)|, the norm over roll, pitch and yaw (yaw wrapped) of the attitude
  against the desired response theta_d (the same vehicle and baseline, no fault, no law: the
  paper's definition, docs/DESIGN.md §6); ``avg_error_deg`` and ``peak_error_deg`` are its mean
  and maximum over [FAULT_S, FAULT_S + WINDOW_S];
- ``attitude_rms_deg``: the RMS over the run of |theta - theta_ref| (tracking);
- ``motor_step_rms_pct``: the RMS over the run and the motors of the tick-to-tick change of the
  motor commands (``RunResult.motor_command_pct``), % throttle: chatter shows here;
- ``ua_sat_share``: the share of ticks with u_a at the augmenter's limit on some axis;
- ``on_bound_share``: the share of ticks with some estimate within 1 % of its projection bound
  (the bound's half-width), on some axis (NaN for a law that reports no bounds).

A row of :func:`family_table` (:class:`FamilyRow`) holds the off and on runs of one vehicle,
baseline, law and fault, and three ratios with their targets: with a fault the off/on average
error is at least ERROR_RATIO_MIN (3); with no fault the on/off motor step RMS is at most
MOTOR_STEP_RATIO_MAX (1.5) and the on/off attitude RMS at most RMS_RATIO_MAX (1.05).
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from mavaug import engine
from mavaug.augmenter import Augmenter
from mavaug.config import (
    CONFIG_DIR,
    ConfigError,
    EventConfig,
    LawFile,
    ReferenceConfig,
    Scenario,
    ScenarioConfig,
    VehicleConfig,
    as_off,
    law_for,
    load_law,
    load_vehicle,
    resolve,
)
from mavaug.config.vehicle import BASELINE_KINDS
from mavaug.laws import OFF_LAW
from sitl_plant.baseline_rules import vehicle_with_baseline

RAD2DEG = 180.0 / math.pi

#: the reference step on roll and pitch, deg, and when it comes, s
STEP_DEG = 5.0
STEP_S = 1.0
#: the fault time and the window after it, s (the run ends with the window)
FAULT_S = 3.5
WINDOW_S = 3.0
#: the faults: none, a load (a share of the vehicle's mass at a share of arm 1), a thrust loss
#: (a share of motor 1's hover thrust)
FAULTS = ("none", "load", "thrust-loss")
LOAD_WEIGHT_FRACTION = 0.1
LOAD_ARM_FRACTION = 0.5
LOAD_ARM = 1
THRUST_LOSS_PCT = 20.0
THRUST_LOSS_MOTOR = 1
#: the targets of a row
ERROR_RATIO_MIN = 3.0
MOTOR_STEP_RATIO_MAX = 1.5
RMS_RATIO_MAX = 1.05
#: an estimate is on its bound within this share of the bound's half-width
BOUND_TOL = 0.01
#: the laws a table compares against off by default
DEFAULT_LAWS = ("l1", "mrac")
#: the family's vehicle files, in configs/vehicles/
VEHICLES_DIR = CONFIG_DIR / "vehicles"


@dataclass(frozen=True)
class StepReference:
    """A reference on several axes at once: ``amplitude_rad`` from ``start_s`` on, else 0
    (what :func:`mavaug.engine.run` takes as ``reference``)."""

    amplitude_rad: tuple[float, float, float]
    start_s: float

    def euler_rad(self, t_s: float) -> tuple[float, float, float]:
        """The reference (roll, pitch, yaw) at ``t_s``, rad.

        Parameters
        ----------
        t_s : float
            Vehicle time, s.

        Returns
        -------
        tuple of 3 float
            The step's angles from ``start_s`` on, else zeros, rad.
        """
        return self.amplitude_rad if t_s >= self.start_s else (0.0, 0.0, 0.0)


REFERENCE = StepReference((math.radians(STEP_DEG), math.radians(STEP_DEG), 0.0), STEP_S)


@dataclass(frozen=True)
class FamilyIndicators:
    """One run's indicators (module docstring): errors in deg, motor steps in %, shares in
    [0, 1]."""

    vehicle: str
    baseline: str
    law: str
    fault: str
    avg_error_deg: float
    peak_error_deg: float
    attitude_rms_deg: float
    motor_step_rms_pct: float
    ua_sat_share: float
    on_bound_share: float
    fault_latched: bool

    def as_dict(self) -> dict:
        """The indicators as plain types (``mavaug family --json``).

        Returns
        -------
        dict
            Every field by name (deg, %, shares in [0, 1]).
        """
        return asdict(self)


@dataclass(frozen=True)
class FamilyRow:
    """One vehicle, baseline, law and fault: the law off and on, the ratios and the targets."""

    off: FamilyIndicators
    on: FamilyIndicators

    @property
    def key(self) -> tuple[str, str, str, str]:
        return (self.on.vehicle, self.on.baseline, self.on.law, self.on.fault)

    @property
    def error_ratio(self) -> float:
        """off / on average error after the fault (inf when on is 0 and off is not)."""
        return _ratio(self.off.avg_error_deg, self.on.avg_error_deg)

    @property
    def motor_step_ratio(self) -> float:
        """on / off motor step RMS."""
        return _ratio(self.on.motor_step_rms_pct, self.off.motor_step_rms_pct)

    @property
    def rms_ratio(self) -> float:
        """on / off attitude RMS."""
        return _ratio(self.on.attitude_rms_deg, self.off.attitude_rms_deg)

    def checks(self) -> dict[str, bool]:
        """The criteria of this row by name (module docstring); a latched law fails them.

        Returns
        -------
        dict of str to bool
            ``motor_step`` and ``attitude_rms`` with no fault, ``error_ratio`` with one.
        """
        ok = not self.on.fault_latched
        if self.on.fault == "none":
            return {"motor_step": ok and self.motor_step_ratio <= MOTOR_STEP_RATIO_MAX,
                    "attitude_rms": ok and self.rms_ratio <= RMS_RATIO_MAX}
        return {"error_ratio": ok and self.error_ratio >= ERROR_RATIO_MIN}

    @property
    def passed(self) -> bool:
        return all(self.checks().values())

    def as_dict(self) -> dict:
        """The row as plain types (``mavaug family --json``).

        Returns
        -------
        dict
            The names, both runs' indicators, the ratios, the checks and ``passed``.
        """
        return {"vehicle": self.on.vehicle, "baseline": self.on.baseline, "law": self.on.law,
                "fault": self.on.fault, "off": self.off.as_dict(), "on": self.on.as_dict(),
                "error_ratio": self.error_ratio, "motor_step_ratio": self.motor_step_ratio,
                "rms_ratio": self.rms_ratio, "checks": self.checks(), "passed": self.passed}


def _ratio(a: float, b: float) -> float:
    if b > 0.0:
        return a / b
    return 1.0 if a == 0.0 else math.inf


# ---------------------------------------------------------------------------------------------
# files


def vehicle_files() -> list[Path]:
    """The family's vehicle files (configs/vehicles/*.toml), by name.

    Returns
    -------
    list of Path
        The files, sorted.
    """
    return sorted(VEHICLES_DIR.glob("*.toml"))


def vehicle_path(name: str | Path) -> Path:
    """A family vehicle by name (``quad-450`` -> configs/vehicles/quad-450.toml), or any
    vehicle file by path or by name in configs/ (:func:`mavaug.config.resolve`).

    Parameters
    ----------
    name : str or Path
        A family name, a path, or a name in ``configs/``.

    Returns
    -------
    Path
        The vehicle file.

    Raises
    ------
    ConfigError
        No such file (the message lists the family).
    """
    own = VEHICLES_DIR / f"{name}.toml"
    if own.is_file():
        return own
    try:
        return resolve(name)
    except ConfigError:
        raise ConfigError(str(name), "<file>", str(name),
                          "no such vehicle; the family in configs/vehicles/: "
                          + ", ".join(p.stem for p in vehicle_files())
                          + "; or a vehicle file's path") from None


def law_file_for(law: str) -> LawFile:
    """``off``, a registered law name (its shipped file, :func:`mavaug.config.law_for`), or the
    path of a law file.

    Parameters
    ----------
    law : str
        A law name or a law file's path.

    Returns
    -------
    LawFile
        The law and augmenter settings.

    Raises
    ------
    ConfigError
        The name is not registered, or the file does not load.
    """
    if law.endswith(".toml") or Path(law).is_file():
        return load_law(law)
    return law_for(law)


def _law_name(law: str) -> str:
    return Path(law).stem if law.endswith(".toml") else law


def family_vehicle(path: str | Path, baseline: str) -> VehicleConfig:
    """The vehicle file at ``path`` flying the rule's ``baseline`` (3-DOF only).

    Parameters
    ----------
    path : str or Path
        A family name or a vehicle file (:func:`vehicle_path`).
    baseline : {"pid", "pd", "geometric"}
        The baseline's kind.

    Returns
    -------
    VehicleConfig
        The vehicle with the rule's baseline gains (sitl_plant/baseline_rules.py).

    Raises
    ------
    ConfigError
        The file does not load, is not a 3-DOF vehicle, or ``baseline`` is not a kind.
    """
    path = vehicle_path(path)
    v = load_vehicle(path)
    if v.mode != "attitude":
        raise ConfigError(str(path), "vehicle.mode", v.mode,
                          "the family study flies 3-DOF vehicles: allowed 'attitude'")
    if baseline not in BASELINE_KINDS:
        raise ConfigError("<family>", "baseline", baseline,
                          "one of " + ", ".join(repr(k) for k in BASELINE_KINDS))
    return vehicle_with_baseline(v, baseline)


def fault_events(vehicle: VehicleConfig, fault: str) -> tuple[EventConfig, ...]:
    """The events of ``fault`` (module docstring) for ``vehicle``, at FAULT_S.

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle (its mass sizes the load).
    fault : str
        ``none``, ``load`` or ``thrust-loss``.

    Returns
    -------
    tuple of EventConfig
        The fault's events (none for ``none``).

    Raises
    ------
    ConfigError
        An unknown fault.
    """
    if fault == "none":
        return ()
    if fault == "load":
        return (EventConfig(t_s=FAULT_S, kind="load", arm=LOAD_ARM,
                            mass_kg=LOAD_WEIGHT_FRACTION * vehicle.mass_kg,
                            arm_fraction=LOAD_ARM_FRACTION),)
    if fault == "thrust-loss":
        return (EventConfig(t_s=FAULT_S, kind="thrust_loss", motor=THRUST_LOSS_MOTOR,
                            thrust_loss_pct=THRUST_LOSS_PCT),)
    raise ConfigError("<family>", "fault", fault, "one of " + ", ".join(map(repr, FAULTS)))


def family_scenario(path: str | Path, vehicle: VehicleConfig, fault: str) -> Scenario:
    """The scenario of one run: the step of REFERENCE is given to the engine, the events here.

    Parameters
    ----------
    path : str or Path
        The vehicle's file (named in the scenario).
    vehicle : VehicleConfig
        The vehicle flown (:func:`family_vehicle`).
    fault : str
        ``none``, ``load`` or ``thrust-loss``.

    Returns
    -------
    Scenario
        FAULT_S + WINDOW_S long, its window from FAULT_S.
    """
    path = vehicle_path(path)
    cfg = ScenarioConfig(name=f"family-{path.stem}-{fault}",
                         description=f"{STEP_DEG} deg roll+pitch step at {STEP_S} s, {fault} at "
                                     f"{FAULT_S} s", duration_s=FAULT_S + WINDOW_S,
                         t0_s=FAULT_S, window_s=WINDOW_S, vehicle=str(path),
                         reference=ReferenceConfig(kind="step", axis="pitch",
                                                   amplitude_deg=STEP_DEG, start_s=STEP_S),
                         events=fault_events(vehicle, fault))
    return Scenario(path=path, config=cfg, vehicle=vehicle)


# ---------------------------------------------------------------------------------------------
# one run


def attitude_error_deg(euler_rad: np.ndarray, other_rad: np.ndarray) -> np.ndarray:
    """|euler - other| per row over the three axes, yaw wrapped into [-pi, pi), deg.

    Parameters
    ----------
    euler_rad, other_rad : numpy.ndarray, shape (n, 3)
        Two attitudes (roll, pitch, yaw), rad.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The error's norm, deg.
    """
    d = np.asarray(euler_rad) - np.asarray(other_rad)
    d[:, 2] = (d[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
    return np.sqrt(np.sum(d * d, axis=1)) * RAD2DEG


def _on_bound_share(result: engine.RunResult, bounds: dict | None) -> float:
    if not bounds:
        return math.nan
    hit = np.zeros(len(result.t_s), dtype=bool)
    for name, (lo, hi) in bounds.items():
        x = result.estimates.get(name)
        if x is None:
            continue
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        hit |= np.any(np.abs(x - centre) >= (1.0 - BOUND_TOL) * half, axis=1)
    return float(hit.mean())


def indicators(result: engine.RunResult, desired_rad: np.ndarray, *, vehicle: str,
               baseline: str, fault: str, law: str, u_a_limit_nm=None,
               bounds: dict | None = None) -> FamilyIndicators:
    """The indicators of a recorded run against the desired response (module docstring).

    Parameters
    ----------
    result : RunResult
        A run of :func:`family_run` (recorded: motor commands and estimates).
    desired_rad : array (n, 3)
        theta_d, the attitude of the fault-free, law-free run, rad.
    vehicle, baseline, fault, law : str
        The row's names.
    u_a_limit_nm : sequence of 3 float, optional
        The augmenter's |u_a| limit; None = no law (share 0).
    bounds : dict, optional
        Estimate name -> (lo, hi) per axis, SI (the law's ``bounds()``); None = NaN share.

    Returns
    -------
    FamilyIndicators
        The run's errors (deg), motor steps (%) and shares ([0, 1]).
    """
    t = result.t_s
    win = (t >= FAULT_S) & (t <= FAULT_S + WINDOW_S)
    err = attitude_error_deg(result.euler_rad, desired_rad)[win]
    track = attitude_error_deg(result.euler_rad, result.ref_rad)
    mc = result.motor_command_pct
    step = float(np.sqrt(np.mean(np.diff(mc, axis=0) ** 2))) if mc is not None and len(mc) > 1 \
        else math.nan
    if u_a_limit_nm is None:
        sat = 0.0
    else:
        lim = np.asarray(u_a_limit_nm, dtype=float)
        sat = float(np.mean(np.any(np.abs(result.u_a_nm) >= lim * (1.0 - 1e-9), axis=1)))
    return FamilyIndicators(vehicle=vehicle, baseline=baseline, law=law, fault=fault,
                            avg_error_deg=float(err.mean()), peak_error_deg=float(err.max()),
                            attitude_rms_deg=float(np.sqrt(np.mean(track * track))),
                            motor_step_rms_pct=step, ua_sat_share=sat,
                            on_bound_share=_on_bound_share(result, bounds),
                            fault_latched=bool(result.fault_latched))


def desired_response(vehicle_file: str | Path, baseline: str) -> np.ndarray:
    """theta_d of ``vehicle_file`` with ``baseline``: the step with no fault and no law, rad.

    Parameters
    ----------
    vehicle_file : str or Path
        A family name or a 3-DOF vehicle file.
    baseline : {"pid", "pd", "geometric"}
        The baseline's kind.

    Returns
    -------
    numpy.ndarray, shape (n, 3)
        The attitude per tick, rad.
    """
    v = family_vehicle(vehicle_file, baseline)
    sc = family_scenario(vehicle_file, v, "none")
    r = engine.run(sc, as_off(law_for(OFF_LAW)), record=False, reference=REFERENCE)
    return r.euler_rad


def family_run(vehicle_file: str | Path, baseline: str, law: str, fault: str,
               desired_rad: np.ndarray | None = None) -> FamilyIndicators:
    """One run of the family study and its indicators (module docstring).

    Parameters
    ----------
    vehicle_file : str or Path
        A family vehicle's name (``quad-450``) or a 3-DOF vehicle file.
    baseline : {"pid", "pd", "geometric"}
        The baseline kind; its gains come from the rule (sitl_plant/baseline_rules.py).
    law : str
        ``off``, a law name (``l1``, ``mrac``: the shipped law file) or a law file's path.
    fault : {"none", "load", "thrust-loss"}
        The fault at FAULT_S.
    desired_rad : array (n, 3), optional
        theta_d (:func:`desired_response`); computed when not given.

    Returns
    -------
    FamilyIndicators
    """
    path = vehicle_path(vehicle_file)
    v = family_vehicle(path, baseline)
    sc = family_scenario(path, v, fault)
    law_file = law_file_for(law)
    if desired_rad is None:
        desired_rad = desired_response(path, baseline)
    r = engine.run(sc, law_file, reference=REFERENCE)
    limit = bounds = None
    if law_file.law.kind != OFF_LAW:
        aug = Augmenter(law_file, engine.law_vehicle(sc.nominal, v), engaged=True)
        limit = aug.limit_nm
        get = getattr(aug.law, "bounds", None)
        bounds = get() if callable(get) else None
    return indicators(r, desired_rad, vehicle=path.stem, baseline=baseline, fault=fault,
                      law=_law_name(law), u_a_limit_nm=limit, bounds=bounds)


# ---------------------------------------------------------------------------------------------
# the matrix


def _run_job(job):
    path, baseline, law, fault, desired = job
    return family_run(path, baseline, law, fault, desired)


def _desired_job(job):
    return desired_response(*job)


def family_table(vehicles=None, baselines=BASELINE_KINDS, laws=DEFAULT_LAWS, faults=FAULTS,
                 workers: int = 1) -> list[FamilyRow]:
    """Every vehicle x baseline x law x fault, the law on against off (module docstring).

    Parameters
    ----------
    vehicles : sequence of str or Path, optional
        Family vehicle names or 3-DOF vehicle files; default every file of configs/vehicles/.
    baselines : sequence of str
        Baseline kinds.
    laws : sequence of str
        Law names or law file paths (each against off).
    faults : sequence of str
        Of FAULTS.
    workers : int
        Processes to run on (1 = this process).

    Returns
    -------
    list of FamilyRow
        In the order vehicle, baseline, law, fault.
    """
    paths = [vehicle_path(v) for v in (vehicles if vehicles else vehicle_files())]
    for p in paths:                            # every bad name fails before the first run
        for b in baselines:
            family_vehicle(p, b)
        v0 = load_vehicle(p)
        for f in faults:
            fault_events(v0, f)
    for law in laws:
        law_file_for(law)
    vb = [(str(p), b) for p in paths for b in baselines]
    pool = ProcessPoolExecutor(max_workers=workers) if workers > 1 else None
    try:
        mapper = pool.map if pool is not None else map
        desired = dict(zip(vb, mapper(_desired_job, vb)))
        off_jobs = [(p, b, OFF_LAW, f, desired[(p, b)]) for p, b in vb for f in faults]
        on_jobs = [(p, b, law, f, desired[(p, b)]) for p, b in vb for law in laws
                   for f in faults]
        results = list(mapper(_run_job, off_jobs + on_jobs))
    finally:
        if pool is not None:
            pool.shutdown()
    off = {(j[0], j[1], j[3]): r for j, r in zip(off_jobs, results[:len(off_jobs)])}
    return [FamilyRow(off=off[(j[0], j[1], j[3])], on=r)
            for j, r in zip(on_jobs, results[len(off_jobs):])]
