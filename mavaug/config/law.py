"""The law file (``configs/l1.toml``, ``configs/mrac.toml`` ...): the law and its augmenter.

A law file holds a ``[law]`` table and an ``[augmenter]`` table. The ``[law]`` table belongs to
the law it names (``kind``): it is loaded into the settings dataclass the law registered
(:class:`mavaug.laws.L1Settings`, :class:`mavaug.laws.MracSettings`, or
:class:`mavaug.laws.LawSettings` for a law without settings of its own), each stated so that
it fits any vehicle (adaptation bandwidths, bounds as fractions of the nominal inertia and of the
torque limit: docs/LAWS.md). What is common to every law lives here: the file's layout, the
``[augmenter]`` table (:class:`AugmenterConfig`: the safety wrapper's limits) and the choice of
a law file. Units are in the key names; three-element lists are roll, pitch, yaw.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from pathlib import Path

from mavaug.chatter import ChatterSettings
from mavaug.config.loader import (
    CONFIG_DIR,
    ConfigError,
    Vec3,
    _build,
    _f,
    _k,
    _only,
    _read_toml,
    resolve,
)
from mavaug.laws.registry import DEFAULT_LAW, OFF_LAW, settings_class
from mavaug.laws.registry import names as law_names
from mavaug.laws.settings import K_MAX_1_S, L_MAX_1_S, LawSettings

__all__ = ["K_MAX_1_S", "L_MAX_1_S", "AugmenterConfig", "LawConfig", "LawFile", "as_kind",
           "as_off", "law_for", "load_law"]

if typing.TYPE_CHECKING:
    from mavaug.config.scenario import Scenario

#: the settings of any law (a subclass per law with settings of its own)
LawConfig = LawSettings

#: keys of earlier law files that are gone, and what replaced them
RENAMED = {
    "law.gamma": "absolute adaptation gains were replaced by bandwidths that fit any vehicle: "
                 "[law.adaptation_x_tick] (l1) or [law.adaptation_x_act] (mrac); docs/LAWS.md",
    "law.k_filter_1_s": "now k_filter_x_act = K (lag + delay + dt / 2), the filter's bandwidth "
                        "against the actuator's (l1; the MRAC has no C(s) filter)",
    "law.l_gain_1_s@mrac": "now l_gain_x_act = L (lag + delay + dt / 2), against the actuator",
    "law.bounds.alpha1_nm_s_rad": "now alpha1_1_s, a multiple of the nominal inertia "
                                  "(alpha1 / I0, 1/s; docs/LAWS.md)",
    "law.bounds.alpha3_kg_m2": "now alpha3_frac, a fraction of the nominal inertia about -H0",
    "law.bounds.sigma_nm": "now sigma_frac, a fraction of the torque limit",
    "augmenter.u_a_limit_nm": "now u_a_limit_frac, a fraction of the vehicle's torque limit",
}

#: |u_a| limit per axis as a fraction of the vehicle's torque limit
UA_LIMIT_MAX_FRAC = 1.0


def _renamed(file: str, raw: dict) -> None:
    """One line naming a key of an earlier law-file format and what replaced it."""
    law = raw.get("law") if isinstance(raw.get("law"), dict) else {}
    kind = law.get("kind", DEFAULT_LAW)
    found = {"law." + k: v for k, v in law.items()}
    found.update({f"law.{k}@{kind}": v for k, v in law.items()})
    if isinstance(law.get("bounds"), dict):
        found.update({"law.bounds." + k: v for k, v in law["bounds"].items()})
    if isinstance(raw.get("augmenter"), dict):
        found.update({"augmenter." + k: v for k, v in raw["augmenter"].items()})
    for key, hint in RENAMED.items():
        if key in found:
            raise ConfigError(file, key.split("@")[0], found[key], hint)


@dataclass(frozen=True)
class AugmenterConfig:
    """Safety wrapper around a law (mavaug/augmenter.py)."""

    #: |u_a| limit per axis, as a fraction of the vehicle's torque limit
    u_a_limit_frac: Vec3 = _f((1.0, 1.0, 1.0), lo=0.0, hi=UA_LIMIT_MAX_FRAC)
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
    #: the chatter guard (mavaug/chatter.py): on, and its thresholds
    chatter_guard: bool = _f(True)
    #: ticks over which the lag-1 autocorrelation of u_a is taken
    chatter_window_ticks: int = _f(50, lo=4, hi=100000)
    #: u_a chatters when that autocorrelation is below this (and it moves)
    chatter_autocorr_max: float = _f(-0.5, lo=-1.0, hi=0.0)
    #: ... and the RMS of its tick-to-tick change is at least this fraction of the limit
    chatter_min_step_frac: float = _f(0.02, lo=0.0, hi=1.0)
    #: ticks over which a swing between the +-limits is looked for
    chatter_swing_ticks: int = _f(80, lo=4, hi=100000)

    def chatter(self) -> ChatterSettings:
        """The chatter guard's thresholds.

        Returns
        -------
        ChatterSettings
            This table's ``chatter_*`` keys: the window (ticks), the autocorrelation bound, the
            step as a fraction of the limit, the swing window (ticks).
        """
        return ChatterSettings(window_ticks=self.chatter_window_ticks,
                               autocorr_max=self.chatter_autocorr_max,
                               min_step_frac=self.chatter_min_step_frac,
                               swing_ticks=self.chatter_swing_ticks)

    def validate(self, file, prefix):
        """Check what the keys' ranges cannot; the config loader calls this on the table.

        Here: dt_min_s below dt_max_s.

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
        if not self.dt_min_s < self.dt_max_s:
            raise ConfigError(file, _k(prefix, "dt_max_s"), self.dt_max_s,
                              f"must be above dt_min_s = {self.dt_min_s}")


@dataclass(frozen=True)
class LawFile:
    """A law file: the law's settings (``[law]``) and the augmenter's (``[augmenter]``)."""

    law: LawSettings = field(default_factory=lambda: settings_class(DEFAULT_LAW)())
    augmenter: AugmenterConfig = field(default_factory=AugmenterConfig)


def load_law(path: str | Path) -> LawFile:
    """Load a law file: ``[law]`` into the settings class of its ``kind``, ``[augmenter]``.

    Parameters
    ----------
    path : str or Path
        A law file, by path or by name in ``configs/`` (:func:`resolve`).

    Returns
    -------
    LawFile
        The law's settings (of its kind's settings class) and the augmenter's, every value
        checked.

    Raises
    ------
    ConfigError
        A key, value or table is not allowed (one line naming the file, the key, the value and
        what is allowed), or the key belongs to an earlier format (it names the new key).
    """
    path = resolve(path)
    file = str(path)
    raw = _read_toml(path)
    _only(path, raw, "law", "augmenter")
    _renamed(file, raw)
    law_raw = raw.get("law", {})
    if not isinstance(law_raw, dict):
        raise ConfigError(file, "law", law_raw, "expected a [law] table")
    kind = law_raw.get("kind", DEFAULT_LAW)
    known = law_names()
    if kind not in known:
        raise ConfigError(file, "law.kind", kind, "one of " + ", ".join(repr(n) for n in known))
    law = _build(file, "law", law_raw, settings_class(kind))
    augmenter = _build(file, "augmenter", raw.get("augmenter", {}), AugmenterConfig)
    return LawFile(law=law, augmenter=augmenter)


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

    Returns
    -------
    LawFile
        The law's settings (``[law]``, of ``kind``'s settings class) and the augmenter's.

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
    """The same settings with the law ``kind`` (the augmenter keeps its limits).

    When ``kind``'s settings class does not hold the file's settings, the settings the two have
    in common (the nominal model's overrides, L, eps ...) carry over and the rest take their
    defaults.

    Parameters
    ----------
    law_file : LawFile
        The law and augmenter settings.
    kind : str
        A registered law name.

    Returns
    -------
    LawFile
        The same augmenter settings, the law of ``kind``.

    Raises
    ------
    ValueError
        ``kind`` is not registered (:func:`mavaug.laws.settings_class`).
    """
    cls = settings_class(kind)
    law = law_file.law
    if isinstance(law, cls):
        return dataclasses.replace(law_file, law=dataclasses.replace(law, kind=kind))
    common = {f.name: getattr(law, f.name) for f in dataclasses.fields(cls)
              if f.init and hasattr(law, f.name) and f.name != "kind"}
    return dataclasses.replace(law_file, law=cls(kind=kind, **common))


def as_off(law_file: LawFile) -> LawFile:
    """The same settings with the law switched off (the augmenter keeps its limits).

    Parameters
    ----------
    law_file : LawFile
        The law and augmenter settings.

    Returns
    -------
    LawFile
        The same file with the off law (its settings carried over as :func:`as_kind` does).
    """
    return as_kind(law_file, OFF_LAW)
