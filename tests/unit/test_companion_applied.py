"""The vehicle's applied-u_a report (ACTUATOR_CONTROL_TARGET controls[4..7]) at the companion:
the predictor integrates what the vehicle says it applied, and a vehicle that says it flies u_b
alone on every answered tick makes the session stale, with the reason, until it applies u_a
again (mavaug/companion/applied.py, mavaug/companion/session.py, mavaug/augmenter.py)."""

from __future__ import annotations

import math

import pytest

from mavaug.augmenter import Augmenter
from mavaug.companion.applied import REFUSE_TICKS, AppliedWatch
from mavaug.companion.status import status_line
from mavaug.companion.vehicle_info import vehicle_from_params
from mavaug.companion.session import CompanionSession
from mavaug.config import law_for, load_scenario
from mavaug.mavlink import codec

pytestmark = pytest.mark.unit

PLANT_ADDR = ("127.0.0.1", 14580)
LIM = (1.0, 2.0, 0.5)
DT_US = 2000
_PLANT_ENC = codec.Encoder(*codec.PLANT)


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("paper-load")


def _session(scenario, lockstep=True):
    params = {"TRQ_LIM_R": LIM[0], "TRQ_LIM_P": LIM[1], "TRQ_LIM_Y": LIM[2],
              "SIM_LOCKSTEP": 1.0 if lockstep else 0.0, "SIM_RATE_HZ": 500.0}
    info, veh, _ = vehicle_from_params(PLANT_ADDR, params, scenario.vehicle)
    return CompanionSession(info, law_for("l1", scenario), veh, codec.Encoder(*codec.COMPANION))


def _tick(k, applied, applied_norm=(0.0, 0.0, 0.0)):
    """Tick k of a vehicle pushed by a constant disturbance (omega grows), with its report."""
    t_us = k * DT_US
    omega = (0.0, 0.002 * k, 0.0)
    e = _PLANT_ENC
    data = (e.highres_imu(t_us, omega, (0.0, 0.0, -9.81))
            + e.actuator_control_target(t_us, (0.0, -0.1, 0.0), 0.25, applied, applied_norm))
    return data          # the session decodes it


def _answer(out) -> codec.SetActuatorTarget:
    (o,) = [o for o in out if o.answer]
    (ev,) = codec.Decoder(codec.AllowList([codec.COMPANION])).decode(b"".join(o.frames))
    return ev


def test_the_report_round_trips_and_a_vehicle_without_it_decodes_as_none():
    (act,) = [s for s in codec.Decoder(codec.companion_allow_list()).decode(
        _tick(3, codec.APPLIED_DROPPED, (0.25, -0.5, 0.0))) if type(s) is codec.ActuatorTarget]
    assert act.applied == codec.APPLIED_DROPPED and act.applied_norm == (0.25, -0.5, 0.0)
    # what a stock autopilot sends in controls[4..7]: normalised outputs, no code
    plain = _PLANT_ENC.actuator_control_target(6000, (0.0, 0.1, 0.0), 0.5)
    (act,) = codec.Decoder(codec.companion_allow_list()).decode(plain)
    assert act.applied is None and act.applied_norm is None


def test_the_predictor_integrates_the_reported_u_a_not_its_own_assumption(scenario):
    law = law_for("l1", scenario)
    mirror, told_own, told_zero = (Augmenter(law, scenario.vehicle) for _ in range(3))
    for k in range(1, 301):
        t, omega, u_b = k * 0.002, (0.0, 0.3 * math.sin(0.02 * k), 0.0), (0.0, -0.3, 0.0)
        own = mirror.u_a_nm                       # what the mirror assumes flew (no saturation)
        mirror.step(t, omega, u_b)
        told_own.step(t, omega, u_b, own)
        told_zero.step(t, omega, u_b, (0.0, 0.0, 0.0))

    def flat(a):
        return [x for v in a.estimates().values() for x in v]

    # the same u_a reported: the same law (to rounding: the mirror forms (u_b + u_a) - u_b)
    assert flat(told_own) == pytest.approx(flat(mirror), rel=1e-12, abs=1e-15)
    assert abs(mirror.u_a_nm[1]) > 0.01
    sig_m, sig_z = mirror.estimates()["sigma"][1], told_zero.estimates()["sigma"][1]
    assert abs(sig_m - sig_z) > 1e-3  # told that nothing flew, the predictor adapts otherwise
    # a non-finite report is not believed: the mirror is used
    nan = Augmenter(law, scenario.vehicle)
    for k in range(1, 301):
        t, omega, u_b = k * 0.002, (0.0, 0.3 * math.sin(0.02 * k), 0.0), (0.0, -0.3, 0.0)
        nan.step(t, omega, u_b, (math.nan, 0.0, 0.0))
    assert flat(nan) == flat(mirror)


def test_the_watch_counts_only_answered_ticks_and_ends_on_the_first_applied():
    w = AppliedWatch(DT_US)
    for k in range(1, 100):            # never answered (a stall's backlog): never refusal
        assert w.observe(k * DT_US, codec.APPLIED_DROPPED) is None
    assert not w.refused and w.run == 0
    notes = []
    for k in range(100, 100 + REFUSE_TICKS):
        w.answered((k - 1) * DT_US)
        notes.append(w.observe(k * DT_US, codec.APPLIED_DROPPED))
    assert w.refused and w.refusals == 1 and notes[:-1] == [None] * (REFUSE_TICKS - 1)
    assert "refuses" in notes[-1] and "signing key" in notes[-1]
    assert w.observe(200 * DT_US, None) is None and w.refused      # no report: no judgement
    assert "again" in w.observe(201 * DT_US, codec.APPLIED_COMPANION) and not w.refused
    w.answered(300 * DT_US)
    w.observe(302 * DT_US, codec.APPLIED_DROPPED)
    w.observe(303 * DT_US, codec.APPLIED_COMPANION)   # one applied report breaks the run
    assert w.run == 0


def test_a_vehicle_that_refuses_our_u_a_makes_the_session_stale_with_the_reason(scenario):
    ses = _session(scenario)
    ses.open(0.0)
    k, ua = 0, []
    for k in range(1, 401):            # fly in: the vehicle applies what we answer
        ev = _answer(ses.receive(_tick(k, codec.APPLIED_COMPANION), PLANT_ADDR, k * 0.002))
        ses.poll(k * 0.002)
        ua.append(ev.torque_norm[1])
    assert abs(ua[-1]) > 0.05 and not ses.aug.stale and ses.notes == []
    n_fade = int(math.ceil(abs(ua[-1]) / 0.01)) + 2
    for k in range(401, 401 + REFUSE_TICKS + n_fade):   # now it flies u_b alone
        ev = _answer(ses.receive(_tick(k, codec.APPLIED_DROPPED), PLANT_ADDR, k * 0.002))
        ses.poll(k * 0.002)
        ua.append(ev.torque_norm[1])
        if k == 400 + REFUSE_TICKS - 1:
            assert not ses.aug.stale      # one tick short of the count: still flying
    assert ses.aug.stale and ses.applied_watch.refused and ses.stats.refused_events == 1
    assert ses.stats.refused_ticks >= n_fade
    assert any("refuses" in n for n in ses.notes)
    steps = [abs(b - a) for a, b in zip(ua[399:], ua[400:])]
    assert max(steps) <= 0.01 + 1e-6          # the fade: at most 1 % of the limit a tick
    assert ua[-1] == 0.0 and ev.transition
    status = ses._status_numbers(10.0)
    assert status.refused and status.stale
    assert "STALE(vehicle refuses u_a)" in status_line(status, 50.0, 90.0, {})
    # the vehicle applies our (zero) u_a again: the refusal ends and the law steps again
    k += 1
    ses.receive(_tick(k, codec.APPLIED_COMPANION), PLANT_ADDR, k * 0.002)
    assert not ses.applied_watch.refused and any("again" in n for n in ses.notes)
    k += 1
    ses.receive(_tick(k, codec.APPLIED_COMPANION), PLANT_ADDR, k * 0.002)
    assert not ses.aug.stale


def test_a_stop_ramps_out_on_vehicle_time_however_slow_the_wall(scenario):
    ses = _session(scenario)
    ses.open(0.0)
    for k in range(1, 401):
        ses.receive(_tick(k, codec.APPLIED_COMPANION), PLANT_ADDR, k * 0.002)
        ses.poll(k * 0.002)
    assert abs(ses.aug.u_a_nm[1]) > 0.05
    ses.request_stop()
    k, now = 400, 0.8
    while not ses.done and k < 400 + 5000:
        k += 1
        now += 0.02                    # the wall runs 10x faster than vehicle time
        ses.receive(_tick(k, codec.APPLIED_COMPANION), PLANT_ADDR, now)
        ses.poll(now)
    assert ses.done and ses.aug.u_a_nm == (0.0, 0.0, 0.0)   # not cut short by the wall
    assert now > 0.8 + ses.aug.ramp_s + 1.0
