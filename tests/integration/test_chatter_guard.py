"""The chatter guard on a vehicle the law was not stated for: a law 30x too fast on the 30 g micro.

A law whose adaptation is 30 times too fast for the tick (the test-bed's absolute gains on a
vehicle of 1/27 its inertia were 27x too fast, which is what chattered on another simulator)
trips the guard within 0.2 s of engaging (the vehicle's sensor noise is what sets it going);
the augmenter latches the fault and fades u_a out at its rate limit, so no step above 1 % of
the torque limit per tick reaches the motors, and the fault line names what to lower. The
shipped laws, on the same vehicle, never trip it.

What the guard cannot do: a law that starts to chatter only after its engage ramp has ended
(noise-free sensors, then a manoeuvre) passes up to a window (50 ticks) of chatter before the
guard trips; mavaug/chatter.py says so.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mavaug import engine
from mavaug import family
from mavaug.chatter import ChatterGuard, ChatterSettings
from mavaug.config import law_for

pytestmark = pytest.mark.integration

TOO_FAST = 30.0


def _too_fast(kind: str):
    """The shipped law of ``kind`` with every adaptation bandwidth TOO_FAST times its own."""
    lf = law_for(kind)
    table = "adaptation_x_tick" if kind == "l1" else "adaptation_x_act"
    fast = {k: v * TOO_FAST for k, v in dataclasses.asdict(getattr(lf.law, table)).items()}
    law = dataclasses.replace(lf.law, **{table: dataclasses.replace(getattr(lf.law, table),
                                                                     **fast)})
    return dataclasses.replace(lf, law=law)


#: the micro's gyro and attitude noise, rad/s and rad (a MEMS gyro's, about 0.3 deg/s RMS)
GYRO_NOISE_RAD_S = 0.005
ATTITUDE_NOISE_RAD = 0.001


def _fly(law_file, vehicle_name="micro-30g", duration_s=1.0):
    """Fly the micro hovering for ``duration_s`` with ``law_file``, engaged from the first tick,
    with its sensor noise; per tick: the time, u_a (N m) and whether a fault is latched."""
    path = family.vehicle_path(vehicle_name)
    v = family.family_vehicle(path, "pid")
    v = dataclasses.replace(v, sensors=dataclasses.replace(
        v.sensors, gyro_noise_rad_s=GYRO_NOISE_RAD_S, attitude_noise_rad=ATTITUDE_NOISE_RAD))
    sc = family.family_scenario(path, v, "none")
    plant, aug = engine.setup(sc, law_file, vehicle=v)
    n = int(round(duration_s / plant.dt_s))
    t = np.empty(n)
    ua = np.empty((n, 3))
    latched = np.zeros(n, bool)
    for k in range(n):
        tel = plant.sense()
        t[k] = tel.time_s
        u = aug.step(tel.time_s, tel.omega_rad_s, tel.u_b_nm)
        ua[k] = u
        latched[k] = aug.fault_latched
        plant.advance(u)
    return t, ua, latched, aug


@pytest.mark.parametrize("kind", ["l1", "mrac"])
def test_a_law_30x_too_fast_on_the_micro_trips_the_guard_within_0_2_s(kind):
    t, ua, latched, aug = _fly(_too_fast(kind))
    assert latched.any(), "the guard never tripped"
    trip_s = t[np.argmax(latched)] - t[0]
    assert trip_s <= 0.2, f"tripped {trip_s:.3f} s after engaging"
    assert aug.fault_reason.startswith("chatter guard: u_a on ")
    assert "lower law.adaptation_x_" in aug.fault_reason
    # what reaches the motors moves at most 1 % of the torque limit per tick (the engage ramp,
    # then the fault fade), and ends at 0
    step = np.abs(np.diff(np.vstack([np.zeros(3), ua]), axis=0))
    limit = np.asarray(aug.torque_limit_nm)
    assert np.all(step <= 0.01 * limit * (1.0 + 1e-9)), step.max(axis=0) / limit
    assert np.all(ua[-1] == 0.0)


@pytest.mark.parametrize("kind", ["l1", "mrac"])
def test_the_shipped_laws_never_trip_the_guard_on_the_micro(kind):
    _, ua, latched, aug = _fly(law_for(kind), duration_s=1.5)
    assert not latched.any(), aug.fault_reason


def test_alternation_trips_and_a_quiet_or_one_sided_output_does_not():
    """The guard alone: u alternating at 30 % of the limit trips the chatter test within one
    window plus a check; white-noise-free slow motion, a constant and a one-sided saturation
    (a large fault the law answers with its full authority) never trip."""
    lim = (1.0, 1.0, 1.0)
    g = ChatterGuard(ChatterSettings(), lim, "x")
    why = None
    for k in range(200):
        why = g.push((0.3 * (-1) ** k, 0.0, 0.0))
        if why:
            break
    assert why and "alternates tick to tick" in why and k < 60
    for u in (lambda k: (0.5 * np.sin(0.05 * k), 0.0, 0.0), lambda k: (0.2, -0.1, 0.0),
              lambda k: (1.0, 0.0, 0.0)):
        g = ChatterGuard(ChatterSettings(), lim, "x")
        assert not any(g.push(u(k)) for k in range(1000))


def test_a_swing_between_the_limits_trips():
    """A bang-bang limit cycle slower than the tick (20 ticks on each side: positive lag-1
    autocorrelation) trips the swing test."""
    g = ChatterGuard(ChatterSettings(), (1.0, 1.0, 1.0), "x")
    hits = [g.push((0.0, 1.0 if (k // 20) % 2 else -1.0, 0.0)) for k in range(400)]
    why = next(h for h in hits if h)
    assert "u_a on pitch swings between its limits" in why
