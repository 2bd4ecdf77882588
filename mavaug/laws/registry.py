"""The law registry: law name -> factory, in one place.

Everything that offers a choice of law reads it from here: the law file's ``[law] kind``
(checked when the file is loaded), the CLI's ``--law`` options, :func:`mavaug.config.law_for`,
the Monte Carlo and the Augmenter (through :func:`make_law`). Adding a law is one new file in
``mavaug/laws/`` and one :func:`register` line at the bottom of this module (docs/LAWS.md); a
program or a test may also register a law of its own at run time, before it is used.

A factory is called as ``factory(law_config, vehicle)`` with the law's settings (the ``[law]``
table of the law file, loaded into the settings class registered with it: see
:mod:`mavaug.laws.settings`) and the ``VehicleConfig``, and returns a
:class:`~mavaug.laws.base.Law`.
"""

from __future__ import annotations

import importlib

from mavaug.laws.base import Law, LawFactory
from mavaug.laws.l1 import L1Law
from mavaug.laws.mrac_observer import MracObserverLaw
from mavaug.laws.off import OffLaw
from mavaug.laws.settings import LawSettings

#: the law a command flies when none is named
DEFAULT_LAW = "l1"
#: the law that never augments: the baseline alone, the comparison for every adaptive law
OFF_LAW = "off"

_FACTORIES: dict[str, LawFactory] = {}
_SETTINGS: dict[str, type] = {}
_KERNELS: dict[str, str] = {}


def register(name: str, factory: LawFactory, settings: type = LawSettings,
             kernel: str | None = None) -> None:
    """File ``factory`` under ``name``, with the dataclass of its law file's ``[law]`` table.

    Parameters
    ----------
    name : str
        The law's name: what ``--law`` and ``[law] kind`` accept, and the law's ``kind``. A
        lowercase word (letters, digits, ``-``, ``_``), not yet registered.
    factory : callable
        ``factory(law_config, vehicle) -> Law``.
    settings : type
        The frozen dataclass the ``[law]`` table is loaded into: :class:`LawSettings` (kind and
        the nominal model's overrides) or a subclass holding the law's own settings.
    kernel : str, optional
        The dotted name of the module of the law's compiled step (the campaign's batch core),
        imported only when :func:`kernel` asks for it; None: the law has none.

    Raises
    ------
    ValueError
        The name is taken or not a lowercase word.
    TypeError
        ``factory`` is not callable, or ``settings`` is not a LawSettings class.
    """
    if not (isinstance(name, str) and name and name == name.lower() and name[0].isalpha()
            and all(c.isalnum() or c in "-_" for c in name)):
        raise ValueError(f"law name {name!r}: expected a lowercase word (letters, digits, - _)")
    if name in _FACTORIES:
        raise ValueError(f"law {name!r} is already registered")
    if not callable(factory):
        raise TypeError(f"law {name!r}: the factory {factory!r} is not callable")
    if not (isinstance(settings, type) and issubclass(settings, LawSettings)):
        raise TypeError(f"law {name!r}: settings {settings!r} is not a LawSettings class")
    _FACTORIES[name] = factory
    _SETTINGS[name] = settings
    if kernel is not None:
        _KERNELS[name] = kernel


def unregister(name: str) -> None:
    """Remove the law ``name`` (a law registered for a test or a session); KeyError if absent.

    Parameters
    ----------
    name : str
        A registered law name.

    Raises
    ------
    KeyError
        ``name`` is not registered.
    """
    del _FACTORIES[name]
    del _SETTINGS[name]
    _KERNELS.pop(name, None)


def kernel(name: str):
    """The compiled-step module registered with the law ``name``, imported now.

    Parameters
    ----------
    name : str
        A registered law name.

    Returns
    -------
    tuple
        (module, None), or (None, why) when there is none: one phrase naming the law and the
        reason (no kernel registered, or its module does not import, e.g. without numba).
    """
    mod = _KERNELS.get(name)
    if mod is None:
        return None, f"law {name!r} has no compiled kernel registered"
    try:
        return importlib.import_module(mod), None
    except ImportError as exc:
        return None, f"law {name!r}: its kernel {mod} does not import ({exc})"


def settings_class(name: str) -> type:
    """The settings dataclass of the law ``name`` (ValueError naming the registered laws).

    Parameters
    ----------
    name : str
        A registered law name.

    Returns
    -------
    type
        The frozen dataclass its ``[law]`` table is loaded into (:class:`LawSettings` or a
        subclass).

    Raises
    ------
    ValueError
        ``name`` is not registered (the message names the registered laws).
    """
    try:
        return _SETTINGS[name]
    except KeyError:
        raise _unknown(name) from None


def names() -> tuple[str, ...]:
    """The registered law names, in the order they were registered.

    Returns
    -------
    tuple of str
        The names ``--law`` and ``[law] kind`` accept.
    """
    return tuple(_FACTORIES)


def _unknown(name: str) -> ValueError:
    return ValueError(f"unknown law {name!r}; registered: "
                      + ", ".join(repr(n) for n in _FACTORIES))


def factory(name: str) -> LawFactory:
    """The factory registered under ``name`` (ValueError naming the registered laws if none).

    Parameters
    ----------
    name : str
        A registered law name.

    Returns
    -------
    LawFactory
        ``factory(law_config, vehicle) -> Law``.

    Raises
    ------
    ValueError
        ``name`` is not registered.
    """
    try:
        return _FACTORIES[name]
    except KeyError:
        raise _unknown(name) from None


def make_law(law_config, vehicle) -> Law:
    """The law named by ``law_config.kind``, built by its factory for ``vehicle``.

    Parameters
    ----------
    law_config : mavaug.config.LawConfig
        The ``[law]`` table of a law file.
    vehicle : mavaug.config.VehicleConfig
        The vehicle the law flies.

    Returns
    -------
    Law
        A new law in its safe state.
    """
    law = factory(law_config.kind)(law_config, vehicle)
    if not isinstance(law, Law):
        raise TypeError(f"law {law_config.kind!r}: the factory returned {law!r}, which lacks "
                        "kind, reset, step, estimates or state_ok")
    return law


# The built-in laws. A new law: its file in mavaug/laws/, and one line here.
register("l1", L1Law.from_config, L1Law.settings, kernel="mavaug.laws.l1_kernel")
register("mrac", MracObserverLaw.from_config, MracObserverLaw.settings,  # the paper's, direct
         kernel="mavaug.laws.mrac_kernel")
register("off", OffLaw.from_config, kernel="mavaug.laws.off_kernel")
