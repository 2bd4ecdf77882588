"""The vehicle schema (``configs/vehicle.toml``): plant physics, motors, baseline, sensors.

:class:`VehicleConfig` holds everything the SITL plant and its baseline controller need
(Eqs. 1-6, 38-43 of the paper). Units are in the key names (``_s``, ``_nm``, ``_kg_m2``,
``_rad_s`` ...); three-element lists are roll, pitch, yaw (body x, y, z).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mavaug.config.loader import (
    ConfigError,
    Vec3,
    _build,
    _f,
    _k,
    _merge,
    _only,
    _read_toml,
    resolve,
)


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
        """Check what the keys' ranges cannot; the config loader calls this on the table.

        Here: throttle_min_pct below throttle_max_pct.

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
        if not self.throttle_min_pct < self.throttle_max_pct:
            raise ConfigError(file, _k(prefix, "throttle_max_pct"), self.throttle_max_pct,
                              f"must be above throttle_min_pct = {self.throttle_min_pct}")


#: the baseline structures (sitl_plant/baseline.py, sitl_plant/baseline_geometric.py)
BASELINE_KINDS = ("pid", "pd", "geometric")


@dataclass(frozen=True)
class BaselineConfig:
    """Onboard baseline, by ``kind``:

    - ``"pid"`` (the default): attitude P -> rate PID (D on measurement, anti-windup);
    - ``"pd"``: attitude P -> rate P + D, no integrator (``rate_i_nm_rad`` and
      ``integrator_limit_nm`` are not used);
    - ``"geometric"``: the SO(3) attitude controller ``tau = -k_R e_R - k_Omega Omega +
      Omega x J Omega`` with the vehicle's inertia J (``geometric_kr_nm_rad``,
      ``geometric_komega_nm_s_rad``; the cascade's keys are not used); 3-DOF only.

    sitl_plant/baseline_rules.py gives every kind's gains from the vehicle (docs/VEHICLES.md).
    """

    attitude_p_1_s: Vec3 = _f((3.0, 3.0, 2.0), lo=0.0)
    rate_p_nm_s_rad: Vec3 = _f((0.5, 0.5, 0.3), lo=0.0)
    rate_i_nm_rad: Vec3 = _f((0.1, 0.1, 0.05), lo=0.0)
    rate_d_nm_s2_rad: Vec3 = _f((0.0, 0.0, 0.0), lo=0.0)
    #: first-order filter on the D term, s
    d_filter_s: float = _f(0.005, lo=0.0, hi=1.0)
    #: anti-windup: clamp on the integrator contribution, N m
    integrator_limit_nm: Vec3 = _f((1.0, 1.0, 0.3), lo=0.0)
    rate_limit_rad_s: Vec3 = _f((4.0, 4.0, 2.0), lo=0.0, lo_open=True)
    #: the structure: "pid", "pd" or "geometric" (see the class docstring)
    kind: str = _f("pid", choices=BASELINE_KINDS)
    #: geometric: attitude gain k_R on e_R, N m/rad (the default: the default cascade's
    #: rate_p * attitude_p, the same rigid-body poles)
    geometric_kr_nm_rad: Vec3 = _f((1.5, 1.5, 0.6), lo=0.0)
    #: geometric: rate gain k_Omega on e_Omega = Omega, N m s/rad (default: the cascade's rate_p)
    geometric_komega_nm_s_rad: Vec3 = _f((0.5, 0.5, 0.3), lo=0.0)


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
        """Check what the keys' ranges cannot; the config loader calls this on the table.

        The geometric baseline in attitude mode only, physics_rate_hz a whole multiple of
        control_rate_hz.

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
        if self.baseline.kind == "geometric" and self.mode != "attitude":
            raise ConfigError(file, _k(prefix, "baseline.kind"), self.baseline.kind,
                              f"the geometric baseline needs mode = 'attitude' (mode is "
                              f"{self.mode!r}); allowed in pitch mode: 'pid', 'pd'")
        ratio = self.physics_rate_hz / self.control_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(file, _k(prefix, "physics_rate_hz"), self.physics_rate_hz,
                              f"must be an integer multiple of control_rate_hz = "
                              f"{self.control_rate_hz}")


def load_vehicle(path: str | Path, overrides: dict | None = None) -> VehicleConfig:
    """Load a vehicle file's ``[vehicle]`` table, with ``overrides`` merged over it.

    Parameters
    ----------
    path : str or Path
        A vehicle file, by path or by name in ``configs/`` (:func:`resolve`).
    overrides : dict, optional
        Keys that replace the file's (a scenario's ``vehicle_overrides``); nested tables
        (``motors``, ``baseline``, ``sensors``) merge key by key.

    Returns
    -------
    VehicleConfig
        The vehicle, every value checked (units in the key names).

    Raises
    ------
    ConfigError
        No such file, or a key, value or table that is not allowed (one line naming the file,
        the key, the value and what is allowed).
    """
    path = resolve(path)
    raw = _read_toml(path)
    _only(path, raw, "vehicle")
    base = raw.get("vehicle", {})
    if not isinstance(base, dict):
        raise ConfigError(str(path), "vehicle", base, "expected a [vehicle] table")
    data = _merge(base, overrides or {})
    return _build(str(path), "vehicle", data, VehicleConfig)
