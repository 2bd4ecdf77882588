"""Reference signals and the event timeline."""

import math

import pytest

from mavaug.config import EventConfig, ReferenceConfig
from sitl_plant.faults import apply_event, no_faults
from sitl_plant.scenario import EventTimeline, Reference

pytestmark = pytest.mark.unit


def test_pulse_wave_is_amplitude_for_duty_of_each_period():
    r = Reference(ReferenceConfig(kind="pulse", axis="pitch", amplitude_deg=30.0, start_s=1.0,
                                  period_s=4.0, duty=0.25))
    a = math.radians(30.0)
    assert [r.value_rad(t) for t in (0.5, 1.0, 1.9, 2.0, 4.9, 5.0, 5.99, 6.0)] == \
        pytest.approx([0.0, a, a, 0.0, 0.0, a, a, 0.0])
    assert r.euler_rad(1.5) == pytest.approx((0.0, a, 0.0))


def test_step_and_zero_references():
    s = Reference(ReferenceConfig(kind="step", axis="roll", amplitude_deg=-10.0, start_s=2.0))
    assert s.euler_rad(1.99) == (0.0, 0.0, 0.0)
    assert s.euler_rad(2.0) == pytest.approx((math.radians(-10.0), 0.0, 0.0))
    assert Reference(None).euler_rad(5.0) == (0.0, 0.0, 0.0)


def test_timeline_fires_each_event_once_in_time_order():
    evs = [EventConfig(t_s=0.02, kind="clear"), EventConfig(t_s=0.0105, kind="thrust_loss",
                                                           motor=2, d_pct=-12.0)]
    tl = EventTimeline(evs, 0.0005)
    assert tl.steps == [21, 40]
    assert tl.pop_due(20) == []
    assert [e.kind for e in tl.pop_due(21)] == ["thrust_loss"]
    assert tl.pop_due(21) == []
    assert [e.kind for e in tl.pop_due(1000)] == ["clear"]
    assert tl.pop_due(2000) == []


def test_events_compose_faults():
    f = apply_event(no_faults(), EventConfig(kind="thrust_loss", motor=2, d_pct=-12.0))
    f = apply_event(f, EventConfig(kind="load", arm=3, mass_kg=0.5))
    assert f.d_pct == (0.0, -12.0, 0.0, 0.0) and f.load_kg == (0.0, 0.0, 0.5, 0.0)
    assert apply_event(f, EventConfig(kind="clear")) == no_faults()
