"""The "off" law: u_a = 0 always, no estimates. The baseline flies alone."""

from __future__ import annotations

from mavaug.laws.types import LawInput, LawOutput, Vec3

_ZERO = LawOutput(u_a_nm=(0.0, 0.0, 0.0))


class OffState:
    """Nothing to remember."""

    __slots__ = ()


class OffLaw:
    """A law that never augments."""

    kind = "off"

    def initial_state(self) -> OffState:
        return OffState()

    def step(self, s: OffState, inp: LawInput, dt_s: float) -> tuple[OffState, LawOutput]:
        return s, _ZERO

    def state_ok(self, s: OffState, limit: float) -> bool:
        return True

    def estimates(self, s: OffState) -> dict[str, Vec3]:
        return {}
