"""Typed inputs and outputs of every law's step (N m, rad/s; axes roll, pitch, yaw)."""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class LawInput:
    """One control step's measurement.

    Attributes
    ----------
    omega_rad_s : Vec3
        Measured body rate omega, rad/s.
    u_b_nm : Vec3
        The baseline's torque command u_b for this step, N m.
    u_a_applied_nm : Vec3
        The augmentation torque actually applied over the previous step, N m.
    """

    omega_rad_s: Vec3
    u_b_nm: Vec3
    u_a_applied_nm: Vec3 = (0.0, 0.0, 0.0)


@dataclass(slots=True)
class LawOutput:
    """The law's command u_a (N m), before the augmenter's limits and ramp.

    Not frozen: a frozen dataclass's __init__ costs a third more, on the 1 kHz path. The field
    is a tuple, so the value itself cannot be changed in place.
    """

    u_a_nm: Vec3
