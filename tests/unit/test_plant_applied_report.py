"""The vehicle's report of what it applied (sitl_plant/session.py): each tick's
ACTUATOR_CONTROL_TARGET carries, in controls[4..6], the augmentation applied over the previous
tick, sat(u_b + u_a) - u_b over the torque limit, and in controls[7] whether the companion's u_a
flew (2) or the fallback did (3). Frames parsed with pymavlink, as any peer would."""

from __future__ import annotations

import pytest

from mavaug.config import load_scenario
from mavaug.mavlink import codec, mavlink2
from sitl_plant.session import EndpointConfig, PlantSession
from sitl_plant.sim import Plant

pytestmark = pytest.mark.unit


def _act(send) -> object:
    mav = mavlink2.MAVLink(None, *codec.GCS)
    (m,) = [m for m in mav.parse_buffer(b"".join(send[0].frames))
            if m.get_type() == "ACTUATOR_CONTROL_TARGET"]
    return m


def _u_a(t_us, u):
    return codec.SetActuatorTarget(*codec.COMPANION, t_us, *codec.PLANT, u), b""


def test_each_tick_reports_the_last_ticks_applied_u_a_or_that_it_was_dropped():
    s = PlantSession(Plant(load_scenario("paper-load").vehicle),
                     EndpointConfig(lockstep=True, ua_slew_frac_per_s=1e12))
    now = 10.0
    first = _act(s.begin_tick(now))
    assert first.controls[7] == codec.APPLIED_DROPPED and list(first.controls[4:7]) == [0, 0, 0]
    s.on_samples("companion", [_u_a(s.t_us, (0.0, 0.3, 0.0))], now)   # the companion goes live
    s.end_tick(now)
    rep = _act(s.begin_tick(now))
    assert rep.controls[7] == codec.APPLIED_COMPANION
    assert list(rep.controls[4:7]) == pytest.approx([0.0, 0.3, 0.0], abs=1e-6)
    # a u_a that saturates with u_b: what flew is the part inside the limit
    ub_norm = rep.controls[1]
    s.on_samples("companion", [_u_a(s.t_us, (0.0, 1.0, 0.0))], now)
    s.end_tick(now)
    rep = _act(s.begin_tick(now))
    assert rep.controls[7] == codec.APPLIED_COMPANION
    assert rep.controls[5] == pytest.approx(min(1.0, ub_norm + 1.0) - ub_norm, abs=1e-5)
    assert rep.controls[5] < 1.0 - 1e-3 or ub_norm <= 0.0
    # no echo for this tick: a lockstep miss, the fallback flies and the report says so
    s.end_tick(now)
    rep = _act(s.begin_tick(now))
    assert rep.controls[7] == codec.APPLIED_DROPPED
    assert s.stats.lockstep_misses == 1
