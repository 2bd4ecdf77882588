"""The law protocol: what the augmenter needs from every law, and what a law needs to provide.

A law is an object that owns its state. Construct it (or call :meth:`Law.reset`) and it is in
its safe state; :meth:`Law.step` advances that state by one control step and returns the
command; nothing else changes it. The switching (engage, disengage, ramps, stale input, the
fault latch) belongs to :class:`mavaug.augmenter.Augmenter`, not to the law.

==============  ==========================================================  ======
symbol          meaning                                                     unit
==============  ==========================================================  ======
omega           measured body rate (``LawInput.omega_rad_s``)               rad/s
u_b             the baseline's torque command (``LawInput.u_b_nm``)         N m
u_a             the law's augmentation torque (``LawOutput.u_a_nm``)        N m
dt              the real time since the previous step                       s
==============  ==========================================================  ======

A law is built by a factory ``factory(law_config, vehicle) -> Law`` (:data:`LawFactory`), which
:func:`mavaug.laws.registry.register` files under the law's name; ``law_config`` is the
``LawConfig`` of the law file and ``vehicle`` the ``VehicleConfig`` (duck-typed here: the law
core imports nothing from the rest of mavaug). :class:`mavaug.laws.off.OffLaw` is the template.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

from mavaug.laws.types import LawInput, LawOutput, Vec3


@runtime_checkable
class Law(Protocol):
    """An adaptive law that owns its state (see the module docstring)."""

    @property
    def kind(self) -> str:
        """The name the law is registered under (``l1``, ``mrac``, ``off`` ...)."""
        ...

    def reset(self) -> None:
        """Go back to the safe state: estimates at their initial values, u_a = 0."""
        ...

    def step(self, inp: LawInput, dt_s: float) -> LawOutput:
        """Advance one control step of ``dt_s`` (s) with the measurement ``inp``.

        ``inp.u_a_applied_nm`` is the u_a (N m) actually applied over the previous step. The
        returned u_a (N m) is finite for every finite input; the augmenter limits it.

        Parameters
        ----------
        inp : LawInput
            omega (rad/s), u_b (N m) and the u_a applied over the previous step (N m).
        dt_s : float
            The real time since the previous step, s.

        Returns
        -------
        LawOutput
            The augmentation torque u_a (roll, pitch, yaw), N m.
        """
        ...

    def estimates(self) -> dict[str, Vec3]:
        """The current estimates, name -> one value per axis (empty for a law without any).

        Returns
        -------
        dict of str to Vec3
            Each estimate's (roll, pitch, yaw) values, in the units of the law's module
            docstring.
        """
        ...

    def state_ok(self, limit: float) -> bool:
        """False when the state is non-finite or above ``limit`` in magnitude (the augmenter
        then resets the law and latches a fault).

        Parameters
        ----------
        limit : float
            The largest magnitude a state value may have (the augmenter's ``explode_limit``).

        Returns
        -------
        bool
            True when every state value is finite and within ``limit``.
        """
        ...


#: ``factory(law_config, vehicle) -> Law``: how the registry builds a law from its config
LawFactory = Callable[[Any, Any], Law]
