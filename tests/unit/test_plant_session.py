"""The vehicle's MAVLink session without a socket: typed samples and a fake clock in, frames out.

Peers are plain tokens here ("companion", "gcs"); the session only hands them back as
destinations. Frames it sends are parsed with pymavlink, as a ground station would.
"""

from __future__ import annotations

import pytest

from mavaug.mavlink import codec
from mavaug.mavlink.codec import params
from mavaug.mavlink import mavlink2
from sitl_plant.session import EVERYONE, EndpointConfig, Others, PlantSession, Send

pytestmark = pytest.mark.unit

COMP, GCS = "companion", "gcs"
UA = (0.1, -0.2, 0.3)


def _session(lockstep=True, **kw):
    from mavaug.config import load_scenario
    from sitl_plant.sim import Plant
    lines = []
    s = PlantSession(Plant(load_scenario("paper-load").vehicle),
                     EndpointConfig(lockstep=lockstep, **kw), log=lines.append)
    return s, lines


def _parse(frames) -> list:
    mav = mavlink2.MAVLink(None, *codec.GCS)
    return mav.parse_buffer(b"".join(frames)) or []


def _types(frames) -> list:
    return [m.get_type() for m in _parse(frames)]


def _u_a(t_us, u=UA):
    return codec.SetActuatorTarget(*codec.COMPANION, t_us, *codec.PLANT, u), b""


def _cmd(target, command, params=(0.0,) * 7, src=codec.GCS):
    return codec.CommandLong(*src, *target, command, 0, tuple(params))


def test_each_tick_publishes_imu_attitude_quaternion_and_actuator_target_at_its_time():
    s, _ = _session(gcs_stream_hz=0.0)     # every tick to every peer (test_plant_streams.py)
    now = 100.0
    for k in range(3):
        (send,) = s.begin_tick(now)
        assert send.to is EVERYONE and not send.relayed
        t_us = int(round(k * s.plant.dt_s * 1e6))
        assert s.t_us == t_us
        msgs = {m.get_type(): m for m in _parse(send.frames)}
        assert {"HIGHRES_IMU", "ATTITUDE", "ATTITUDE_QUATERNION",
                "ACTUATOR_CONTROL_TARGET"} <= set(msgs)
        assert ("HEARTBEAT" in msgs) == (k == 0)  # 1 Hz of the clock given, due at the start
        assert msgs["HIGHRES_IMU"].time_usec == msgs["ACTUATOR_CONTROL_TARGET"].time_usec == t_us
        assert msgs["ATTITUDE"].time_boot_ms == msgs["ATTITUDE_QUATERNION"].time_boot_ms \
            == t_us // 1000
        tel = s.plant.sense()
        want = params.normalise_torque(tel.u_b_nm, s.lim)
        assert list(msgs["ACTUATOR_CONTROL_TARGET"].controls[:3]) == pytest.approx(want, abs=1e-6)
        res = s.end_tick(now)
        assert res.tick == k and not res.u_a_applied
        now += 0.001
    assert s.stats.ticks == 3


#: a slew rate so high that the transition guard never holds u_a back: these tests are about
#: which u_a is chosen; the guard's ramps have tests of their own below and in test_ua_guard.py
NO_SLEW = {"ua_slew_frac_per_s": 1e12}


def test_lockstep_applies_the_echo_of_tick_k_to_tick_k_and_drops_a_late_one():
    s, lines = _session(lockstep=True, **NO_SLEW)
    s.begin_tick(0.0)
    t0 = s.t_us
    assert s.on_samples(COMP, [_u_a(t0)], 0.0) == [] and s.echo_ready
    res = s.end_tick(0.0, with_row=True)
    assert res.echo_us == t0 and res.u_a_nm == params.denormalise_torque(UA, s.lim)
    assert res.row[-2:] == (1, t0 * 1e-6) and res.row[14:17] == res.u_a_nm
    assert s.stats.lockstep_hits == 1 and s.stats.ua_applied_ticks == 1

    s.begin_tick(0.01)                     # tick 1: only the echo of tick 0 comes (late)
    s.on_samples(COMP, [_u_a(t0)], 0.01)
    assert not s.echo_ready and s.stats.late_u_a == 1
    res = s.end_tick(0.5)                  # the clock waited the timeout: a miss
    assert res.u_a_nm == (0.0, 0.0, 0.0) and res.echo_us == -1
    assert s.stats.lockstep_misses == 1 and not s.companion_live()
    assert any("lockstep miss" in ln for ln in lines)

    s.begin_tick(0.6)                      # no companion live: no wait, no miss
    s.end_tick(0.6)
    assert s.stats.lockstep_misses == 1
    s.begin_tick(0.7)                      # an echo from the future is not applied
    s.on_samples(COMP, [_u_a(s.t_us + 2000)], 0.7)
    assert not s.echo_ready and s.stats.future_u_a == 1


def test_real_time_applies_the_newest_u_a_within_the_timeout_and_not_an_older_one():
    s, _ = _session(lockstep=False, ua_timeout_s=0.02, **NO_SLEW)
    dt_us = int(round(s.plant.dt_s * 1e6))
    now = 0.0
    s.begin_tick(now)
    s.end_tick(now)
    s.begin_tick(now)
    t1 = s.t_us
    s.end_tick(now)
    s.begin_tick(now)                      # tick 2: the answer to tick 1, then one to tick 0
    s.on_samples(COMP, [_u_a(t1, (0.5, 0.0, 0.0)), _u_a(0, (0.9, 0.0, 0.0))], now)
    assert s.stats.late_u_a == 1
    res = s.end_tick(now)
    assert res.echo_us == t1 and res.u_a_nm[0] == pytest.approx(0.5 * s.lim[0])
    applied = [res]
    while True:                            # nothing new: t1's u_a flies while it is fresh
        now += s.plant.dt_s
        s.begin_tick(now)
        res = s.end_tick(now)
        if not res.u_a_applied:
            break
        applied.append(res)
    assert s.t_us - t1 > 0.02e6 >= s.t_us - dt_us - t1
    assert all(r.echo_us == t1 for r in applied)
    assert s.stats.ua_timeout_ticks == 1   # the companion was answering (within 0.2 s)
    s.begin_tick(1.0)
    s.end_tick(1.0)                        # a companion silent for long: not a timeout tick
    assert s.stats.ua_timeout_ticks == 1


def test_a_lockstep_miss_ramps_the_applied_u_a_to_zero_at_1_percent_a_tick():
    s, _ = _session(lockstep=True)
    step = [0.01 * x for x in s.lim]        # 5 /s of the limit at 500 Hz
    s.begin_tick(0.0)
    s.on_samples(COMP, [_u_a(s.t_us, (0.0, 0.0, 0.0))], 0.0)
    assert s.end_tick(0.0).u_a_nm == (0.0, 0.0, 0.0)
    held = None
    for k in range(1, 80):                  # the companion ramps in at 1 % a tick
        s.begin_tick(0.0)
        s.on_samples(COMP, [_u_a(s.t_us, (0.0, -0.01 * k, 0.0))], 0.0)
        held = s.end_tick(0.0).u_a_nm
    assert held[1] == pytest.approx(-0.79 * s.lim[1]) and s.guard.limited_ticks == 0
    s.begin_tick(0.0)
    res = s.end_tick(0.5)                   # the companion died: a miss
    assert not res.u_a_applied and s.stats.lockstep_misses == 1
    assert res.u_a_nm[1] == pytest.approx(held[1] + step[1])   # not 0: one step towards it
    prev = res.u_a_nm
    for _ in range(100):
        s.begin_tick(0.0)
        u = s.end_tick(0.0).u_a_nm
        assert abs(u[1] - prev[1]) <= step[1] + 1e-12
        prev = u
    assert prev == (0.0, 0.0, 0.0) and s.stats.ua_limited_ticks >= 78   # all but the last step


def test_a_param_set_out_of_range_is_answered_with_the_value_held_and_the_reason():
    s, lines = _session()
    ev = codec.ParamSet(*codec.GCS, *codec.PLANT, "MAVAUG_D2", 150.0, params.REAL32)
    (send,) = s.on_samples(GCS, [(ev, b"")], 0.0)
    assert send.to == GCS and not send.relayed
    st, pv = _parse(send.frames)
    assert st.get_type() == "STATUSTEXT" and "allowed [-100, 100]" in st.text
    assert pv.get_type() == "PARAM_VALUE" and pv.param_id == "MAVAUG_D2" and pv.param_value == 0.0
    assert pv.param_count == 17 and pv.param_index == 1
    assert s.stats.param_rejected == 1 and s.stats.param_sets == 1
    assert lines == ["sitl-plant: t=0.000 s PARAM_SET MAVAUG_D2=150 rejected: "
                     "allowed [-100, 100]"]
    (send,) = s.on_samples(GCS,
                           [(codec.ParamSet(*codec.GCS, *codec.PLANT, "MAVAUG_D2", -12.0,
                                            params.REAL32),
                             b"")], 0.0)
    assert _types(send.frames) == ["PARAM_VALUE"] and s.plant.faults.d_pct[1] == -12.0


def test_the_parameter_list_is_the_table_one_datagram_each():
    s, _ = _session()
    sends = s.on_samples(GCS, [(codec.ParamRequestList(*codec.GCS, *codec.PLANT), b"")], 0.0)
    assert all(x.to == GCS and len(x.frames) == 1 for x in sends)
    got = [_parse(x.frames)[0] for x in sends]
    assert [m.param_id for m in got] == [p.name for p in params.vehicle_params(4)]
    assert [m.param_type for m in got] == [p.mav_type for p in params.vehicle_params(4)]


def test_a_command_for_the_companion_is_routed_to_it_and_its_ack_back():
    s, _ = _session()
    engage = _cmd(codec.COMPANION, codec.CMD_MAVAUG_ENGAGE, (1.0,) + (0.0,) * 6)
    sends = s.on_samples(GCS, [(engage, b"cmd")], 0.0)   # no companion yet: refused at once
    assert [(x.to, _types(x.frames)) for x in sends] == [(GCS, ["COMMAND_ACK"]),
                                                         (GCS, ["STATUSTEXT"])]
    assert _parse(sends[0].frames)[0].result == mavlink2.MAV_RESULT_TEMPORARILY_REJECTED

    hb = codec.Heartbeat(*codec.COMPANION, mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                         mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                         mavlink2.MAV_STATE_BOOT)
    assert s.on_samples(COMP, [(hb, b"hb")], 0.0) == [Send(Others(COMP), (b"hb",), True)]
    assert not s.companion_live()          # connecting (BOOT): lockstep does not wait for it
    assert s.on_samples(GCS, [(engage, b"cmd")], 0.0) == [Send(COMP, (b"cmd",), True)]
    ack = codec.CommandAck(*codec.COMPANION, codec.CMD_MAVAUG_ENGAGE, mavlink2.MAV_RESULT_ACCEPTED,
                           0, 1, *codec.GCS)
    assert s.on_samples(COMP, [(ack, b"ack")], 0.0) == [Send(GCS, (b"ack",), True)]
    assert s.on_samples(COMP, [(ack, b"ack")], 0.0) == []   # answered once: the route is gone
    s.on_samples(COMP, [(hb.__class__(*codec.COMPANION, hb.type, hb.autopilot, 0, 0,
                                      mavlink2.MAV_STATE_ACTIVE), b"hb")], 0.0)
    assert s.companion_live()


@pytest.mark.parametrize("command, params", [
    (mavlink2.MAV_CMD_REQUEST_MESSAGE,
     (float(mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION),) + (0.0,) * 6),
    (mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1.0,) + (0.0,) * 6)])
def test_autopilot_version_is_acknowledged_and_sent(command, params):
    s, _ = _session()
    (send,) = s.on_samples(GCS, [(_cmd(codec.PLANT, command, params), b"")], 0.0)
    ack, ver = _parse(send.frames)
    assert ack.get_type() == "COMMAND_ACK" and ack.command == command
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert ver.get_type() == "AUTOPILOT_VERSION"
    assert ver.capabilities & 8 and ver.capabilities & mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def test_clear_faults_and_unknown_commands_are_answered():
    s, lines = _session()
    s.plant.set_motor_d(2, -12.0)
    (send,) = s.on_samples(GCS, [(_cmd(codec.PLANT, codec.CMD_SIM_CLEAR_FAULTS), b"")], 0.0)
    assert _parse(send.frames)[0].result == mavlink2.MAV_RESULT_ACCEPTED
    assert s.plant.faults.d_pct == (0.0,) * 4 and lines[-1].endswith("faults cleared")
    (send,) = s.on_samples(GCS, [(_cmd(codec.PLANT, mavlink2.MAV_CMD_NAV_TAKEOFF), b"")], 0.0)
    assert _parse(send.frames)[0].result == mavlink2.MAV_RESULT_UNSUPPORTED
    assert s.on_samples(GCS, [(_cmd((7, 1), codec.CMD_SIM_CLEAR_FAULTS), b"")], 0.0) == []
