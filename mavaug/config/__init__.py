"""Configuration: frozen dataclasses loaded from TOML, validated, unknown keys rejected.

Every error is a :class:`ConfigError` that names the file, the key, the offending value and what
is allowed, so the CLI can print one line instead of a traceback.

Files
-----
- ``configs/vehicle.toml``  -> :class:`VehicleConfig` (plant physics, motors, baseline, sensors)
- ``configs/l1.toml``, ``configs/mrac.toml`` -> :class:`LawFile`: the law's settings
  (+ :class:`AugmenterConfig`)
- ``configs/<scenario>.toml`` -> :class:`ScenarioConfig` (reference, events, vehicle overrides)

Units are in the key names (``_s``, ``_nm``, ``_kg_m2`` ...). Three-element lists are roll, pitch,
yaw (body x, y, z).

Modules: :mod:`~mavaug.config.loader` (the generic TOML-to-dataclass loader, :func:`resolve`,
:data:`CONFIG_DIR`), and one schema each: :mod:`~mavaug.config.vehicle`,
:mod:`~mavaug.config.law`, :mod:`~mavaug.config.scenario`. Every public name is re-exported
here, so ``from mavaug.config import X`` is the way to import them.
"""

from __future__ import annotations

from mavaug.config.law import (
    AugmenterConfig,
    LawConfig,
    LawFile,
    as_kind,
    as_off,
    law_for,
    load_law,
)
from mavaug.config.loader import CONFIG_DIR, ConfigError, Vec3, config_dir, resolve
from mavaug.config.scenario import (
    EventConfig,
    ReferenceConfig,
    Scenario,
    ScenarioConfig,
    ScenarioSource,
    load_scenario,
    load_scenario_or_vehicle,
    scenario_source,
)
from mavaug.config.vehicle import (
    BaselineConfig,
    MotorConfig,
    SensorConfig,
    VehicleConfig,
    load_vehicle,
)

__all__ = [
    "CONFIG_DIR", "AugmenterConfig", "BaselineConfig", "ConfigError",
    "EventConfig", "LawConfig", "LawFile", "MotorConfig", "ReferenceConfig",
    "Scenario", "ScenarioConfig", "ScenarioSource", "SensorConfig", "Vec3", "VehicleConfig",
    "as_kind", "as_off",
    "config_dir", "law_for", "load_law", "load_scenario", "load_scenario_or_vehicle",
    "load_vehicle", "resolve", "scenario_source",
]
