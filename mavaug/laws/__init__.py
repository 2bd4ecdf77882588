"""Pure adaptive-law math: projection, the actuator model G(s), L1 (Eqs. 29-37), the paper's
direct observer-based MRAC (``mrac``), off.

No I/O, no clock, no logging, no pymavlink here (a test enforces it). A law owns its state:
``out = law.step(LawInput(...), dt_s)``, ``law.reset()`` is the explicit reset,
``law.estimates()`` and ``law.state_ok(limit)`` read it (the :class:`Law` protocol of
:mod:`mavaug.laws.base`). :func:`make_law` builds the law a ``LawConfig`` names, from the
registry (:mod:`mavaug.laws.registry`); :func:`register` adds one.
"""

from __future__ import annotations

from mavaug.laws.base import Law, LawFactory
from mavaug.laws.l1 import ESTIMATES, L1Law, L1Params, L1Settings, L1State, l1_params
from mavaug.laws.mrac_observer import (
    GAINS,
    MracObserverLaw,
    MracParams,
    MracSettings,
    mrac_params,
)
from mavaug.laws.off import OffLaw
from mavaug.laws.registry import (
    DEFAULT_LAW,
    OFF_LAW,
    make_law,
    register,
    settings_class,
    unregister,
)
from mavaug.laws.registry import names as law_names
from mavaug.laws.settings import LawSettings, NominalModel, SettingsError, nominal_model
from mavaug.laws.types import LawInput, LawOutput, Vec3

__all__ = ["DEFAULT_LAW", "ESTIMATES", "GAINS", "L1Law", "L1Params", "L1Settings", "L1State",
           "Law", "LawFactory", "LawInput", "LawOutput", "LawSettings", "MracObserverLaw",
           "MracParams", "MracSettings", "NominalModel", "OFF_LAW", "OffLaw", "SettingsError",
           "Vec3", "l1_params", "law_names", "make_law", "mrac_params", "nominal_model",
           "register", "settings_class", "unregister"]
