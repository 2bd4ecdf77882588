"""The companion's protocol session (mavaug/companion/session.py) driven frame by frame with a
fake clock and no socket: tick pairing and answers, duplicates, missed ticks, vehicle restarts,
stale input judged on the vehicle's clock (ticks in bursts or jittered are not stale; a vehicle
that stops is) and its rate-limited fade, the rate measured from time_usec, the lockstep probe
of a vehicle without SIM_LOCKSTEP, the engage command and its acknowledgement, heartbeats,
telemetry, the status numbers and the stop's ramp-out."""

from __future__ import annotations

import math
import random

import pytest

from mavaug.augmenter import Augmenter
from mavaug.companion.ticklog import csv_columns
from mavaug.companion.vehicle_info import vehicle_from_params
from mavaug.companion.session import MAX_DEFER, CompanionSession
from mavaug.config import law_for, load_scenario
from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.codec.decoder import TIME_REBASE_AFTER

pytestmark = pytest.mark.unit

PLANT_ADDR = ("127.0.0.1", 14580)
GCS_ADDR = ("127.0.0.1", 14550)
LIM = (1.0, 2.0, 0.5)            # the vehicle's TRQ_LIM_R/P/Y, N m
DT_US = 2000                     # 500 Hz
STEP_NORM = 0.01                 # the rate limit: 1 % of the torque limit per 500 Hz period
F32 = 1e-6                       # float32 on the wire


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("paper-load")


def _session(scenario, lockstep=False, engaged=True, params=None, **kw):
    params = params if params is not None else {
        "TRQ_LIM_R": LIM[0], "TRQ_LIM_P": LIM[1], "TRQ_LIM_Y": LIM[2],
        "SIM_LOCKSTEP": 1.0 if lockstep else 0.0, "SIM_RATE_HZ": 500.0}
    info, veh, _ = vehicle_from_params(PLANT_ADDR, params, scenario.vehicle)
    assert info.torque_limit_nm == LIM
    if "SIM_LOCKSTEP" in params:
        assert info.lockstep is lockstep
    ses = CompanionSession(info, law_for("l1", scenario), veh, codec.Encoder(*codec.COMPANION),
                           engaged=engaged, **kw)
    return ses, veh


_PLANT_ENC = codec.Encoder(*codec.PLANT)
_GCS_ENC = codec.Encoder(*codec.GCS)


def _decode_for_companion(datagram: bytes) -> bytes:
    return datagram      # the session decodes what it receives (its own Decoder)


def _decode_sent(frames) -> list:
    return codec.Decoder(codec.AllowList([codec.COMPANION])).decode(b"".join(frames))


def _signal(k):
    t = k * DT_US * 1e-6
    return (0.0, 0.3 * math.sin(3.0 * t), 0.0), (0.0, -0.35 + 0.1 * math.cos(2.0 * t), 0.0)


def _tick(t_us, omega=(0.0, 0.0, 0.0), u_b_nm=(0.0, 0.0, 0.0), parts=("imu", "att", "act")):
    """A plant's tick datagram (the session decodes it)."""
    e = _PLANT_ENC
    frames = {"imu": e.highres_imu(t_us, omega, (0.0, 0.0, -9.81)),
              "att": e.attitude(t_us // 1000, (0.0, 0.01, 0.0), omega),
              "act": e.actuator_control_target(t_us, tuple(u / li for u, li in zip(u_b_nm, LIM)))}
    return _decode_for_companion(b"".join(frames[p] for p in parts))


def _fly(ses, k0, n, now0=1.0):
    """Ticks k0..k0+n-1 at their wall times (one period apart from now0); the answers."""
    answers = []
    for k in range(k0, k0 + n):
        now = now0 + (k - k0) * DT_US * 1e-6
        out = ses.receive(_tick(k * DT_US, *_signal(k)), PLANT_ADDR, now)
        answers += [o for o in out if o.answer]
        ses.poll(now)
    return answers, now0 + (n - 1) * DT_US * 1e-6


def _set_act(outgoing) -> codec.SetActuatorTarget:
    (ev,) = _decode_sent(outgoing.frames)
    assert type(ev) is codec.SetActuatorTarget
    return ev


def test_a_tick_gets_exactly_one_answer_echoing_its_time_usec(scenario):
    ses, veh = _session(scenario)
    (hello,) = ses.open(0.0)
    (hb,) = _decode_sent(hello.frames)
    assert type(hb) is codec.Heartbeat and hb.system_status == mavlink2.MAV_STATE_ACTIVE
    ref = Augmenter(law_for("l1", scenario), veh, engaged=True)
    for k in range(1, 61):
        datagram = _tick(k * DT_US, *_signal(k))
        out = ses.receive(datagram, PLANT_ADDR, k * 0.002)
        assert len(out) == 1 and out[0].answer and out[0].log and out[0].to == PLANT_ADDR
        ev = _set_act(out[0])
        assert ev.time_usec == k * DT_US and (ev.target_system, ev.target_component) == codec.PLANT
        # u_a as the augmenter computes it from the wire's values (u_b back in N m), normalised
        samples = codec.Decoder(codec.companion_allow_list()).decode(datagram)
        imu, act = (next(s for s in samples if type(s) is tp)
                    for tp in (codec.Imu, codec.ActuatorTarget))
        u_a = ref.step(k * DT_US * 1e-6, imu.gyro_rad_s,
                       tuple(u * li for u, li in zip(act.torque_norm, LIM)))
        assert ev.torque_norm == pytest.approx([u / li for u, li in zip(u_a, LIM)], abs=F32)
    assert abs(u_a[1]) > 0.01 and ses.aug.u_a_nm == u_a
    assert ses.stats.ticks == 60 and ses.last_t_us == 60 * DT_US


def test_a_tick_split_over_datagrams_pairs_by_time_usec(scenario):
    ses, _ = _session(scenario)
    ses.open(0.0)
    assert ses.receive(_tick(2000, parts=("imu",)), PLANT_ADDR, 0.0) == []
    assert ses.receive(_tick(4000, parts=("act",)), PLANT_ADDR, 0.0) == []   # not the same tick
    assert ses.receive(_tick(4000, parts=("att",)), PLANT_ADDR, 0.0) == []
    (ans,) = ses.receive(_tick(4000, parts=("imu",)), PLANT_ADDR, 0.0)
    assert _set_act(ans).time_usec == 4000 and ses.stats.ticks == 1


def test_the_session_decodes_its_datagrams_with_its_own_decoder(scenario):
    # receive takes the datagram's bytes (as the vehicle's session does): a tick split over two
    # datagrams is paired and answered, a corrupted datagram is dropped and counted, no sample
    ses, _ = _session(scenario)
    ses.open(0.0)
    e = _PLANT_ENC
    assert ses.receive(e.highres_imu(2000, (0.0, 0.1, 0.0), (0.0, 0.0, -9.81)), PLANT_ADDR,
                       0.0) == []
    bad = bytearray(e.actuator_control_target(2000, (0.0, -0.1, 0.0)))
    bad[-1] ^= 0xFF                                  # its CRC no longer holds
    assert ses.receive(bytes(bad), PLANT_ADDR, 0.0) == [] and ses.stats.ticks == 0
    assert sum(ses.stats.drops.values()) == 1 and ses.stats.drops is ses.dec.drops
    (ans,) = ses.receive(e.actuator_control_target(2000, (0.0, -0.1, 0.0)), PLANT_ADDR, 0.0)
    assert ans.answer and _set_act(ans).time_usec == 2000 and ses.stats.ticks == 1


def test_a_duplicate_tick_gets_the_same_answer_again_and_no_second_step(scenario):
    ses, _ = _session(scenario)
    ses.open(0.0)
    (first,) = ses.receive(_tick(2000, *_signal(1)), PLANT_ADDR, 0.0)
    (again,) = ses.receive(_tick(2000, *_signal(1)), PLANT_ADDR, 0.001)
    assert again.frames == first.frames and not again.answer and not again.log
    assert ses.stats.ticks == 1 and ses.stats.duplicates == 1 and ses.aug.samples == 1


def test_a_gap_counts_the_missed_ticks(scenario):
    ses, _ = _session(scenario, lockstep=True)
    ses.open(0.0)
    for t_us, now in ((2000, 0.002), (4000, 0.004), (12000, 0.012), (14000, 0.014)):
        (ans,) = ses.receive(_tick(t_us), PLANT_ADDR, now)
        assert _set_act(ans).time_usec == t_us
    assert ses.stats.missed_ticks == 3 and ses.stats.ticks == 4
    ses.poll(1.0)
    s = ses.status
    assert s.missed == 3 and s.rate_hz == pytest.approx(4.0)
    ses.poll(1.001)
    assert ses.status is None                         # once per period


def test_time_going_backwards_is_a_vehicle_restart_with_a_fresh_augmenter(scenario):
    ses, _ = _session(scenario)
    ses.open(0.0)
    _fly(ses, 1, 50, now0=0.0)
    old = ses.aug
    # the session's decoder drops stamps that go backwards until TIME_REBASE_AFTER of them,
    # each above the one before, say the vehicle's clock started again (and re-base it)
    n = TIME_REBASE_AFTER
    for k in range(1, n):
        assert ses.receive(_tick(k * DT_US), PLANT_ADDR, 0.2) == []
    assert ses.stats.drops["time_backwards"] == 3 * (n - 1) and ses.stats.ticks == 50
    (ans,) = ses.receive(_tick(n * DT_US), PLANT_ADDR, 0.2)
    assert _set_act(ans).time_usec == n * DT_US
    assert ses.stats.vehicle_restarts == 1 and ses.aug is not old and ses.aug.samples == 1
    assert ses.notes == ["mavaug: vehicle time went backwards: vehicle restarted; "
                         "resetting the augmenter"]


def test_a_stalled_vehicle_is_stale_and_u_a_fades_to_zero_at_the_rate_limit(scenario):
    ses, _ = _session(scenario)
    ses.open(1.0)
    # real time, ticks one period apart: stale once the newest stamp is older than the
    # augmenter's 5 ms (2.5 periods) against the vehicle clock, with no burst allowance
    answers, t_last_wall = _fly(ses, 1, 400, now0=1.0)
    assert ses.stale_s == pytest.approx(0.005)
    u0, u0_nm = _set_act(answers[-1]).torque_norm[1], ses.aug.u_a_nm[1]
    assert u0 < -0.05                                  # the law holds a real u_a
    assert ses.poll(t_last_wall + 0.001) == () and ses.wait_s == pytest.approx(0.004)
    assert ses.poll(t_last_wall + 0.0049) == ()        # not yet stale
    assert ses.stats.stale_events == 0
    fade, now = [], t_last_wall + 0.0051
    for _ in range(200):
        (o,) = ses.poll(now)
        fade.append(_set_act(o))
        now += 0.002
        if fade[-1].torque_norm[1] == 0.0:
            break
    assert ses.aug.stale and ses.stats.stale_events == 1 and ses.stats.stale_steps == len(fade)
    assert all(ev.time_usec == 400 * DT_US for ev in fade)   # they echo the last tick
    u = [u0] + [ev.torque_norm[1] for ev in fade]
    steps = [b - a for a, b in zip(u, u[1:])]
    assert all(0.0 < s <= STEP_NORM + F32 for s in steps)    # towards 0, never faster
    assert all(abs(s - STEP_NORM) < F32 for s in steps[:-1])  # and at the limit until there
    assert u[-1] == 0.0 and len(fade) == math.ceil(-u0_nm / (STEP_NORM * LIM[1]) - 1e-9)
    (o,) = ses.poll(now)                                      # then held at 0, still echoing
    assert _set_act(o).torque_norm == (0.0, 0.0, 0.0) and _set_act(o).time_usec == 400 * DT_US


def test_engage_and_disengage_commands_are_acknowledged_with_the_result(scenario):
    ses, _ = _session(scenario, engaged=False)
    ses.open(0.0)

    def command(param1, command=codec.CMD_MAVAUG_ENGAGE, addr=GCS_ADDR):
        cmd = _GCS_ENC.command_long(codec.COMPANION, command, (param1, 0, 0, 0, 0, 0, 0))
        out = ses.receive(_decode_for_companion(cmd), addr, 0.1)
        reply = [o for o in out if o.to == addr and o.log]
        assert len(reply) == 1
        return out, _decode_sent(reply[0].frames)

    out, (ack, text) = command(1.0)
    # a ground station heard directly first gets a heartbeat, then the acknowledgement
    assert len(out) == 2 and type(_decode_sent(out[0].frames)[0]) is codec.Heartbeat
    assert (ack.command, ack.result, ack.result_param2) == (codec.CMD_MAVAUG_ENGAGE,
                                                            mavlink2.MAV_RESULT_ACCEPTED, 1)
    assert (ack.target_system, ack.target_component) == codec.GCS
    assert text.text == "mavaug: l1 engaged" and ses.aug.engaged
    out, (ack, text) = command(0.0)
    assert len(out) == 1                                   # known now: no second heartbeat
    assert (ack.result, ack.result_param2) == (mavlink2.MAV_RESULT_ACCEPTED, 0)
    assert text.text == "mavaug: l1 disengaged" and not ses.aug.engaged
    _, (ack, text) = command(0.5)
    assert (ack.result, ack.result_param2) == (mavlink2.MAV_RESULT_DENIED, 0)
    assert text.severity == mavlink2.MAV_SEVERITY_WARNING and not ses.aug.engaged
    _, (ack,) = command(0.0, command=codec.CMD_SIM_CLEAR_FAULTS)
    assert ack.result == mavlink2.MAV_RESULT_UNSUPPORTED
    out, (ack, _) = command(1.0, addr=PLANT_ADDR)           # routed by the vehicle
    assert len(out) == 1 and ack.result == mavlink2.MAV_RESULT_ACCEPTED and ses.aug.engaged
    assert ses.stats.commands == 5
    assert ses.notes == ["mavaug: engaged by command from 255/190 (ramp 0.5 s)",
                         "mavaug: disengaged by command from 255/190 (ramp 0.5 s)",
                         "mavaug: engaged by command from 255/190 (ramp 0.5 s)"]


def test_a_stop_request_ramps_u_a_out_then_reports_done(scenario):
    ses, _ = _session(scenario, lockstep=True)
    ses.open(0.0)
    answers, now = _fly(ses, 1, 400, now0=0.0)
    assert abs(_set_act(answers[-1]).torque_norm[1]) > 0.05 and ses.aug.gain == 1.0
    ses.request_stop()
    ses.poll(now)
    assert not ses.aug.engaged and not ses.done
    assert ses.notes == ["mavaug: stop requested: disengaging with the ramp"]
    n = 0
    while not ses.done:
        n += 1
        assert n <= 400
        out, now = _fly(ses, 400 + n, 1, now0=now + 0.002)
    assert _set_act(out[0]).torque_norm == (0.0, 0.0, 0.0) and ses.aug.gain == 0.0
    gain, ramp_ticks = 1.0, 0                          # ramp_s 0.5 s at 500 Hz: 250 ticks
    while gain > 0.0:
        gain, ramp_ticks = max(0.0, gain - 0.002 / 0.5), ramp_ticks + 1
    assert n == ramp_ticks and 250 <= n <= 251


def test_a_stop_with_no_ticks_ends_at_ramp_time_plus_one_second(scenario):
    ses, _ = _session(scenario, lockstep=True)
    ses.open(0.0)
    _fly(ses, 1, 400, now0=0.0)
    ses.request_stop()
    ses.poll(1.0)
    ses.poll(2.49)
    assert not ses.done
    ses.poll(2.51)
    assert ses.done and ses.aug.u_a_nm != (0.0, 0.0, 0.0)


def test_heartbeats_at_1_hz_and_telemetry_every_tenth_tick(scenario):
    ses, _ = _session(scenario, lockstep=True)
    ses.open(0.0)
    (hb,) = ses.poll(0.0)                       # the timer starts due, like the old loop
    assert type(_decode_sent(hb.frames)[0]) is codec.Heartbeat
    assert ses.poll(0.5) == ()
    assert [type(e) for o in ses.poll(1.0) for e in _decode_sent(o.frames)] == [codec.Heartbeat]
    for k in range(1, 11):
        ses.receive(_tick(k * DT_US, *_signal(k)), PLANT_ADDR, 1.0 + k * 1e-4)
        sent = ses.poll(1.0 + k * 1e-4)
        if k < 10:
            assert sent == ()
    (tel,) = sent
    evs = _decode_sent(tel.frames)
    assert [e.name for e in evs if type(e) is codec.DebugVect] == [
        "alpha1", "alpha2", "lam", "sigma", "omega_hat", "e", "u_a"]
    assert all(e.time_usec == 10 * DT_US for e in evs if type(e) is codec.DebugVect)
    nvf = {e.name: e.value for e in evs if type(e) is codec.NamedValueFloat}
    assert nvf == {"mvg_gain": pytest.approx(ses.aug.gain), "mvg_eng": 1.0, "mvg_stale": 0.0,
                   "mvg_fault": 0.0}


def test_the_tick_record_fills_every_csv_column(scenario):
    ses, _ = _session(scenario)
    ses.open(0.0)
    ses.receive(_tick(2000, *_signal(1)), PLANT_ADDR, 0.0)
    tick = ses.last_tick()
    row = tick.csv_row(42.0)
    assert len(row) == len(csv_columns(ses.estimate_names(), None))
    assert row[:3] == [2000, 0.002, 42.0] and tick.u_a_nm == ses.aug.u_a_nm


def _u_pitch(answer) -> float:
    (m,) = _decode_sent(answer.frames)
    return m.torque_norm[1]


def _loaded(k):
    """A tick of the loaded vehicle: u_a settles near -0.7 of the pitch limit."""
    return _tick(k * DT_US, (0.0, 0.0, 0.0), (0.0, -0.2, 0.0))


def test_real_time_a_stall_the_timers_never_saw_resumes_at_the_rate_limit(scenario):
    ses, _ = _session(scenario)
    ses.open(0.0)
    prev = None
    for k in range(1, 3000):           # ramp in and settle on a held u_a
        (a,) = [o for o in ses.receive(_loaded(k), PLANT_ADDR, k * 0.002) if o.answer]
        prev = _u_pitch(a)
    assert abs(prev) > 0.1 and ses.stats.stale_events == 0
    # the process was stopped for 0.3 s (SIGSTOP): no poll ran, then the next tick comes;
    # 150 ticks of vehicle time went by
    k, now = 3000 + 150, 2999 * 0.002 + 0.3
    (a,) = [o for o in ses.receive(_loaded(k), PLANT_ADDR, now) if o.answer]
    assert ses.stats.stale_events == 1                      # stale first ...
    assert abs(_u_pitch(a) - prev) <= STEP_NORM + F32       # ... so no step on the resume
    for j in range(1, 200):
        (b,) = [o for o in ses.receive(_loaded(k + j), PLANT_ADDR, now + j * 0.002) if o.answer]
        assert abs(_u_pitch(b) - _u_pitch(a)) <= STEP_NORM + F32
        a = b


def test_real_time_a_jump_in_vehicle_time_is_stale_too(scenario):
    ses, _ = _session(scenario)
    ses.open(0.0)
    for k in range(1, 50):
        ses.receive(_loaded(k), PLANT_ADDR, k * 0.002)
    ses.receive(_loaded(50 + 5), PLANT_ADDR, 50 * 0.002)    # 10 ms: the vehicle flew our u_a
    assert ses.stats.stale_events == 0 and ses.stats.missed_ticks == 5
    ses.receive(_loaded(55 + 11), PLANT_ADDR, 51 * 0.002)   # 22 ms: beyond its u_a timeout
    assert ses.stats.stale_events == 1 and ses.stats.missed_ticks == 15
    ses.receive(_loaded(67), PLANT_ADDR, 52 * 0.002)        # the next tick: no new event
    assert ses.stats.stale_events == 1


def test_real_time_an_old_tick_with_a_newer_one_waiting_is_not_answered(scenario):
    ses, _ = _session(scenario)
    ses.open(0.0)
    ses.receive(_loaded(1), PLANT_ADDR, 0.002)
    steps = ses.aug.status().samples
    out = ses.receive(_loaded(2), PLANT_ADDR, 0.004, newer_waiting=True)
    assert not [o for o in out if o.answer] and ses.stats.backlog_skipped == 1
    assert ses.aug.status().samples == steps + 1             # the law steps on it all the same
    (a,) = [o for o in ses.receive(_loaded(3), PLANT_ADDR, 0.004) if o.answer]
    assert _decode_sent(a.frames)[0].time_usec == 3 * DT_US


def test_lockstep_answers_every_tick_even_with_more_waiting(scenario):
    ses, _ = _session(scenario, lockstep=True)
    ses.open(0.0)
    ses.receive(_loaded(1), PLANT_ADDR, 0.002)
    out = ses.receive(_loaded(2), PLANT_ADDR, 0.002, newer_waiting=True)
    assert [o for o in out if o.answer] and ses.stats.backlog_skipped == 0


# -- time from the vehicle's stamps -----------------------------------------------------------

def _bunched_arrivals(k0, n, rng, t0_s):
    """(k, arrival s) of ticks k0..k0+n-1 taken 2 ms apart from ``t0_s``, held and released
    together every 5 to 6 ms (ArduPilot's SITL: its simulator sleeps once 5 ms ahead)."""
    out, release = [], t0_s + rng.uniform(0.005, 0.006)
    for k in range(k0, k0 + n):
        taken = t0_s + (k - k0) * DT_US * 1e-6
        while release < taken:
            release += rng.uniform(0.005, 0.006)
        out.append((k, release))
    return out


def _jittered_arrivals(k0, n, rng, t0_s):
    """(k, arrival s) of ticks 2 ms apart, each 2 +- 2 ms late, in order."""
    out, last = [], 0.0
    for k in range(k0, k0 + n):
        last = max(last, t0_s + (k - k0) * DT_US * 1e-6 + 0.002 + rng.uniform(-0.002, 0.002))
        out.append((k, last))
    return out


def _deliver(ses, arrivals, poll_every_s=0.0002):
    """Feed (k, arrival) ticks as the runner would: polling the timers every ``poll_every_s``
    between arrivals, reading one ahead (a tick with another queued behind it is stepped, not
    answered). Returns the answered time_usecs."""
    answered, now = [], arrivals[0][1]
    for i, (k, at) in enumerate(arrivals):
        while now + poll_every_s < at:
            now += poll_every_s
            ses.poll(now)
        now = at
        newer = i + 1 < len(arrivals) and arrivals[i + 1][1] <= at
        out = ses.receive(_loaded(k), PLANT_ADDR, at, newer_waiting=newer)
        answered += [_decode_sent(o.frames)[0].time_usec for o in out if o.answer]
        ses.poll(at)
    return answered


@pytest.mark.parametrize("arrivals", [_bunched_arrivals, _jittered_arrivals],
                         ids=["bunched", "jittered"])
def test_real_time_ticks_in_bursts_or_jittered_are_not_stale_and_a_stop_still_is(scenario,
                                                                                  arrivals):
    ses, _ = _session(scenario)
    ses.open(1.0)
    rng = random.Random(3)
    ticks = arrivals(1, 2500, rng, 1.0)                   # 5 s of vehicle time
    answered = _deliver(ses, ticks)
    st = ses.stats
    assert st.stale_events == 0 and st.stale_steps == 0 and not ses.aug.stale
    assert ses.aug.gain == 1.0 and ses.aug.u_a_nm[1] < -0.5 * LIM[1]   # holding the load
    assert len(answered) + st.backlog_skipped == 2500 and answered[-1] == 2500 * DT_US
    # the allowance: 2.5 periods + a burst allowance that is at most 5 periods (10 ms)
    assert 0.005 < ses.stale_s <= 0.015 + 1e-12
    # the vehicle stops: stale within the allowance of its last tick's arrival, then u_a fades
    # at the rate limit (1 % of the limit each period), echoing the last tick
    last_at, u0 = ticks[-1][1], ses.aug.u_a_nm[1] / LIM[1]
    now, fade = last_at, []
    while not fade:
        now += 0.0002
        fade = _set_acts(ses.poll(now))
    assert now - last_at <= 0.015 + 0.0002 and st.stale_events == 1
    for _ in range(20):
        now += DT_US * 1e-6
        fade += _set_acts(ses.poll(now))
    u = [u0] + [ev.torque_norm[1] for ev in fade]
    assert all(ev.time_usec == 2500 * DT_US for ev in fade) and len(fade) == 21
    assert all(abs((b - a) - STEP_NORM) < 1e-5 for a, b in zip(u, u[1:]))


def _set_acts(outgoing) -> list:
    """The SET_ACTUATOR_CONTROL_TARGETs among what the session sent (heartbeats aside)."""
    return [ev for o in outgoing for ev in _decode_sent(o.frames)
            if type(ev) is codec.SetActuatorTarget]


def test_the_old_arrival_gap_rule_would_have_gone_stale_on_these_bursts():
    # (what the test above guards against: gaps between arrivals beyond the 5 ms stale_s)
    ticks = _bunched_arrivals(1, 500, random.Random(3), 1.0)
    gaps = [b[1] - a[1] for a, b in zip(ticks, ticks[1:])]
    assert sum(g > 0.005 for g in gaps) > 100


def test_a_tick_already_waiting_when_the_companion_polls_late_is_read_before_stale(scenario):
    ses, _ = _session(scenario)
    ses.open(0.0)
    _fly(ses, 1, 100, now0=0.002)
    t_last = 0.002 + 99 * 0.002
    assert ses.stale_due_s == pytest.approx(t_last + 0.005)
    # this process was descheduled 20 ms: the next ticks wait in the socket
    assert ses.poll(t_last + 0.02, input_waiting=True) == () and ses.stats.stale_events == 0
    (a,) = [o for o in ses.receive(_tick(101 * DT_US), PLANT_ADDR, t_last + 0.02) if o.answer]
    assert ses.stats.stale_events == 1        # 20 ms since the last: stale first (the stall rule)
    # but a flood of junk waiting cannot hide that the ticks stopped: at most MAX_DEFER reads
    t_last = t_last + 0.02
    polls = 0
    while ses.stats.stale_events == 1:
        polls += 1
        ses.poll(t_last + 0.006, input_waiting=True)
    assert polls == MAX_DEFER + 1


def test_a_rate_parameter_the_ticks_disagree_with_is_reported_and_the_law_rebuilt(scenario):
    params = {"TRQ_LIM_R": LIM[0], "TRQ_LIM_P": LIM[1], "TRQ_LIM_Y": LIM[2],
              "SIM_LOCKSTEP": 0.0, "SIM_RATE_HZ": 1200.0}      # ArduPilot's physics rate
    ses, veh = _session(scenario, params=params)
    assert ses.aug.nominal_dt_s == pytest.approx(1 / 1200.0) and veh.control_rate_hz == 1200.0
    ses.open(0.0)
    for k in range(1, 40):                                    # the vehicle ticks at 400 Hz
        ses.receive(_tick(k * 2500), PLANT_ADDR, k * 0.0025)
    assert ses.notes == [
        "mavaug: note: the vehicle's SIM_RATE_HZ reads 1200 Hz, but its ticks' time_usec step "
        "by 2500 us (400.0 Hz, the median of 16 steps); ignoring SIM_RATE_HZ, using the measured "
        "rate",
        "mavaug: note: the law was built for 1200 Hz but the vehicle ticks at 400.0 Hz: rebuilt "
        "for the measured rate (it ramps in again from 0)"]
    assert ses.aug.nominal_dt_s == pytest.approx(0.0025) and ses.dt_nom_s == 0.0025
    assert ses.info.rate_hz == 400.0 and ses.stats.missed_ticks == 0
    assert ses.stale_s == pytest.approx(2.5 * 0.0025)          # 2.5 periods of the vehicle's


def test_a_law_rebuilt_for_the_measured_rate_is_checked_again_and_a_failure_keeps_it_out(
        scenario):
    """The law built for a rate param of 1200 Hz is rebuilt for the 400 Hz the ticks show; the
    preflight passed in (the CLI's) runs on the rebuilt law with the vehicle it now flies, and a
    failure latches a fault with its line: u_a stays 0, the vehicle on its baseline."""
    params = {"TRQ_LIM_R": LIM[0], "TRQ_LIM_P": LIM[1], "TRQ_LIM_Y": LIM[2],
              "SIM_LOCKSTEP": 0.0, "SIM_RATE_HZ": 1200.0}
    seen = []

    def check(law_file, vehicle):
        seen.append(vehicle.control_rate_hz)
        return ["preflight: law.adaptation_x_tick.sigma = 2.7 (omega dt) is unstable"]

    ses, _ = _session(scenario, params=params, law_check=check)
    ses.open(0.0)
    for k in range(1, 40):
        ses.receive(_tick(k * 2500), PLANT_ADDR, k * 0.0025)
    assert seen == [400.0]
    assert ses.aug.fault_latched and ses.aug.fault_reason.startswith("preflight: law.")
    assert ses.notes[-1].startswith("mavaug: error: at the measured rate, preflight: law.")
    assert ses.aug.u_a_nm == (0.0, 0.0, 0.0)


def _no_lockstep_param():
    return {"TRQ_LIM_R": LIM[0], "TRQ_LIM_P": LIM[1], "TRQ_LIM_Y": LIM[2], "SIM_RATE_HZ": 500.0}


def test_without_sim_lockstep_a_vehicle_that_ticks_on_while_an_answer_is_held_is_real_time(
        scenario):
    ses, _ = _session(scenario, params=_no_lockstep_param())
    assert ses.lockstep is None and not ses.info.lockstep_known
    ses.open(0.0)
    held = []
    for k in range(1, 40):
        out = ses.receive(_tick(k * DT_US), PLANT_ADDR, k * 0.002)
        if not [o for o in out if o.answer]:
            held.append(k)
        ses.poll(k * 0.002)
    assert held == [8, 16]                  # held, and the vehicle ticked on: no answer sent
    assert ses.lockstep is False and ses.info.lockstep is False and ses.info.lockstep_known
    assert ses.notes == ["mavaug: SIM_LOCKSTEP decided from the vehicle's behaviour: the vehicle "
                         "ticked on while our answer was held 30 ms (2 of 2 holds): real time"]
    assert ses.stale_s == pytest.approx(0.005)                # the real-time stale rule now


def test_without_sim_lockstep_a_vehicle_that_waits_for_the_held_answer_is_lockstep(scenario):
    ses, _ = _session(scenario, params=_no_lockstep_param())
    ses.open(0.0)
    now = 0.0
    for k in range(1, 40):                    # each tick comes only once it was answered
        now += 0.0003
        out = ses.receive(_tick(k * DT_US), PLANT_ADDR, now)
        sent = [o for o in out if o.answer]
        while not sent:                       # held: the vehicle waits; poll until released
            now += 0.001
            sent = [o for o in ses.poll(now)
                    if type(ev := _decode_sent(o.frames)[0]) is codec.SetActuatorTarget
                    and ev.time_usec == k * DT_US]
        assert _set_act(sent[0]).time_usec == k * DT_US
    assert ses.lockstep is True and ses.stats.stale_events == 0
    assert ses.notes == ["mavaug: SIM_LOCKSTEP decided from the vehicle's behaviour: the vehicle "
                         "waited for our answer each time it was held 30 ms (2 of 2 holds): "
                         "lockstep"]
    assert ses.stale_s == 1.0                                  # lockstep_stale_s, wall time
