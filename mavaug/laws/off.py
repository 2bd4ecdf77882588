"""The "off" law: u_a = 0 always, no estimates. The baseline flies alone.

It is also the template for a new law (docs/LAWS.md): copy this file to
``mavaug/laws/<name>.py``, rename the class, set ``kind``, fill in the methods, and add one line
``register("<name>", <Name>Law.from_config)`` to :mod:`mavaug.laws.registry`. Every method of
the :class:`~mavaug.laws.base.Law` protocol is here, each with what it must guarantee.

A law file is pure math: it may import the standard library (math, dataclasses) and the other
modules of ``mavaug/laws/``, nothing else (no socket, clock, logging or pymavlink;
tests/unit/test_law_imports.py checks it).

==============  ==========================================================  ======
symbol          meaning                                                     unit
==============  ==========================================================  ======
u_a             augmentation torque, here always 0                          N m
==============  ==========================================================  ======
"""

from __future__ import annotations

from mavaug.laws.types import LawInput, LawOutput, Vec3

# One output object for every step: LawOutput holds a tuple, so nobody can change it in place.
_ZERO = LawOutput(u_a_nm=(0.0, 0.0, 0.0))


class OffLaw:
    """A law that never augments (the comparison for every adaptive law).

    Parameters
    ----------
    None. A law with parameters takes them here, already derived (gains in SI units), and
    :meth:`from_config` derives them from the law file and the vehicle.
    """

    #: the name in the registry, in ``--law`` and in the law file's ``[law] kind``
    kind = "off"

    @classmethod
    def from_config(cls, law_config, vehicle) -> OffLaw:
        """The factory the registry calls: build the law for ``vehicle``.

        Parameters
        ----------
        law_config : mavaug.config.LawConfig
            The ``[law]`` table of the law file (gains, bounds, the nominal actuator model).
        vehicle : mavaug.config.VehicleConfig
            The vehicle (inertia, damping, torque limits in N m, the control rate).

        Returns
        -------
        OffLaw
            The law in its safe state (it has no other).
        """
        return cls()

    def __init__(self) -> None:
        # a law is in its safe state as soon as it exists
        self.reset()

    def reset(self) -> None:
        """Back to the safe state (the augmenter calls this after a fault).

        A law with state builds all of it here, from scratch: estimates at their initial
        values, filters at rest, u_a = 0. The off law has nothing to remember.
        """

    def step(self, inp: LawInput, dt_s: float) -> LawOutput:
        """One control step: read ``inp`` (rad/s, N m), advance the state by ``dt_s`` (s).

        This is the 1 kHz path: plain floats, no allocation beyond the output, no I/O. The
        returned u_a must be finite for every finite input (clamp it, guard NaN); the augmenter
        applies the limits, the ramps and the rate limit.

        Parameters
        ----------
        inp : LawInput
            omega (rad/s), u_b (N m) and the u_a applied over the previous step (N m).
        dt_s : float
            The real time since the previous step, s.

        Returns
        -------
        LawOutput
            u_a (roll, pitch, yaw), N m: always 0 for the off law.
        """
        return _ZERO

    def state_ok(self, limit: float) -> bool:
        """True while the state is finite and at most ``limit`` in magnitude.

        Called after every step; False makes the augmenter reset the law and latch a fault.

        Parameters
        ----------
        limit : float
            The largest magnitude allowed (the augmenter's ``explode_limit``).

        Returns
        -------
        bool
            True while the state is fine; always True for the off law.
        """
        return True

    def estimates(self) -> dict[str, Vec3]:
        """The estimates to log and show, name -> (roll, pitch, yaw); the same names every
        call. The off law has none.

        Returns
        -------
        dict of str to Vec3
            Estimate name -> its (roll, pitch, yaw) values, in the unit of the law's module
            docstring; empty for the off law.
        """
        return {}
