"""The scenario schema (``configs/<scenario>.toml``): a run's reference, events and vehicle.

A scenario names its vehicle file and its law files (relative to the scenario file), and holds
the attitude reference, the timed fault events, the indicator window and vehicle overrides.
Times in s, angles in deg where the key says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mavaug.config.loader import ConfigError, _build, _f, _k, _only, _read_toml, resolve
from mavaug.config.vehicle import VehicleConfig, load_vehicle

#: events a scenario may hold at most (the paper's scenarios hold one or two); more would only
#: make a run slow to load and to replay, never a different experiment
MAX_EVENTS = 10_000


@dataclass(frozen=True)
class ReferenceConfig:
    """Attitude reference: zero, step or pulse wave on one axis."""

    kind: str = _f("zero", choices=("zero", "step", "pulse"))
    axis: str = _f("pitch", choices=("roll", "pitch", "yaw"))
    amplitude_deg: float = _f(0.0, lo=-90.0, hi=90.0)
    start_s: float = _f(1.0, lo=0.0)
    period_s: float = _f(10.0, lo=0.0, lo_open=True)
    duty: float = _f(0.5, lo=0.0, hi=1.0, lo_open=True)


@dataclass(frozen=True)
class EventConfig:
    """A timed fault: thrust loss d on a motor, a load on an arm, an extra input delay
    (``delay_s``, s, on the torque command from ``t_s`` on, as ``mavaug.engine.run``'s
    ``extra_delay_s`` at ``extra_delay_onset_s``), or clear (the thrust losses and loads).

    A thrust loss is given either as the throttle offset ``d_pct`` (Eq. 39) or as
    ``thrust_loss_pct``, the share of the motor's hover thrust it loses: the plant then sets
    d = (sqrt(1 - thrust_loss_pct / 100) - 1) Omega_0 / m from its throttle map
    (sitl_plant/faults.py ``resolved_event``), exact at hover. A load sits at ``arm_fraction``
    of the arm from the centre (1 = the tip)."""

    t_s: float = _f(0.0, lo=0.0)
    kind: str = _f("thrust_loss", choices=("thrust_loss", "load", "delay", "clear"))
    motor: int = _f(1, lo=1, hi=8)
    d_pct: float = _f(0.0, lo=-100.0, hi=100.0)
    arm: int = _f(1, lo=1, hi=8)
    mass_kg: float = _f(0.0, lo=0.0, hi=10.0)
    delay_s: float = _f(0.0, lo=0.0, hi=1.0)
    #: load: where the mass sits on its arm, a fraction of the arm length from the centre
    arm_fraction: float = _f(1.0, lo=0.0, hi=1.0)
    #: thrust_loss: the motor's thrust loss at hover, % of its hover thrust (0 = use d_pct)
    thrust_loss_pct: float = _f(0.0, lo=0.0, hi=100.0)

    def validate(self, file, prefix):
        if self.thrust_loss_pct != 0.0:
            if self.kind != "thrust_loss":
                raise ConfigError(file, _k(prefix, "thrust_loss_pct"), self.thrust_loss_pct,
                                  f"only a thrust_loss event takes it (kind is {self.kind!r})")
            if self.d_pct != 0.0:
                raise ConfigError(file, _k(prefix, "d_pct"), self.d_pct,
                                  "give d_pct or thrust_loss_pct, not both: allowed d_pct = 0 "
                                  "with thrust_loss_pct > 0")
        if self.arm_fraction != 1.0 and self.kind != "load":
            raise ConfigError(file, _k(prefix, "arm_fraction"), self.arm_fraction,
                              f"only a load event takes it (kind is {self.kind!r})")


@dataclass(frozen=True)
class ScenarioConfig:
    """A run: duration, reference, fault events, the indicator window and vehicle overrides."""

    name: str = _f("unnamed")
    description: str = _f("")
    duration_s: float = _f(20.0, lo=0.0, lo_open=True, hi=3600.0)
    #: the disturbance time t0 for the indicators (Sec. 5); negative = first event
    t0_s: float = _f(-1.0)
    #: indicator window after t0, s
    window_s: float = _f(3.0, lo=0.0, lo_open=True)
    #: vehicle file, relative to the scenario file
    vehicle: str = _f("vehicle.toml")
    #: per-scenario law overrides (e.g. the experiment's K = 0.7 ...), relative file name or ""
    l1_law: str = _f("l1.toml")
    mrac_law: str = _f("mrac.toml")
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    events: tuple[EventConfig, ...] = _f(())
    #: "sim" = Tables 1-3 (sup e after start-up); "experiment" = Sec. 6 indicators
    kind: str = _f("sim", choices=("sim", "experiment"))
    #: vehicle keys replaced for this scenario (a sub-table with VehicleConfig's keys)
    vehicle_overrides: dict = _f({})

    def law_files(self) -> dict[str, str]:
        """Law name -> the law file this scenario names for it (relative to the scenario)."""
        return {"l1": self.l1_law, "mrac": self.mrac_law}

    @property
    def disturbance_t_s(self) -> float:
        if self.t0_s >= 0.0:
            return self.t0_s
        return min((e.t_s for e in self.events), default=0.0)

    def validate(self, file, prefix):
        for i, e in enumerate(self.events):
            if e.t_s > self.duration_s:
                raise ConfigError(file, f"events[{i}].t_s", e.t_s,
                                  f"must be within the run: [0, duration_s = {self.duration_s}]")


@dataclass(frozen=True)
class Scenario:
    """A loaded scenario with its resolved vehicles.

    ``vehicle`` is the true vehicle, the plant that flies: the vehicle file with the scenario's
    ``vehicle_overrides``. ``nominal_vehicle`` is the vehicle file alone, what the law's nominal
    model is built from (the law file may still replace its inertia and damping); None = the same
    as ``vehicle``. A scenario describes the true vehicle and never moves the nominal model.
    """

    path: Path
    config: ScenarioConfig
    vehicle: VehicleConfig
    nominal_vehicle: VehicleConfig | None = None

    @property
    def nominal(self) -> VehicleConfig:
        """The vehicle the law's nominal model is built from (the vehicle file, no overrides)."""
        return self.vehicle if self.nominal_vehicle is None else self.nominal_vehicle


def load_scenario(name_or_path: str | Path) -> Scenario:
    path = resolve(name_or_path)
    raw = _read_toml(path)
    _only(path, raw, "scenario", "reference", "events", "vehicle_overrides")
    data = raw.get("scenario", {})
    if not isinstance(data, dict):
        raise ConfigError(str(path), "scenario", data, "expected a [scenario] table")
    data = dict(data)
    for k in ("reference", "events", "vehicle_overrides"):
        if k in raw:
            data[k] = raw[k]
    if "events" in data and not isinstance(data["events"], list):
        raise ConfigError(str(path), "events", data["events"], "expected [[events]] tables")
    if len(data.get("events", ())) > MAX_EVENTS:
        raise ConfigError(str(path), "events", f"{len(data['events'])} events",
                          f"allowed: at most {MAX_EVENTS} events in a scenario")
    cfg = _build(str(path), "", data, ScenarioConfig)
    vpath = resolve(cfg.vehicle, path.parent)
    try:
        vehicle = load_vehicle(vpath, cfg.vehicle_overrides)
    except ConfigError as exc:
        if not cfg.vehicle_overrides:
            raise
        raise ConfigError(f"{exc.file} (with vehicle_overrides from {path})", exc.key, exc.value,
                          exc.allowed) from None
    nominal = load_vehicle(vpath) if cfg.vehicle_overrides else None
    return Scenario(path=path, config=cfg, vehicle=vehicle, nominal_vehicle=nominal)


def load_scenario_or_vehicle(name_or_path: str | Path) -> tuple[Scenario | None, VehicleConfig]:
    """A file that is either a scenario or a vehicle: (scenario or None, the vehicle a law is
    built for).

    A file whose only table is ``[vehicle]`` is a vehicle file; anything else loads (and is
    validated) as a scenario, and the vehicle is its nominal one (the vehicle file without the
    scenario's overrides, which describe the true vehicle only).
    """
    path = resolve(name_or_path)
    if set(_read_toml(path)) == {"vehicle"}:
        return None, load_vehicle(path)
    sc = load_scenario(path)
    return sc, sc.nominal
