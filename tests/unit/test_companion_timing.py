"""The vehicle's clock from its tick stamps (mavaug/companion/timing.py) and what the companion
makes of the vehicle's rate and lockstep parameters at connect (mavaug/companion/vehicle_info.py):
the period is the median step of time_usec; the offset to local time is minimum-filtered, so
ticks that arrive 2 or 3 at a time, or jittered, in order, are not late; a vehicle that stops is
stale at most 2.5 + 5 periods after its last tick arrived; a SIM_RATE_HZ that disagrees with the
ticks, or a SIM_LOCKSTEP that is missing or implausible, is said in one line and not believed."""

from __future__ import annotations

import random
import struct

import pytest

from mavaug.companion.vehicle_info import lockstep_param_note, rate_param_note, vehicle_from_params
from mavaug.companion.timing import (BURST_CAP_PERIODS, MIN_STEPS, PROBE_SLACK_S,
                                     LockstepProbe, TickClock, median_period_us)
from mavaug.config import load_scenario

pytestmark = pytest.mark.unit

DT_US = 2000                     # 500 Hz
STALE_PERIODS = 2.5              # the augmenter's stale_s (5 ms) in 500 Hz periods
ADDR = ("127.0.0.1", 14580)


def _bunched(n, seed=1, t0_s=10.0):
    """(t_us, arrival s) of n ticks 2 ms apart, held and released together every 5 to 6 ms."""
    rng = random.Random(seed)
    out, release = [], t0_s + rng.uniform(0.005, 0.006)
    for k in range(1, n + 1):
        taken = t0_s + k * DT_US * 1e-6
        while release < taken:
            release += rng.uniform(0.005, 0.006)
        out.append((k * DT_US, release + 1e-4))
    return out


def _jittered(n, seed=2, t0_s=10.0):
    """(t_us, arrival s) of n ticks 2 ms apart, each 2 +- 2 ms late, in order."""
    rng = random.Random(seed)
    out, last = [], 0.0
    for k in range(1, n + 1):
        last = max(last, t0_s + k * DT_US * 1e-6 + 0.002 + rng.uniform(-0.002, 0.002))
        out.append((k * DT_US, last))
    return out


def _worst_age(clock, ticks):
    """Feed ``ticks``; the largest age of the newest stamp just before each next arrival, and the
    smallest allowance in force then (after the first 10)."""
    worst, allow = 0.0, float("inf")
    for i, (t_us, at) in enumerate(ticks):
        if i > 10:
            before = at - 1e-9
            worst = max(worst, clock.age_s(before))
            allow = min(allow, clock.allowance_s())
        clock.observe(t_us, at)
    return worst, allow


def test_the_period_is_the_median_step_of_time_usec_and_nominal_until_measured():
    c = TickClock(1e6 / 1200.0, STALE_PERIODS)       # told 1200 Hz (ArduPilot's SIM_RATE_HZ)
    for k in range(MIN_STEPS):                       # 15 steps: not measured yet
        c.observe(k * 2500, 1.0 + k * 0.0025)
    assert not c.measured and c.period_us == pytest.approx(1e6 / 1200.0)
    c.observe(MIN_STEPS * 2500, 1.0 + MIN_STEPS * 0.0025)
    assert c.measured and c.period_us == 2500.0
    for k in range(MIN_STEPS + 1, 200):              # a lost tick now and then: still 2500
        if k % 7:
            c.observe(k * 2500, 1.0 + k * 0.0025)
    assert c.period_us == 2500.0 and c.steps > 150


def test_ticks_on_time_have_no_burst_allowance_and_a_stop_is_stale_after_2_5_periods():
    c = TickClock(DT_US, STALE_PERIODS)
    for k in range(1, 300):
        c.observe(k * DT_US, 1.0 + k * 0.002)
    assert c.burst_s == pytest.approx(0.0, abs=1e-9)
    assert c.allowance_s() == pytest.approx(0.005)
    last_at = 1.0 + 299 * 0.002
    assert c.due_s() == pytest.approx(last_at + 0.005)
    assert c.age_s(last_at + 0.0049) < c.allowance_s() < c.age_s(last_at + 0.0051)


@pytest.mark.parametrize("ticks", [_bunched(3000), _jittered(3000)], ids=["bunched", "jittered"])
def test_bunched_or_jittered_ticks_never_age_past_the_allowance(ticks):
    c = TickClock(DT_US, STALE_PERIODS)
    worst, allow = _worst_age(c, ticks)
    # the newest stamp, before each next tick came, was younger than the allowance then
    assert worst < allow
    assert worst > 0.005                 # (they came late: a 5 ms arrival-gap rule goes stale)
    cap = BURST_CAP_PERIODS * DT_US * 1e-6
    assert 0.0 < c.burst_s <= cap and c.allowance_s() <= 0.005 + cap + 1e-12
    assert c.reanchors == 0 and c.period_us == DT_US


@pytest.mark.parametrize("ticks", [_bunched(600), _jittered(600)], ids=["bunched", "jittered"])
def test_a_bursty_vehicle_that_stops_is_stale_within_2_5_plus_5_periods_of_its_last_tick(ticks):
    c = TickClock(DT_US, STALE_PERIODS)
    for t_us, at in ticks:
        c.observe(t_us, at)
    last_at = ticks[-1][1]
    # the age is never less than the time since the last arrival: the allowance bounds it
    assert c.age_s(last_at) >= 0.0
    assert last_at < c.due_s() <= last_at + 0.005 + 0.010 + 1e-12


def test_a_vehicle_that_was_stopped_and_goes_on_re_anchors_the_offset():
    c = TickClock(DT_US, STALE_PERIODS)
    for k in range(1, 200):
        c.observe(k * DT_US, 1.0 + k * 0.002)
    # SIGSTOPped for 0.35 s: its clock goes on from where it was, 350 ms behind ours
    for k in range(200, 400):
        c.observe(k * DT_US, 1.35 + k * 0.002)
    assert c.reanchors == 1
    assert c.burst_s == pytest.approx(0.0, abs=1e-9) and c.allowance_s() == pytest.approx(0.005)
    assert c.age_s(1.35 + 399 * 0.002) == pytest.approx(0.0, abs=1e-9)


def test_a_restart_forgets_the_offset_and_the_period():
    c = TickClock(DT_US, STALE_PERIODS)
    for k in range(1, 100):
        c.observe(k * 2500, 1.0 + k * 0.0025)
    assert c.period_us == 2500.0
    c.reset()
    assert c.period_us == DT_US and not c.measured and c.offset_s is None


def test_the_connect_time_median_skips_the_first_steps_and_needs_enough_of_them():
    # a vehicle that streams every 10th tick to a companion it has not heard yet, then all
    stamps = [0, 20000, 40000] + [40000 + 2500 * k for k in range(1, 20)]
    assert median_period_us(stamps) == (2500.0, 19)
    assert median_period_us(stamps[:10]) is None


# -- the parameters at connect ----------------------------------------------------------------

@pytest.fixture(scope="module")
def vehicle():
    return load_scenario("paper-load").vehicle


@pytest.fixture(scope="module")
def LIM(vehicle):
    """The vehicle's TRQ_LIM_* as the config has them (no note about them)."""
    return dict(zip(("TRQ_LIM_R", "TRQ_LIM_P", "TRQ_LIM_Y"), vehicle.torque_limit_nm))


def test_a_rate_parameter_that_disagrees_with_the_ticks_is_reported_and_ignored(vehicle, LIM):
    params = {**LIM, "SIM_LOCKSTEP": 0.0, "SIM_RATE_HZ": 1200.0}
    info, veh, notes = vehicle_from_params(ADDR, params, vehicle, tick_period_us=(2500.0, 40))
    assert notes == [rate_param_note(1200.0, 2500.0, 40)]
    assert notes[0] == ("mavaug: note: the vehicle's SIM_RATE_HZ reads 1200 Hz, but its ticks' "
                        "time_usec step by 2500 us (400.0 Hz, the median of 40 steps); ignoring "
                        "SIM_RATE_HZ, using the measured rate")
    assert info.rate_hz == 400.0 and veh.control_rate_hz == 400.0 and info.rate_measured
    assert info.rate_param_hz == 1200.0


def test_a_rate_parameter_that_agrees_is_used_as_read(vehicle, LIM):
    params = {**LIM, "SIM_LOCKSTEP": 1.0, "SIM_RATE_HZ": 500.0}
    info, veh, notes = vehicle_from_params(ADDR, params, vehicle, tick_period_us=(2001.0, 30))
    assert notes == [] and info.rate_hz == 500.0 and veh.control_rate_hz == 500.0
    info, veh, notes = vehicle_from_params(ADDR, params, vehicle)     # no ticks seen: as read
    assert notes == [] and info.rate_hz == 500.0 and not info.rate_measured


def test_a_missing_lockstep_parameter_is_said_and_not_taken_as_real_time(vehicle, LIM):
    params = {**LIM, "SIM_RATE_HZ": 500.0}
    info, _, notes = vehicle_from_params(ADDR, params, vehicle)
    assert notes == [lockstep_param_note(None)]
    assert notes[0] == ("mavaug: warning: the vehicle did not report SIM_LOCKSTEP; not assuming "
                        "real time: holding a few early answers to see whether the vehicle "
                        "waits for them (lockstep) or ticks on (real time)")
    assert not info.lockstep_known


def test_an_int32_lockstep_parameter_sent_bytewise_is_named_as_such(vehicle, LIM):
    one_bytewise = struct.unpack("<f", struct.pack("<i", 1))[0]      # 1.4e-45
    params = {**LIM, "SIM_RATE_HZ": 500.0}
    info, _, notes = vehicle_from_params(ADDR, params, vehicle,
                                         implausible={"SIM_LOCKSTEP": one_bytewise})
    assert notes == [f"mavaug: warning: the vehicle's SIM_LOCKSTEP reads {one_bytewise!r} "
                     "(allowed: 0 or 1; its bytes are the INT32 1: a bytewise-encoded "
                     "parameter?); not assuming real time: holding a few early answers to see "
                     "whether the vehicle waits for them (lockstep) or ticks on (real time)"]
    assert not info.lockstep_known
    _, _, notes = vehicle_from_params(ADDR, params, vehicle, implausible={"SIM_LOCKSTEP": 7.0})
    assert "reads 7.0 (allowed: 0 or 1)" in notes[0] and "bytewise" not in notes[0]


# -- the lockstep probe -----------------------------------------------------------------------

def test_the_probe_decides_lockstep_after_two_holds_the_vehicle_waited_through():
    p = LockstepProbe(0.002)
    assert not p.should_hold(7) and p.should_hold(8)
    p.hold(b"a8", 8 * DT_US, 1.0, 8)
    assert p.hold_over(1.0 + p.hold_s) == b"a8" and p.decided is None
    assert not p.should_hold(15) and p.should_hold(16)
    p.hold(b"a16", 16 * DT_US, 2.0, 16)
    # the companion itself ended this hold late: it does not count
    p.hold_over(2.0 + p.hold_s + PROBE_SLACK_S + 0.001)
    assert p.decided is None and p.void == 1
    p.hold(b"a24", 24 * DT_US, 3.0, 24)
    p.hold_over(3.0 + p.hold_s)
    assert p.decided is True and "waited for our answer" in p.reason and "lockstep" in p.reason


def test_the_probe_decides_real_time_when_the_vehicle_ticks_on_and_assumes_it_if_unsettled():
    p = LockstepProbe(0.002)
    for k in (8, 16):
        p.hold(b"x", k * DT_US, float(k), k)
        p.ticked()
    assert p.decided is False and p.reason.endswith("real time")
    q = LockstepProbe(0.002, tries=2)
    for k in (8, 16):
        q.hold(b"x", k * DT_US, float(k), k)
        q.hold_over(k + q.hold_s + 1.0)          # ended late each time: void
    assert q.decided is False and "assuming real time" in q.reason
