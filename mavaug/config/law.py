"""The law schema (``configs/l1.toml``, ``configs/mrac.toml`` ...): the law and its augmenter.

A law file holds a ``[law]`` table (:class:`LawConfig`: the kind, the predictor and filter gains,
the projection bounds, the nominal actuator model) and an ``[augmenter]`` table
(:class:`AugmenterConfig`: the safety wrapper's limits). Units are in the key names; three-element
lists are roll, pitch, yaw.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from pathlib import Path

from mavaug.config.loader import (
    CONFIG_DIR,
    ConfigError,
    Vec3,
    _bounds,
    _build,
    _f,
    _k,
    _read_toml,
    resolve,
)
from mavaug.laws.registry import DEFAULT_LAW, OFF_LAW
from mavaug.laws.registry import names as law_names

if typing.TYPE_CHECKING:
    from mavaug.config.scenario import Scenario

# Sane ranges of the law's numbers, far beyond every value in use (configs/l1.toml: Gamma up
# to 2e5, K = 20, L = -50; l1-experiment.toml: Gamma = 1e5, K = 0.7, L = -125; mrac.toml:
# L = -150; the K sweep goes to 80), so that a typo of a few orders of magnitude (Gamma = 1e300)
# is refused at load instead of overflowing the adaptation.
#: adaptation gains Gamma_1..Gamma_5
GAMMA_MAX = 1.0e7
#: |estimate bound| (alpha1 N m s/rad, alpha2, alpha3 kg m^2, lambda, sigma N m)
BOUND_MAX = 1.0e3
#: L1 filter gain K, 1/s; |predictor gain L|, 1/s
K_MAX_1_S = 1.0e4
L_MAX_1_S = 1.0e4
#: nominal inertia, kg m^2, and |damping|, N m s/rad, of the predictor
INERTIA_MAX_KG_M2 = 1.0e3
DAMPING_MAX_NM_S_RAD = 1.0e3
#: |u_a| limit per axis, N m (the wire's torque limits are at most 1000 N m)
UA_LIMIT_MAX_NM = 1.0e3


@dataclass(frozen=True)
class BoundsConfig:
    """Projection bounds [lo, hi] of each estimate, shared by the three axes."""

    alpha1_nm_s_rad: tuple[float, float] = _f((-0.5, 0.5), lo=-BOUND_MAX, hi=BOUND_MAX)
    alpha2: tuple[float, float] = _f((-0.5, 0.5), lo=-BOUND_MAX, hi=BOUND_MAX)
    #: alpha3 bounds are relative to its nominal value -H0 (Eq. 14), kg m^2
    alpha3_kg_m2: tuple[float, float] = _f((-0.1, 0.1), lo=-BOUND_MAX, hi=BOUND_MAX)
    #: the lower end must be positive too (checked in validate, with its own message)
    lam: tuple[float, float] = _f((0.1, 2.0), lo=-BOUND_MAX, hi=BOUND_MAX)
    sigma_nm: tuple[float, float] = _f((-3.0, 3.0), lo=-BOUND_MAX, hi=BOUND_MAX)

    def validate(self, file, prefix):
        for f in dataclasses.fields(self):
            _bounds(file, _k(prefix, f.name), getattr(self, f.name))
        if self.lam[0] <= 0.0:
            raise ConfigError(file, _k(prefix, "lam"), list(self.lam),
                              "lambda must stay positive: lower bound > 0")


@dataclass(frozen=True)
class GammaConfig:
    """Adaptation gains Gamma_1..Gamma_5 (Eqs. 33-37)."""

    alpha1: float = _f(2000.0, lo=0.0, hi=GAMMA_MAX)
    alpha2: float = _f(2000.0, lo=0.0, hi=GAMMA_MAX)
    alpha3: float = _f(0.0, lo=0.0, hi=GAMMA_MAX)
    lam: float = _f(2000.0, lo=0.0, hi=GAMMA_MAX)
    sigma: float = _f(20000.0, lo=0.0, hi=GAMMA_MAX)


@dataclass(frozen=True)
class LawConfig:
    """An adaptive law: kind, predictor gain L, filter gain K, projection, actuator model G(s)."""

    #: the law's name in the law registry (mavaug/laws/registry.py)
    kind: str = _f(DEFAULT_LAW, choices=law_names)
    #: L1 filter gain K in C(s) = K F D / (1 + K F D), D = 1/s (Eqs. 19-20, 32), 1/s
    k_filter_1_s: float = _f(40.0, lo=0.0, lo_open=True, hi=K_MAX_1_S)
    #: predictor gain L = diag(l), Hurwitz: negative, 1/s (Eq. 29)
    l_gain_1_s: float = _f(-50.0, lo=-L_MAX_1_S, hi=0.0, hi_open=True)
    #: projection epsilon (where the projection starts)
    eps: float = _f(0.9, lo=0.0, lo_open=True, hi=1.0e3)
    #: nominal actuator model G(s) (Eq. 21): first-order lag, s
    actuator_lag_s: float = _f(0.015, lo=0.0, hi=1.0)
    #: nominal actuator model G(s): pure delay, s (the zero-order hold is implicit in the
    #: discrete step)
    actuator_delay_s: float = _f(0.002, lo=0.0, hi=0.05)
    #: nominal inertia I0 and damping A0 used by the predictor; empty = take the vehicle's
    inertia_kg_m2: tuple[float, ...] = _f((), lo=0.0, lo_open=True, hi=INERTIA_MAX_KG_M2)
    damping_nm_s_rad: tuple[float, ...] = _f((), lo=-DAMPING_MAX_NM_S_RAD, hi=0.0)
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
    u_a_limit_nm: Vec3 = _f((1.5, 2.0, 0.3), lo=0.0, hi=UA_LIMIT_MAX_NM)
    #: engage/disengage ramp duration, s
    ramp_s: float = _f(0.5, lo=0.0, hi=60.0)
    #: maximum change of u_a per second as a fraction of the vehicle torque limit
    #: (1 %/step at 500 Hz = 5/s)
    rate_limit_frac_per_s: float = _f(5.0, lo=0.0, lo_open=True, hi=1.0e4)
    dt_min_s: float = _f(1.0e-4, lo=0.0, lo_open=True, hi=1.0)
    dt_max_s: float = _f(0.02, lo=0.0, lo_open=True, hi=1.0)
    #: telemetry older than this freezes adaptation and ramps u_a to zero, s (2.5 periods at
    #: 500 Hz: detected within 3)
    stale_s: float = _f(0.005, lo=0.0, lo_open=True, hi=60.0)
    #: an estimate-state magnitude above this is treated as an exploding law
    explode_limit: float = _f(1.0e6, lo=0.0, lo_open=True, hi=1.0e12)

    def validate(self, file, prefix):
        if not self.dt_min_s < self.dt_max_s:
            raise ConfigError(file, _k(prefix, "dt_max_s"), self.dt_max_s,
                              f"must be above dt_min_s = {self.dt_min_s}")


@dataclass(frozen=True)
class LawFile:
    law: LawConfig = field(default_factory=LawConfig)
    augmenter: AugmenterConfig = field(default_factory=AugmenterConfig)


def load_law(path: str | Path) -> LawFile:
    path = resolve(path)
    raw = _read_toml(path)
    return _build(str(path), "", raw, LawFile)


def law_for(kind: str, scenario: Scenario | None = None) -> LawFile:
    """The law file for ``kind`` (a registered law name), taking the scenario's per-law choice.

    The file is the scenario's choice for ``kind`` (``l1_law``, ``mrac_law``), else
    ``configs/<kind>.toml``; a law with neither (the off law, or a registered law without a file
    of its own) gets the settings of ``configs/l1.toml`` with its kind switched to ``kind``, so
    the augmenter keeps its limits.

    Parameters
    ----------
    kind : str
        A name in the law registry (:func:`mavaug.laws.law_names`).
    scenario : Scenario, optional
        The scenario whose law files are looked up first (relative to the scenario file).

    Raises
    ------
    ConfigError
        ``kind`` is not registered, or the file does not load.
    """
    known = law_names()
    if kind not in known:
        raise ConfigError("<law>", "kind", kind, "one of " + ", ".join(repr(n) for n in known))
    if scenario is not None:
        name = scenario.config.law_files().get(kind)
        if name is not None:
            return load_law(resolve(name, scenario.path.parent))
    own = CONFIG_DIR / f"{kind}.toml"
    if own.is_file():
        return load_law(own)
    return as_kind(load_law(CONFIG_DIR / f"{DEFAULT_LAW}.toml"), kind)


def as_kind(law_file: LawFile, kind: str) -> LawFile:
    """The same settings with the law ``kind`` (the augmenter keeps its limits)."""
    return dataclasses.replace(law_file, law=dataclasses.replace(law_file.law, kind=kind))


def as_off(law_file: LawFile) -> LawFile:
    """The same settings with the law switched off (the augmenter keeps its limits)."""
    return as_kind(law_file, OFF_LAW)
