"""A law's own settings: the ``[law]`` table of a law file, stated so that it fits any vehicle.

Each law declares a frozen dataclass of its settings beside its step (:class:`LawSettings`
holds what every law shares), and registers it with its factory
(:func:`mavaug.laws.registry.register`); the config loader builds it from the law file's
``[law]`` table with the ranges kept in each field (:func:`param`). The settings say nothing of
a particular vehicle: adaptation is a bandwidth, bounds are fractions of the nominal inertia and
of the torque limit. The law's factory converts them into gains in SI units for the vehicle it
flies, with the nominal model of :func:`nominal_model` (docs/LAWS.md, "Settings that fit any
vehicle").

==============  ==========================================================  ============
symbol          meaning                                                     unit
==============  ==========================================================  ============
I0              nominal inertia per axis (the vehicle's unless overridden)  kg m^2
K0              nominal input gain 1 / I0                                   1/(kg m^2)
A0              nominal damping per axis                                    N m s/rad
L               predictor (observer) gain, < 0                              1/s
a               K0 A0 + L, the predictor's pole                             1/s
u_max           the vehicle's torque limit per axis                         N m
dt              the nominal tick period (1 / control_rate_hz)               s
tau_act         lag + delay + dt / 2, the actuator's time scale             s
omega_j         the adaptation bandwidth of estimate j                      rad/s
x_ref           the regressor's reference size for estimate j               its unit
Gamma_j         the adaptation gain of estimate j                           per estimate
==============  ==========================================================  ============

An estimate theta with regressor x adapts as d theta/dt = -Gamma x e P B with P B = K0 / (2 |a|),
and the prediction error as d e/dt = a e + K0 x theta~ (Eq. 29 against the plant). Linearised,
the pair is  s^2 + |a| s + Gamma x^2 K0^2 / (2 |a|):  its natural frequency is the bandwidth

    omega_j^2 = Gamma_j x_ref^2 K0^2 / (2 |a|),   so   Gamma_j = 2 |a| omega_j^2 / (K0 x_ref)^2,

with x_ref = 1 for sigma (N m), 1 rad/s for alpha1 (a rate), 1 rad^2/s^2 for alpha3, and u_max
for alpha2 and lambda (a torque). A Gamma tuned on one vehicle thus scales with I0^2 / u_max^2
and with |a|: a bandwidth does not.

A law states each bandwidth against the time scale that bounds it: L1's adaptation, fast by
design (its C(s) filter sets the loop's bandwidth), against the tick (omega dt, ``_x_tick``);
what closes the loop through the motors (L1's filter K, the MRAC's adaptation and observer)
against the actuator (omega tau_act, ``_x_act``). The same file then fits a 30 g micro with
10 ms motors at 500 Hz and an 8 kg heavy lift with 80 ms motors at 400 Hz.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from mavaug.laws.types import Vec3


class SettingsError(ValueError):
    """A law setting that is out of place: ``key`` (relative to the ``[law]`` table), the value
    and what is allowed. The config loader turns it into a ConfigError naming the file."""

    def __init__(self, key: str, value, allowed: str):
        super().__init__(f"{key} = {value!r}: {allowed}")
        self.key, self.value, self.allowed = key, value, allowed

#: adaptation bandwidths allowed, rad/s (far beyond any tick rate a multirotor runs)
BANDWIDTH_MAX_RAD_S = 1.0e5
#: |estimate bound| in its normalised unit (fraction, 1/s, -)
BOUND_MAX = 1.0e3
#: L1 filter gain K and |predictor gain L|, 1/s
K_MAX_1_S = 1.0e4
L_MAX_1_S = 1.0e4
#: nominal inertia, kg m^2, and |damping|, N m s/rad, of an override
INERTIA_MAX_KG_M2 = 1.0e3
DAMPING_MAX_NM_S_RAD = 1.0e3


def param(default, lo=None, hi=None, lo_open=False, hi_open=False, choices=None, doc=""):
    """A settings field with its default and what is allowed: a number range [lo, hi] (open
    ends with ``lo_open`` / ``hi_open``), or ``choices`` (a tuple, or a function returning one
    when a file is loaded). The config loader checks every value against it.

    Parameters
    ----------
    default : object
        The value a file that leaves the key out gets (a list or dict is copied per instance).
    lo, hi : float, optional
        The allowed range's ends, in the field's unit (None: unbounded on that side).
    lo_open, hi_open : bool
        The end is excluded (lo < value rather than lo <= value).
    choices : tuple or callable, optional
        The allowed values, or a function returning them when a file is loaded.
    doc : str
        One line on the field, kept in its metadata.

    Returns
    -------
    dataclasses.Field
        The field, its metadata holding what is allowed.
    """
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "choices": choices,
            "doc": doc}
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


def bandwidth(default: float):
    """An adaptation bandwidth field, rad/s (0 = not adapted).

    Parameters
    ----------
    default : float
        The bandwidth a file that leaves the key out gets, rad/s.

    Returns
    -------
    dataclasses.Field
        The field, allowed in [0, BANDWIDTH_MAX_RAD_S].
    """
    return param(default, lo=0.0, hi=BANDWIDTH_MAX_RAD_S)


def bound(default: tuple[float, float]):
    """A normalised projection bound [lo, hi] field.

    Parameters
    ----------
    default : tuple of 2 float
        The bound a file that leaves the key out gets, normalised (-).

    Returns
    -------
    dataclasses.Field
        The field, each end allowed in [-BOUND_MAX, BOUND_MAX].
    """
    return param(default, lo=-BOUND_MAX, hi=BOUND_MAX)


def check_bounds(bounds) -> None:
    """Every [lo, hi] field of the dataclass ``bounds`` has lo < hi (SettingsError naming the
    field; the loader checks each nested table of a law's settings as it builds it).

    Parameters
    ----------
    bounds : dataclass instance
        A table of (lo, hi) fields.

    Raises
    ------
    SettingsError
        A field whose lo is not below its hi.
    """
    for f in dataclasses.fields(bounds):
        lo, hi = getattr(bounds, f.name)
        if not lo < hi:
            raise SettingsError(f.name, [lo, hi],
                                "lower bound must be below upper bound")


@dataclass(frozen=True)
class LawSettings:
    """What every law's ``[law]`` table holds: its kind and the nominal model's overrides.

    A law with settings of its own subclasses this (:class:`mavaug.laws.l1.L1Settings`); the
    off law and a law without settings use it as it is. Every override left out takes the
    vehicle's value (:func:`nominal_model`).
    """

    #: the law's name in the law registry (checked by the loader before this table is built)
    kind: str = param("l1")
    #: nominal actuator model G(s) (Eq. 21): first-order lag, s; unset = the vehicle's
    #: ``motors.lag_s``
    actuator_lag_s: float | None = param(None, lo=0.0, hi=1.0)
    #: nominal actuator model G(s): pure delay, s; unset = the vehicle's ``input_delay_s``
    actuator_delay_s: float | None = param(None, lo=0.0, hi=0.05)
    #: nominal inertia I0 and damping A0; empty = the vehicle's
    inertia_kg_m2: tuple[float, ...] = param((), lo=0.0, lo_open=True, hi=INERTIA_MAX_KG_M2)
    damping_nm_s_rad: tuple[float, ...] = param((), lo=-DAMPING_MAX_NM_S_RAD, hi=0.0)

    def check(self) -> None:
        """Checks across fields (the loader has checked each field's range); SettingsError."""
        for name in ("inertia_kg_m2", "damping_nm_s_rad"):
            v = getattr(self, name)
            if len(v) not in (0, 3):
                raise SettingsError(name, list(v),
                                    "expected an empty list (use the vehicle's) or 3 numbers")


@dataclass(frozen=True)
class NominalModel:
    """The model a law is built on: the vehicle's, with the law file's overrides applied.

    Attributes: ``inertia_kg_m2`` (I0), ``damping_nm_s_rad`` (A0), ``torque_limit_nm`` (u_max),
    per axis; ``lag_s`` and ``delay_s``, the nominal actuator model G(s); ``control_dt_s``, the
    nominal tick period.
    """

    inertia_kg_m2: Vec3
    damping_nm_s_rad: Vec3
    torque_limit_nm: Vec3
    lag_s: float
    delay_s: float
    control_dt_s: float

    @property
    def actuator_time_s(self) -> float:
        """tau_act = lag + delay + dt / 2: the actuator's time scale, the zero-order hold's half
        tick included (never 0). A law states the bandwidths it must keep below the actuator's
        as multiples of 1 / tau_act (the ``_x_act`` settings)."""
        return self.lag_s + self.delay_s + 0.5 * self.control_dt_s

    @property
    def k0(self) -> Vec3:
        """K0 = 1 / I0 per axis, 1/(kg m^2)."""
        return tuple(1.0 / i for i in self.inertia_kg_m2)

    def pole_1_s(self, l_gain_1_s: float) -> Vec3:
        """a = K0 A0 + L per axis, 1/s (negative).

        Parameters
        ----------
        l_gain_1_s : float
            The predictor's (observer's) gain L, 1/s (< 0).

        Returns
        -------
        Vec3
            a per axis (roll, pitch, yaw), 1/s.
        """
        return tuple(k * a + l_gain_1_s for k, a in zip(self.k0, self.damping_nm_s_rad))

    @property
    def h0_kg_m2(self) -> Vec3:
        """H0 = (Izz - Iyy, Ixx - Izz, Iyy - Ixx), the gyroscopic coefficients (Eq. 14)."""
        ixx, iyy, izz = self.inertia_kg_m2
        return (izz - iyy, ixx - izz, iyy - ixx)


def nominal_model(settings: LawSettings, vehicle) -> NominalModel:
    """The nominal model of ``settings`` for ``vehicle`` (a VehicleConfig, duck-typed).

    The inertia and damping are the vehicle's unless the law file gives them; the actuator model
    is the vehicle's motor lag (``motors.lag_s``) and input delay (``input_delay_s``) unless the
    law file gives ``actuator_lag_s`` / ``actuator_delay_s``.

    Parameters
    ----------
    settings : LawSettings
        The law file's ``[law]`` settings (the nominal model's overrides).
    vehicle : VehicleConfig
        The nominal vehicle (duck-typed): inertia, damping, torque limits, motor lag, input
        delay, control period.

    Returns
    -------
    NominalModel
        I0 (kg m^2), A0 (N m s/rad) and u_max (N m) per axis, the actuator lag and delay (s) and
        the tick period (s).
    """
    lag = settings.actuator_lag_s
    delay = settings.actuator_delay_s
    return NominalModel(
        inertia_kg_m2=tuple(settings.inertia_kg_m2 or vehicle.inertia_kg_m2),
        damping_nm_s_rad=tuple(settings.damping_nm_s_rad or vehicle.damping_nm_s_rad),
        torque_limit_nm=tuple(vehicle.torque_limit_nm),
        lag_s=float(vehicle.motors.lag_s if lag is None else lag),
        delay_s=float(vehicle.input_delay_s if delay is None else delay),
        control_dt_s=float(vehicle.control_dt_s))


def gamma_from_bandwidth(omega_rad_s: float, k0: float, a_1_s: float, x_ref: float) -> float:
    """Gamma = 2 |a| omega^2 / (K0 x_ref)^2 (module docstring); 0 for omega = 0.

    Parameters
    ----------
    omega_rad_s : float
        The adaptation bandwidth omega, rad/s.
    k0 : float
        K0 = 1 / I0, 1/(kg m^2).
    a_1_s : float
        The predictor's pole a = K0 A0 + L, 1/s.
    x_ref : float
        The regressor's reference size, in the regressor's unit.

    Returns
    -------
    float
        The adaptation gain Gamma.
    """
    return 2.0 * abs(a_1_s) * omega_rad_s * omega_rad_s / (k0 * x_ref) ** 2


def bandwidth_from_gamma(gamma: float, k0: float, a_1_s: float, x_ref: float) -> float:
    """The inverse of :func:`gamma_from_bandwidth`: omega = K0 x_ref sqrt(Gamma / (2 |a|)).

    Parameters
    ----------
    gamma : float
        The adaptation gain Gamma.
    k0 : float
        K0 = 1 / I0, 1/(kg m^2).
    a_1_s : float
        The predictor's pole a, 1/s.
    x_ref : float
        The regressor's reference size.

    Returns
    -------
    float
        The bandwidth omega, rad/s.
    """
    return k0 * x_ref * math.sqrt(gamma / (2.0 * abs(a_1_s)))


def per_axis(omega_rad_s: float, model: NominalModel, l_gain_1_s: float,
             x_ref: Vec3) -> Vec3:
    """Gamma per axis for one bandwidth, with the regressor reference ``x_ref`` per axis.

    Parameters
    ----------
    omega_rad_s : float
        The bandwidth, rad/s.
    model : NominalModel
        The nominal model (K0 and a per axis).
    l_gain_1_s : float
        The predictor's gain L, 1/s.
    x_ref : Vec3
        The regressor's reference per axis.

    Returns
    -------
    Vec3
        Gamma (roll, pitch, yaw).
    """
    return tuple(gamma_from_bandwidth(omega_rad_s, k, a, x)
                 for k, a, x in zip(model.k0, model.pole_1_s(l_gain_1_s), x_ref))


def on_bounds(init, bounds) -> tuple:
    """Each start value per estimate and axis, moved onto its bound when it lies outside it
    (``bounds``: (lo, hi) per estimate, each a value per axis).

    Parameters
    ----------
    init : sequence of Vec3
        Start values, one vector per estimate.
    bounds : sequence of (Vec3, Vec3)
        (lo, hi) per estimate.

    Returns
    -------
    tuple of Vec3
        The start values, each clamped into its bound.
    """
    return tuple(tuple(min(max(v, lo), hi) for v, lo, hi in zip(iv, bd[0], bd[1]))
                 for iv, bd in zip(init, bounds))


def scaled(pair: tuple[float, float], scale: Vec3,
           centre: Vec3 = (0.0, 0.0, 0.0)) -> tuple[Vec3, Vec3]:
    """A normalised bound [lo, hi] in SI units per axis: centre + scale * (lo, hi).

    Parameters
    ----------
    pair : tuple of 2 float
        The normalised (lo, hi), -.
    scale : Vec3
        The SI size per axis (I0, the torque limit, or 1).
    centre : Vec3
        The bound's centre per axis, SI (a nominal value, or 0).

    Returns
    -------
    lo, hi : Vec3
        The bound's ends per axis, SI units.
    """
    return (tuple(c + s * pair[0] for c, s in zip(centre, scale)),
            tuple(c + s * pair[1] for c, s in zip(centre, scale)))
