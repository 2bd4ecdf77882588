"""Scenario signals: the attitude reference and the event timeline.

Reference (``ReferenceConfig``), on one axis, radians, zero on the other axes:

- ``zero``:  0.
- ``step``:  A for t >= t_s, else 0.
- ``pulse``: A on [t_s + n P, t_s + n P + D P) for n = 0, 1, ..., else 0 (also 0 before t_s).

Events (``EventConfig``) fire once each, in time order, at the first physics step j whose time
j dt_phys reaches the event time (within 1e-9 of a step).

| symbol | name here     | meaning                 | unit |
|--------|---------------|-------------------------|------|
| A      | amplitude_deg | reference amplitude     | deg  |
| t_s    | start_s       | reference start         | s    |
| P      | period_s      | pulse period            | s    |
| D      | duty          | pulse duty cycle        | -    |
"""

from __future__ import annotations

import math

from mavaug.config import EventConfig, ReferenceConfig

AXIS_INDEX = {"roll": 0, "pitch": 1, "yaw": 2}


class Reference:
    """The attitude reference of a scenario.

    Parameters
    ----------
    cfg : ReferenceConfig or None
        The reference; None is ``zero``.
    """

    def __init__(self, cfg: ReferenceConfig | None):
        self.cfg = cfg or ReferenceConfig()
        self.axis = AXIS_INDEX[self.cfg.axis]
        self.kind = self.cfg.kind
        self.amplitude_rad = math.radians(self.cfg.amplitude_deg)
        self.start_s = self.cfg.start_s
        self.period_s = self.cfg.period_s
        self.on_s = self.cfg.duty * self.cfg.period_s
        self._zero = (0.0, 0.0, 0.0)
        e = [0.0, 0.0, 0.0]
        e[self.axis] = self.amplitude_rad
        self._on = tuple(e)

    def value_rad(self, t_s: float) -> float:
        """The reference on its axis at time ``t_s``, rad.

        Parameters
        ----------
        t_s : float
            Vehicle time, s.

        Returns
        -------
        float
            The reference angle, rad (0 before the start and in a pulse's off part).
        """
        if self.kind == "zero" or t_s < self.start_s:
            return 0.0
        if self.kind == "step":
            return self.amplitude_rad
        phase = math.fmod(t_s - self.start_s, self.period_s)
        return self.amplitude_rad if phase < self.on_s else 0.0

    def euler_rad(self, t_s: float) -> tuple[float, float, float]:
        """The reference attitude (roll, pitch, yaw) at time ``t_s``, rad.

        Parameters
        ----------
        t_s : float
            Vehicle time, s.

        Returns
        -------
        tuple of 3 float
            (roll, pitch, yaw), rad.
        """
        return self._on if self.value_rad(t_s) != 0.0 else self._zero


class EventTimeline:
    """Scenario events sorted by time, each fired once at its physics step.

    Parameters
    ----------
    events : sequence of EventConfig
        The events (any order; stable for equal times).
    physics_dt_s : float
        Physics step.
    """

    def __init__(self, events, physics_dt_s: float):
        evs = sorted(events, key=lambda e: e.t_s)
        self.events: list[EventConfig] = list(evs)
        self.steps = [int(math.ceil(e.t_s / physics_dt_s - 1e-9)) for e in evs]
        self.fired: list[tuple[int, EventConfig]] = []
        self._next = 0

    @property
    def next_step(self) -> int:
        """Physics step of the next pending event (a very large number if none)."""
        return self.steps[self._next] if self._next < len(self.steps) else 1 << 62

    def pop_due(self, physics_step: int) -> list[EventConfig]:
        """Events due at or before ``physics_step`` not fired yet; marks them fired.

        Parameters
        ----------
        physics_step : int
            The physics step now, counted from t = 0.

        Returns
        -------
        list of EventConfig
            The events in time order (empty when none is due).
        """
        out = []
        while self._next < len(self.steps) and self.steps[self._next] <= physics_step:
            ev = self.events[self._next]
            self.fired.append((physics_step, ev))
            out.append(ev)
            self._next += 1
        return out
