"""The scenario schema (``configs/<scenario>.toml``): a run's reference, events and vehicle.

A scenario names its vehicle file and its law files (relative to the scenario file), and holds
the attitude reference, the timed fault events, the indicator window and vehicle overrides.
Times in s, angles in deg where the key says so.

A study may fly a scenario with its vehicle file or one of its law files replaced (the study
commands' ``--vehicle FILE`` and ``--law-file FILE``): :func:`scenario_source` states what to
load as a :class:`ScenarioSource` (absolute paths, picklable, so a worker process that reloads
the scenario with :func:`load_scenario` flies the same thing), and every loaded
:class:`Scenario` keeps its source.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from mavaug.config.loader import (
    ConfigError,
    _build,
    _f,
    _k,
    _only,
    _read_toml,
    resolve,
)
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
        """Check what the keys' ranges cannot; the config loader calls this on the table.

        Here: thrust_loss_pct only on a thrust_loss event and not with d_pct, arm_fraction only on
        a load.

        Parameters
        ----------
        file : str
            The file, named in an error.
        prefix : str
            The table's dotted key, named in an error.

        Raises
        ------
        ConfigError
            One line naming the file, the key, the value and what is allowed.
        """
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
        """Law name -> the law file this scenario names for it (relative to the scenario).

        Returns
        -------
        dict of str to str
            ``l1`` and ``mrac`` -> the file names (``l1_law``, ``mrac_law``).
        """
        return {"l1": self.l1_law, "mrac": self.mrac_law}

    @property
    def disturbance_t_s(self) -> float:
        if self.t0_s >= 0.0:
            return self.t0_s
        return min((e.t_s for e in self.events), default=0.0)

    def validate(self, file, prefix):
        """Check what the keys' ranges cannot; the config loader calls this on the table.

        Every event within the run.

        Parameters
        ----------
        file : str
            The file, named in an error.
        prefix : str
            The table's dotted key, named in an error.

        Raises
        ------
        ConfigError
            One line naming the file, the key, the value and what is allowed.
        """
        for i, e in enumerate(self.events):
            if e.t_s > self.duration_s:
                raise ConfigError(file, f"events[{i}].t_s", e.t_s,
                                  f"must be within the run: [0, duration_s = {self.duration_s}]")


@dataclass(frozen=True)
class ScenarioSource:
    """What a scenario is loaded from: picklable, every path absolute.

    ``scenario`` is the scenario file. ``vehicle``, when given, replaces the scenario's
    ``vehicle`` key (its ``vehicle_overrides`` still apply to the true vehicle). Each
    ``(kind, path)`` of ``law_files`` replaces the scenario's law file for the law ``kind``
    (``l1_law``, ``mrac_law``), so :func:`mavaug.config.law_for` picks it up.
    """

    scenario: str
    vehicle: str | None = None
    law_files: tuple[tuple[str, str], ...] = ()

    @property
    def replaced(self) -> bool:
        """True when the vehicle or a law file is not the scenario's own."""
        return self.vehicle is not None or bool(self.law_files)

    def inputs(self) -> dict:
        """The replacing files, as a study's JSON states them: ``{"vehicle": path or None,
        "law_files": {kind: path}}``.

        Returns
        -------
        dict
            ``"vehicle"``: the replacing vehicle file's absolute path, or None; ``"law_files"``:
            law kind -> the replacing law file's absolute path.
        """
        return {"vehicle": self.vehicle, "law_files": dict(self.law_files)}

    def label(self) -> str:
        """The replacing files by name, e.g. ``vehicle quad-450.toml, l1 law file k40.toml``
        ("" when none).

        Returns
        -------
        str
            The label.
        """
        parts = [f"vehicle {Path(self.vehicle).name}"] if self.vehicle else []
        parts += [f"{kind} law file {Path(p).name}" for kind, p in self.law_files]
        return ", ".join(parts)


@dataclass(frozen=True)
class StudyScenarioConfig(ScenarioConfig):
    """A scenario's settings with law files replaced by :class:`ScenarioSource`: ``law_files``
    (kind, absolute path) replace the scenario's file for their kind, also for a law the
    scenario has no key for (``off``, a registered law of a plugin). Never read from a file."""

    replaced_law_files: tuple[tuple[str, str], ...] = ()

    def law_files(self) -> dict[str, str]:
        """The scenario's law files with the replacing ones in their place.

        Returns
        -------
        dict of str to str
            Law name -> its file (absolute for a replacing one).
        """
        return {**super().law_files(), **dict(self.replaced_law_files)}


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
    #: what it was loaded from (None: built in code, not loaded)
    source: ScenarioSource | None = None

    @property
    def nominal(self) -> VehicleConfig:
        """The vehicle the law's nominal model is built from (the vehicle file, no overrides)."""
        return self.vehicle if self.nominal_vehicle is None else self.nominal_vehicle


#: vehicle keys of the 1-DOF test-bed alone (``mode = "pitch"``): a 3-DOF vehicle has no pivot
TEST_BED_ONLY = ("com_offset_m",)


def scenario_source(name_or_path: str | Path, vehicle: str | Path | None = None,
                    law_file: str | Path | None = None) -> ScenarioSource:
    """The source of a scenario with its vehicle file or a law file replaced.

    Parameters
    ----------
    name_or_path : str or Path
        The scenario: a name in configs/ or a TOML path.
    vehicle : str or Path, optional
        A vehicle file that replaces the scenario's ``vehicle`` key (a path, relative to the
        working directory, or a name in configs/ such as ``vehicles/quad-450``).
    law_file : str or Path, optional
        A law file that replaces the scenario's file for the law of its own ``[law] kind``.

    Returns
    -------
    ScenarioSource
        Absolute paths, so a worker process in another directory loads the same files.

    Raises
    ------
    ConfigError
        A file is missing or does not load (the law file is loaded to read its kind).
    """
    from mavaug.config.law import load_law
    scenario = str(resolve(name_or_path).absolute())
    vpath = None if vehicle is None else str(_found("vehicle", vehicle))
    laws: tuple[tuple[str, str], ...] = ()
    if law_file is not None:
        lpath = _found("law", law_file)
        laws = ((load_law(lpath).law.kind, str(lpath)),)
    return ScenarioSource(scenario=scenario, vehicle=vpath, law_files=laws)


def _found(what: str, name: str | Path) -> Path:
    """The absolute path of a vehicle or law file (``what``); a missing one is one line naming
    the bundled files of that kind."""
    try:
        return resolve(name).absolute()
    except ConfigError as exc:
        from mavaug.config.loader import CONFIG_DIR
        top = sorted(f"{q.parent.name}/{q.stem}" if q.parent != CONFIG_DIR else q.stem
                     for q in (*CONFIG_DIR.glob("*.toml"), *CONFIG_DIR.glob("*/*.toml"))
                     if _tables(q) & {what})
        raise ConfigError(exc.file, exc.key, exc.value,
                          f"no such file; {what} files in configs/: " + ", ".join(top)) from None


def _tables(path: Path) -> set:
    """The top-level tables of a bundled TOML file (empty if it does not read)."""
    try:
        return set(_read_toml(path))
    except ConfigError:
        return set()


def load_scenario(name_or_path: str | Path | ScenarioSource) -> Scenario:
    """Load a scenario and its vehicles (the vehicle file, and it with ``vehicle_overrides``).

    Parameters
    ----------
    name_or_path : str, Path or ScenarioSource
        A name in configs/, a TOML path, or a :class:`ScenarioSource` (the scenario with its
        vehicle file or law files replaced, :func:`scenario_source`).

    Returns
    -------
    Scenario
        The scenario's settings, its true vehicle (the vehicle file with ``vehicle_overrides``),
        its nominal vehicle (the vehicle file alone) and its :class:`ScenarioSource`.

    Raises
    ------
    ConfigError
        A key, value or file is not allowed (one line), also a test-bed key
        (:data:`TEST_BED_ONLY`) among the overrides of a 3-DOF vehicle.
    """
    src = name_or_path if isinstance(name_or_path, ScenarioSource) else None
    path = resolve(src.scenario if src else name_or_path)
    cfg = _scenario_config(path)
    if src is not None:
        cfg = _replaced(cfg, src)
    vpath = resolve(cfg.vehicle, path.parent)
    vehicle, nominal = _vehicles(path, vpath, cfg.vehicle_overrides)
    source = src or ScenarioSource(scenario=str(path.absolute()))
    return Scenario(path=path, config=cfg, vehicle=vehicle, nominal_vehicle=nominal,
                    source=source)


def _scenario_config(path: Path) -> ScenarioConfig:
    """The scenario file's settings, validated."""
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
    return _build(str(path), "", data, ScenarioConfig)


def _replaced(cfg: ScenarioConfig, src: ScenarioSource) -> ScenarioConfig:
    """``cfg`` with the vehicle file and law files of ``src`` in place of its own."""
    keys = {f.name for f in dataclasses.fields(ScenarioConfig)}
    named = {f"{kind}_law": p for kind, p in src.law_files if f"{kind}_law" in keys}
    out = dataclasses.replace(cfg, **named, **({"vehicle": src.vehicle} if src.vehicle else {}))
    if src.law_files:
        out = StudyScenarioConfig(**{f.name: getattr(out, f.name)
                                     for f in dataclasses.fields(ScenarioConfig)},
                                  replaced_law_files=src.law_files)
    return out


def _vehicles(path: Path, vpath: Path,
              overrides: dict) -> tuple[VehicleConfig, VehicleConfig | None]:
    """(the true vehicle, the nominal one or None when the same) of the scenario ``path``."""
    try:
        vehicle = load_vehicle(vpath, overrides)
    except ConfigError as exc:
        if not overrides:
            raise
        raise ConfigError(f"{exc.file} (with vehicle_overrides from {path})", exc.key, exc.value,
                          exc.allowed) from None
    if not overrides:
        return vehicle, None
    nominal = load_vehicle(vpath)
    if nominal.mode == "attitude":
        for key in TEST_BED_ONLY:
            if key in overrides:
                raise ConfigError(str(path), f"vehicle_overrides.{key}", overrides[key],
                                  f"a key of the 1-DOF test-bed (mode = 'pitch') only; the "
                                  f"vehicle {vpath} is 3-DOF (mode = 'attitude'): "
                                  "allowed with it a scenario without this override")
    return vehicle, nominal


def load_scenario_or_vehicle(name_or_path: str | Path) -> tuple[Scenario | None, VehicleConfig]:
    """A file that is either a scenario or a vehicle: (scenario or None, the vehicle a law is
    built for).

    A file whose only table is ``[vehicle]`` is a vehicle file; anything else loads (and is
    validated) as a scenario, and the vehicle is its nominal one (the vehicle file without the
    scenario's overrides, which describe the true vehicle only).

    Parameters
    ----------
    name_or_path : str or Path
        A scenario or vehicle file, by path or by name in ``configs/``.

    Returns
    -------
    scenario : Scenario or None
        The scenario, or None for a vehicle file.
    vehicle : VehicleConfig
        The vehicle a law is built for.

    Raises
    ------
    ConfigError
        No such file, or a key, value or table that is not allowed (one line).
    """
    path = resolve(name_or_path)
    if set(_read_toml(path)) == {"vehicle"}:
        return None, load_vehicle(path)
    sc = load_scenario(path)
    return sc, sc.nominal
