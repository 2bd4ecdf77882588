"""Configuration: frozen dataclasses loaded from TOML, validated, unknown keys rejected.

Every error is a :class:`ConfigError` that names the file, the key, the offending value and what
is allowed, so the CLI can print one line instead of a traceback.

Files
-----
- ``configs/vehicle.toml``  -> :class:`VehicleConfig` (plant physics, motors, baseline, sensors)
- ``configs/l1.toml``, ``configs/mrac.toml`` -> :class:`LawConfig` (+ :class:`AugmenterConfig`)
- ``configs/<scenario>.toml`` -> :class:`ScenarioConfig` (reference, events, vehicle overrides)

Units are in the key names (``_s``, ``_nm``, ``_kg_m2`` ...). Three-element lists are roll, pitch,
yaw (body x, y, z).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path


def config_dir() -> Path:
    """The bundled ``configs/`` directory, as a real directory on disk.

    The repository's top-level ``configs/`` is installed as the package ``mavaug.configs``
    (pyproject.toml), so it is found through :mod:`importlib.resources` in a wheel, an sdist
    install and an editable install alike. Imported from a checkout that was never installed
    (``python -m mavaug.cli`` in the repository), the sibling ``configs/`` is used. Should the
    resources not be plain files (a zip import), they are copied once into a temporary
    directory, because scenario files name their vehicle and laws by relative path.
    """
    try:
        res = resources.files("mavaug.configs")
    except ModuleNotFoundError:
        res = None
    if isinstance(res, Path) and res.is_dir():
        return res
    checkout = Path(__file__).resolve().parent.parent / "configs"
    if res is None or checkout.is_dir():
        return checkout
    import atexit
    import shutil
    import tempfile
    tmp = Path(tempfile.mkdtemp(prefix="mavaug-configs-"))
    atexit.register(shutil.rmtree, tmp, True)
    for item in res.iterdir():
        if item.is_file():
            (tmp / item.name).write_bytes(item.read_bytes())
    return tmp


#: The bundled configs (``paper-load`` -> CONFIG_DIR / "paper-load.toml"); see :func:`config_dir`.
CONFIG_DIR = config_dir()

Vec3 = tuple[float, float, float]


class ConfigError(ValueError):
    """A configuration file, key or value is not allowed."""

    def __init__(self, file: str, key: str, value: object, allowed: str):
        self.file, self.key, self.value, self.allowed = file, key, value, allowed
        super().__init__(f"{file}: key '{key}' = {value!r}: {allowed}")


# --------------------------------------------------------------------------------------------
# Field helpers: range metadata lives on the field so the loader can check it generically.


def _f(default, lo=None, hi=None, lo_open=False, hi_open=False, choices=None, doc=""):
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "choices": choices,
            "doc": doc}
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


def _range_text(m) -> str:
    if m["choices"] is not None:
        return "one of " + ", ".join(repr(c) for c in m["choices"])
    lo = "(" if m["lo_open"] else "["
    hi = ")" if m["hi_open"] else "]"
    a = "-inf" if m["lo"] is None else repr(m["lo"])
    b = "inf" if m["hi"] is None else repr(m["hi"])
    lo = "(" if m["lo"] is None else lo
    hi = ")" if m["hi"] is None else hi
    return f"allowed: a number in {lo}{a}, {b}{hi}"


def _check_num(file, key, x, m):
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ConfigError(file, key, x, "expected a number")
    x = float(x)
    if not math.isfinite(x):
        raise ConfigError(file, key, x, "expected a finite number")
    lo, hi = m["lo"], m["hi"]
    bad = (lo is not None and (x < lo or (m["lo_open"] and x == lo))) or (
        hi is not None and (x > hi or (m["hi_open"] and x == hi)))
    if bad:
        raise ConfigError(file, key, x, _range_text(m))
    return x


def _coerce(file: str, key: str, raw, tp, m):
    """Check one value against its annotated type and range; return the typed value."""
    origin = typing.get_origin(tp)
    if tp is float:
        return _check_num(file, key, raw, m)
    if tp is int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ConfigError(file, key, raw, "expected an integer")
        _check_num(file, key, raw, m)
        return int(raw)
    if tp is bool:
        if not isinstance(raw, bool):
            raise ConfigError(file, key, raw, "expected true or false")
        return raw
    if tp is str:
        if not isinstance(raw, str):
            raise ConfigError(file, key, raw, "expected a string")
        if m["choices"] is not None and raw not in m["choices"]:
            raise ConfigError(file, key, raw, _range_text(m))
        return raw
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:  # variable length
            if not isinstance(raw, list):
                raise ConfigError(file, key, raw, "expected a list")
            return tuple(_coerce(file, f"{key}[{i}]", r, args[0], m) for i, r in enumerate(raw))
        if not isinstance(raw, list) or len(raw) != len(args):
            raise ConfigError(file, key, raw, f"expected a list of {len(args)} numbers")
        return tuple(_coerce(file, f"{key}[{i}]", r, a, m) for i, (r, a) in enumerate(zip(raw, args)))
    if dataclasses.is_dataclass(tp):
        return _build(file, key, raw, tp)
    if tp is dict:
        if not isinstance(raw, dict):
            raise ConfigError(file, key, raw, "expected a table")
        return dict(raw)
    raise TypeError(f"unsupported config type {tp!r}")  # programming error, not user input


def _build(file: str, prefix: str, raw, cls):
    """Build dataclass ``cls`` from table ``raw``; reject unknown keys; run ``cls.validate``."""
    if not isinstance(raw, dict):
        raise ConfigError(file, prefix or "<root>", raw, "expected a table")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for k in raw:
        if k not in fields:
            raise ConfigError(file, f"{prefix}.{k}" if prefix else k, raw[k],
                              "unknown key; allowed keys: " + ", ".join(sorted(fields)))
    kw = {}
    for name, f in fields.items():
        key = f"{prefix}.{name}" if prefix else name
        if name in raw:
            kw[name] = _coerce(file, key, raw[name], hints[name], f.metadata or _NO_META)
        elif dataclasses.is_dataclass(hints[name]) and f.default is dataclasses.MISSING and \
                f.default_factory is dataclasses.MISSING:
            kw[name] = _build(file, key, {}, hints[name])
    obj = cls(**kw)
    if hasattr(obj, "validate"):
        obj.validate(file, prefix)
    return obj


_NO_META = {"lo": None, "hi": None, "lo_open": False, "hi_open": False, "choices": None, "doc": ""}


def _bounds(file, key, pair):
    lo, hi = pair
    if not lo < hi:
        raise ConfigError(file, key, list(pair), "lower bound must be below upper bound")


def _k(prefix, name):
    return f"{prefix}.{name}" if prefix else name


# --------------------------------------------------------------------------------------------
# Vehicle


@dataclass(frozen=True)
class MotorConfig:
    """Motor model: Omega = m (T + d) + q (Eq. 39), first-order lag, thrust k_T Omega^2."""

    throttle_slope_rad_s_pct: float = _f(6.06, lo=0.0, lo_open=True)
    throttle_offset_rad_s: float = _f(78.9, lo=0.0)
    hover_speed_rad_s: float = _f(387.84, lo=0.0, lo_open=True)
    lag_s: float = _f(0.015, lo=0.0, hi=1.0)
    #: 0 means derive from hover: k_T = m g / (n Omega_0^2)
    thrust_coeff_n_s2: float = _f(0.0, lo=0.0)
    #: drag torque coefficient k_Q, N m s^2 (yaw torque k_Q Omega^2)
    drag_coeff_nm_s2: float = _f(4.0e-7, lo=0.0)
    throttle_min_pct: float = _f(0.0, lo=0.0, hi=100.0)
    throttle_max_pct: float = _f(100.0, lo=0.0, hi=100.0)

    def validate(self, file, prefix):
        if not self.throttle_min_pct < self.throttle_max_pct:
            raise ConfigError(file, _k(prefix, "throttle_max_pct"), self.throttle_max_pct,
                              f"must be above throttle_min_pct = {self.throttle_min_pct}")


@dataclass(frozen=True)
class BaselineConfig:
    """Onboard baseline: attitude P -> rate PID (D on measurement, anti-windup)."""

    attitude_p_1_s: Vec3 = _f((3.0, 3.0, 2.0), lo=0.0)
    rate_p_nm_s_rad: Vec3 = _f((0.5, 0.5, 0.3), lo=0.0)
    rate_i_nm_rad: Vec3 = _f((0.1, 0.1, 0.05), lo=0.0)
    rate_d_nm_s2_rad: Vec3 = _f((0.0, 0.0, 0.0), lo=0.0)
    #: first-order filter on the D term, s
    d_filter_s: float = _f(0.005, lo=0.0, hi=1.0)
    #: anti-windup: clamp on the integrator contribution, N m
    integrator_limit_nm: Vec3 = _f((1.0, 1.0, 0.3), lo=0.0)
    rate_limit_rad_s: Vec3 = _f((4.0, 4.0, 2.0), lo=0.0, lo_open=True)


@dataclass(frozen=True)
class SensorConfig:
    """Seeded sensor noise and lag."""

    gyro_noise_rad_s: float = _f(0.0, lo=0.0)
    attitude_noise_rad: float = _f(0.0, lo=0.0)
    #: first-order lag on the gyro and attitude measurement, s (0 = none)
    lag_s: float = _f(0.0, lo=0.0, hi=1.0)
    seed: int = _f(1, lo=0)


@dataclass(frozen=True)
class VehicleConfig:
    """The SITL vehicle (Eqs. 1-6, 38-43). Everything the plant and the baseline need."""

    mode: str = _f("pitch", choices=("pitch", "attitude"))
    frame: str = _f("plus", choices=("plus", "x"))
    mass_kg: float = _f(1.5, lo=0.0, lo_open=True)
    arm_length_m: float = _f(0.28, lo=0.0, lo_open=True)
    inertia_kg_m2: Vec3 = _f((0.1, 0.1, 0.18), lo=0.0, lo_open=True)
    #: A = diag(damping) in M_damp = A omega (Eq. 5); negative is dissipative
    damping_nm_s_rad: Vec3 = _f((-0.02, -0.02, -0.02), hi=0.0)
    #: per-axis limit of the commanded torque u = sat(u_b + u_a); also the wire normalisation
    torque_limit_nm: Vec3 = _f((2.5, 2.5, 0.6), lo=0.0, lo_open=True)
    control_rate_hz: float = _f(500.0, lo=1.0, hi=10000.0)
    physics_rate_hz: float = _f(2000.0, lo=1.0, hi=100000.0)
    #: transport/ESC delay between the torque command and the motors, s
    input_delay_s: float = _f(0.002, lo=0.0, hi=0.5)
    #: test-bed only: centre of mass below (+) or above (-) the pivot, m (pendulum term)
    com_offset_m: float = _f(0.0, lo=-1.0, hi=1.0)
    motors: MotorConfig = field(default_factory=MotorConfig)
    baseline: BaselineConfig = field(default_factory=BaselineConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)

    @property
    def control_dt_s(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def substeps(self) -> int:
        return int(round(self.physics_rate_hz / self.control_rate_hz))

    def validate(self, file, prefix):
        ratio = self.physics_rate_hz / self.control_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(file, _k(prefix, "physics_rate_hz"), self.physics_rate_hz,
                              f"must be an integer multiple of control_rate_hz = "
                              f"{self.control_rate_hz}")


# --------------------------------------------------------------------------------------------
# Laws and augmenter


@dataclass(frozen=True)
class BoundsConfig:
    """Projection bounds [lo, hi] of each estimate, shared by the three axes."""

    alpha1_nm_s_rad: tuple[float, float] = _f((-0.5, 0.5))
    alpha2: tuple[float, float] = _f((-0.5, 0.5))
    #: alpha3 bounds are relative to its nominal value -H0 (Eq. 14), kg m^2
    alpha3_kg_m2: tuple[float, float] = _f((-0.1, 0.1))
    lam: tuple[float, float] = _f((0.1, 2.0))
    sigma_nm: tuple[float, float] = _f((-3.0, 3.0))

    def validate(self, file, prefix):
        for f in dataclasses.fields(self):
            _bounds(file, _k(prefix, f.name), getattr(self, f.name))
        if self.lam[0] <= 0.0:
            raise ConfigError(file, _k(prefix, "lam"), list(self.lam),
                              "lambda must stay positive: lower bound > 0")


@dataclass(frozen=True)
class GammaConfig:
    """Adaptation gains Gamma_1..Gamma_5 (Eqs. 33-37)."""

    alpha1: float = _f(2000.0, lo=0.0)
    alpha2: float = _f(2000.0, lo=0.0)
    alpha3: float = _f(0.0, lo=0.0)
    lam: float = _f(2000.0, lo=0.0)
    sigma: float = _f(20000.0, lo=0.0)


@dataclass(frozen=True)
class LawConfig:
    """An adaptive law: kind, predictor gain L, filter gain K, projection, actuator model G(s)."""

    kind: str = _f("l1", choices=("l1", "mrac", "off"))
    #: L1 filter gain K in C(s) = K F D / (1 + K F D), D = 1/s (Eqs. 19-20, 32), 1/s
    k_filter_1_s: float = _f(40.0, lo=0.0, lo_open=True)
    #: predictor gain L = diag(l), Hurwitz: negative, 1/s (Eq. 29)
    l_gain_1_s: float = _f(-50.0, hi=0.0, hi_open=True)
    #: projection epsilon (where the projection starts)
    eps: float = _f(0.9, lo=0.0, lo_open=True)
    #: nominal actuator model G(s) (Eq. 21): first-order lag, s
    actuator_lag_s: float = _f(0.015, lo=0.0, hi=1.0)
    #: nominal actuator model G(s): pure delay, s (the zero-order hold is implicit in the discrete step)
    actuator_delay_s: float = _f(0.002, lo=0.0, hi=0.05)
    #: nominal inertia I0 and damping A0 used by the predictor; empty = take the vehicle's
    inertia_kg_m2: tuple[float, ...] = _f((), lo=0.0, lo_open=True)
    damping_nm_s_rad: tuple[float, ...] = _f((), hi=0.0)
    gamma: GammaConfig = field(default_factory=GammaConfig)
    bounds: BoundsConfig = field(default_factory=BoundsConfig)

    def validate(self, file, prefix):
        for name in ("inertia_kg_m2", "damping_nm_s_rad"):
            v = getattr(self, name)
            if len(v) not in (0, 3):
                raise ConfigError(file, _k(prefix, name), list(v),
                                  "expected an empty list (use the vehicle's) or 3 numbers")


@dataclass(frozen=True)
class AugmenterConfig:
    """Safety wrapper around a law (mavaug/augmenter.py)."""

    #: |u_a| limit per axis, N m
    u_a_limit_nm: Vec3 = _f((1.5, 2.0, 0.3), lo=0.0)
    #: engage/disengage ramp duration, s
    ramp_s: float = _f(0.5, lo=0.0, hi=60.0)
    #: maximum change of u_a per second as a fraction of the vehicle torque limit (1 %/step at 500 Hz = 5/s)
    rate_limit_frac_per_s: float = _f(5.0, lo=0.0, lo_open=True)
    dt_min_s: float = _f(1.0e-4, lo=0.0, lo_open=True)
    dt_max_s: float = _f(0.02, lo=0.0, lo_open=True)
    #: telemetry older than this freezes adaptation and ramps u_a to zero, s (2.5 periods at 500 Hz: detected within 3)
    stale_s: float = _f(0.005, lo=0.0, lo_open=True)
    #: an estimate-state magnitude above this is treated as an exploding law
    explode_limit: float = _f(1.0e6, lo=0.0, lo_open=True)

    def validate(self, file, prefix):
        if not self.dt_min_s < self.dt_max_s:
            raise ConfigError(file, _k(prefix, "dt_max_s"), self.dt_max_s,
                              f"must be above dt_min_s = {self.dt_min_s}")


@dataclass(frozen=True)
class LawFile:
    law: LawConfig = field(default_factory=LawConfig)
    augmenter: AugmenterConfig = field(default_factory=AugmenterConfig)


# --------------------------------------------------------------------------------------------
# Scenario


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
    """A timed fault: thrust loss d on a motor, a load on an arm, or clear."""

    t_s: float = _f(0.0, lo=0.0)
    kind: str = _f("thrust_loss", choices=("thrust_loss", "load", "clear"))
    motor: int = _f(1, lo=1, hi=8)
    d_pct: float = _f(0.0, lo=-100.0, hi=100.0)
    arm: int = _f(1, lo=1, hi=8)
    mass_kg: float = _f(0.0, lo=0.0, hi=10.0)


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


# --------------------------------------------------------------------------------------------
# Loading


def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(str(path), "<file>", str(path), "file not found") from None
    except OSError as exc:
        raise ConfigError(str(path), "<file>", str(path), f"cannot read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), "<file>", str(path), f"not valid TOML: {exc}") from None


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def resolve(name_or_path: str | Path, base: Path | None = None) -> Path:
    """A config file by path, or by name in ``configs/`` (``paper-load`` -> configs/paper-load.toml)."""
    p = Path(name_or_path)
    # a name given in a file is relative to that file first, then the working directory
    candidates = [base / p, p] if base is not None and not p.is_absolute() else [p]
    candidates += [CONFIG_DIR / p, CONFIG_DIR / f"{p}.toml"]
    for c in candidates:
        if c.is_file():
            return c
    known = sorted(q.stem for q in CONFIG_DIR.glob("*.toml"))
    raise ConfigError(str(p), "<file>", str(name_or_path),
                      "no such file; scenarios in configs/: " + ", ".join(known))


def load_vehicle(path: str | Path, overrides: dict | None = None) -> VehicleConfig:
    path = resolve(path)
    raw = _read_toml(path)
    _only(path, raw, "vehicle")
    data = _merge(raw.get("vehicle", {}), overrides or {})
    return _build(str(path), "vehicle", data, VehicleConfig)


def load_law(path: str | Path) -> LawFile:
    path = resolve(path)
    raw = _read_toml(path)
    return _build(str(path), "", raw, LawFile)


def law_for(kind: str, scenario: "Scenario | None" = None) -> LawFile:
    """The law file for ``kind`` (l1 | mrac | off), taking the scenario's per-law choice."""
    if kind == "off":
        return as_off(load_law(CONFIG_DIR / "l1.toml"))
    if scenario is not None:
        name = scenario.config.l1_law if kind == "l1" else scenario.config.mrac_law
        return load_law(resolve(name, scenario.path.parent))
    return load_law(CONFIG_DIR / f"{kind}.toml")


def as_off(law_file: LawFile) -> LawFile:
    """The same settings with the law switched off (the augmenter keeps its limits)."""
    return dataclasses.replace(law_file, law=dataclasses.replace(law_file.law, kind="off"))


def _only(path, raw, *tables):
    for k in raw:
        if k not in tables:
            raise ConfigError(str(path), k, raw[k], "unknown table; allowed: " + ", ".join(tables))


@dataclass(frozen=True)
class Scenario:
    """A loaded scenario with its resolved vehicle."""

    path: Path
    config: ScenarioConfig
    vehicle: VehicleConfig


def load_scenario(name_or_path: str | Path) -> Scenario:
    path = resolve(name_or_path)
    raw = _read_toml(path)
    _only(path, raw, "scenario", "reference", "events", "vehicle_overrides")
    data = dict(raw.get("scenario", {}))
    for k in ("reference", "events", "vehicle_overrides"):
        if k in raw:
            data[k] = raw[k]
    if "events" in data and not isinstance(data["events"], list):
        raise ConfigError(str(path), "events", data["events"], "expected [[events]] tables")
    cfg = _build(str(path), "", data, ScenarioConfig)
    vpath = resolve(cfg.vehicle, path.parent)
    try:
        vehicle = load_vehicle(vpath, cfg.vehicle_overrides)
    except ConfigError as exc:
        if not cfg.vehicle_overrides:
            raise
        raise ConfigError(f"{exc.file} (with vehicle_overrides from {path})", exc.key, exc.value,
                          exc.allowed) from None
    return Scenario(path=path, config=cfg, vehicle=vehicle)


def load_scenario_or_vehicle(name_or_path: str | Path) -> tuple[Scenario | None, VehicleConfig]:
    """A file that is either a scenario or a vehicle: (scenario or None, vehicle).

    A file whose only table is ``[vehicle]`` is a vehicle file; anything else loads (and is
    validated) as a scenario.
    """
    path = resolve(name_or_path)
    if set(_read_toml(path)) == {"vehicle"}:
        return None, load_vehicle(path)
    sc = load_scenario(path)
    return sc, sc.vehicle
