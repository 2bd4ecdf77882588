"""A toy law, u_a = -K_D omega (a rate damper), for the tests that register a law of their own
and fly it through ``mavaug simulate`` and ``mavaug connect`` (docs/LAWS.md). Registering it is
the test's business: this module only defines it.
"""

from __future__ import annotations

from mavaug.laws import LawInput, LawOutput, Vec3

#: damping gain, N m s/rad
K_D = 0.2


class DamperLaw:
    """u_a = -K_D omega on every axis; its one estimate is the last rate it saw (rad/s)."""

    kind = "damper"

    @classmethod
    def from_config(cls, law_config, vehicle) -> DamperLaw:
        return cls()

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._omega: Vec3 = (0.0, 0.0, 0.0)

    def step(self, inp: LawInput, dt_s: float) -> LawOutput:
        w = self._omega = inp.omega_rad_s
        return LawOutput(u_a_nm=(-K_D * w[0], -K_D * w[1], -K_D * w[2]))

    def estimates(self) -> dict[str, Vec3]:
        return {"omega_seen": self._omega}

    def state_ok(self, limit: float) -> bool:
        return all(-limit <= x <= limit for x in self._omega)
