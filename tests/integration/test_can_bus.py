"""The plant's ESC bus and the companion's listener on one virtual CAN bus, in one process.

Everything runs in lockstep on the real Plant (sitl_plant/sim.py); time is plant time.
"""

from __future__ import annotations

import math
import uuid

import can
import dronecan
import pytest
from dronecan import transport

from mavaug.can import EscBusListener, EscParamError, EstimatorParams, get_esc_d, set_esc_d
from mavaug.can.adapter import make_driver
from mavaug.config import load_vehicle
from sitl_plant.can_bus import (ESC_STATUS, GET_SET, RAW_COMMAND, CanEscBus, raw_to_throttle,
                                throttle_to_raw)
from sitl_plant.sim import Plant

pytestmark = pytest.mark.integration


class Rig:
    """Plant + CanEscBus + EscBusListener on a fresh virtual channel."""

    def __init__(self, **bus_kw):
        self.iface = f"virtual:rig-{uuid.uuid4().hex[:8]}"
        self.vehicle = load_vehicle("vehicle.toml")
        self.plant = Plant(self.vehicle)
        self.bus = CanEscBus(self.plant, self.iface, **bus_kw)
        self.listener = EscBusListener(self.iface, EstimatorParams.from_vehicle(self.vehicle))

    def step(self) -> None:
        p = self.plant
        p.sense()
        p.advance()
        self.bus.service()
        self.listener.poll(p.time_s)

    def run_s(self, seconds: float) -> None:
        for _ in range(int(round(seconds / self.plant.dt_s))):
            self.step()

    def close(self) -> None:
        self.bus.close()
        self.listener.close()


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def _raw_bus(iface: str) -> can.BusABC:
    return can.Bus(interface="virtual", channel=iface.split(":", 1)[1])


def _frames(payload, src, **kw):
    tr = transport.Transfer(payload=payload, source_node_id=src, transfer_priority=16, **kw)
    return [(f.message_id, bytes(f.bytes)) for f in tr.to_frames()]


def test_throttle_raw_round_trip_is_within_quantisation():
    for t in (0.0, 12.3, 50.96, 99.99, 100.0):
        assert abs(raw_to_throttle(throttle_to_raw(t)) - t) <= 100.0 / 8191 / 2 + 1e-12
    assert throttle_to_raw(-5.0) == 0 and throttle_to_raw(150.0) == 8191
    assert throttle_to_raw(math.nan) == 0


@pytest.mark.parametrize("motor", [1, 2, 3, 4])
def test_d_hat_finds_a_minus_12_step_on_any_motor_within_half_a_second(rig, motor):
    rig.run_s(0.3)
    assert all(abs(d) < 1.0 for d in rig.listener.status()["d_hat_pct"])
    held = set_esc_d(rig.iface, motor, -12.0, timeout_s=1.0, pump=rig.step)
    assert held == -12.0
    assert rig.plant.faults.d_pct[motor - 1] == -12.0
    t_write = rig.plant.time_s
    while rig.plant.time_s < t_write + 0.5 - 1e-9:
        rig.step()
    s = rig.listener.status()
    for i, d in enumerate(s["d_hat_pct"]):
        want = -12.0 if i == motor - 1 else 0.0
        assert abs(d - want) < 1.0, (i + 1, d)
    assert s["faulty_motor"] == motor
    assert s["malformed"] == 0 and s["foreign"] == 0
    st = rig.bus.stats
    assert st.commands_lost == 0 and st.command_mismatch == 0
    assert st.commands_received == st.commands_sent


def test_inject_reads_back_and_clears(rig):
    rig.run_s(0.02)
    assert get_esc_d(rig.iface, 3, pump=rig.step) == 0.0
    assert set_esc_d(rig.iface, 3, -7.5, pump=rig.step) == -7.5
    assert set_esc_d(rig.iface, 3, 0.0, pump=rig.step) == 0.0
    assert rig.bus.stats.escs[2].param_writes == 2
    with pytest.raises(ValueError):
        set_esc_d(rig.iface, 3, -120.0, pump=rig.step)
    with pytest.raises(ValueError):
        set_esc_d(rig.iface, 3, math.nan, pump=rig.step)


def test_inject_times_out_without_an_esc(rig):
    with pytest.raises(EscParamError):
        set_esc_d(rig.iface, 1, -5.0, timeout_s=0.05, esc_node_id=99)


def test_esc_refuses_non_finite_and_out_of_range_writes(rig):
    raw = _raw_bus(rig.iface)
    try:
        for bad in (math.inf, 250.0):
            req = GET_SET.Request(index=0)
            req.value.real_value = bad
            tr = transport.Transfer(payload=req, source_node_id=100, dest_node_id=12, transfer_id=1,
                                    transfer_priority=24, service_not_message=True,
                                    request_not_response=True)
            for f in tr.to_frames():
                raw.send(can.Message(arbitration_id=f.message_id, data=f.bytes,
                                     is_extended_id=True))
            rig.step()
        assert rig.plant.faults.d_pct == (0.0, 0.0, 0.0, 0.0)
        assert rig.bus.stats.escs[1].param_rejected == 2
    finally:
        raw.shutdown()


def test_silent_node_is_reported_within_half_a_second_and_recovers(rig):
    rig.run_s(0.2)
    assert rig.listener.status()["silent_motors"] == []
    rig.bus.silence(3)
    t0 = rig.plant.time_s
    reported = None
    while rig.plant.time_s < t0 + 0.6:
        rig.step()
        if rig.listener.status()["silent_motors"]:
            reported = rig.plant.time_s
            break
    assert reported is not None and reported - t0 <= 0.5
    assert rig.listener.status()["silent_motors"] == [3]
    rig.bus.silence(3, False)
    rig.run_s(0.05)
    assert rig.listener.status()["silent_motors"] == []


def test_malformed_and_foreign_frames_are_ignored_and_counted(rig):
    rig.run_s(0.2)
    before = rig.listener.status()
    raw = _raw_bus(rig.iface)
    status = ESC_STATUS(error_count=0, voltage=16.0, current=1.0, temperature=300.0, rpm=1000,
                        power_rating_pct=10, esc_index=1)
    good_status = _frames(status, 12, transfer_id=7)          # 3 frames, from ESC 2's node id
    bad_crc = [(good_status[0][0], bytes([good_status[0][1][0] ^ 0xFF]) + good_status[0][1][1:])]
    bad_crc += good_status[1:]
    bad_toggle = [good_status[0], (good_status[1][0], good_status[1][1][:-1]
                                   + bytes([good_status[1][1][-1] ^ 0x20])), good_status[2]]
    orphan = [good_status[1]]
    wrong_index = _frames(ESC_STATUS(rpm=1000, esc_index=3), 12, transfer_id=9)
    foreign_status = _frames(status, 55, transfer_id=3)       # node 55 is not an ESC of ours
    foreign_cmd = _frames(RAW_COMMAND(cmd=[0, 0, 0, 0]), 66, transfer_id=4)
    short_cmd = _frames(RAW_COMMAND(cmd=[0, 0]), 10, transfer_id=5)  # from the FC's id, 2 motors
    unknown_type = [((16 << 24) | (65000 << 8) | 12, b"\x01\x02\xc0")]  # no such type
    sent = {
        "malformed": bad_crc + bad_toggle + orphan + wrong_index + short_cmd
                     + [(0x10000C0C, b"")],
        "foreign": foreign_status + foreign_cmd + unknown_type,
    }
    try:
        for frames in sent.values():
            for can_id, data in frames:
                raw.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=True))
        raw.send(can.Message(arbitration_id=0x123, data=b"\x00" * 8, is_extended_id=False))
        raw.send(can.Message(arbitration_id=0x1234, is_remote_frame=True, is_extended_id=True))
        rig.run_s(0.2)
    finally:
        raw.shutdown()
    s = rig.listener.status()
    # every injection counted once: bad CRC, bad toggle, orphan, wrong esc_index, short command,
    # empty frame; foreign Status, foreign RawCommand, unknown type, 11-bit frame, remote frame
    assert s["malformed"] - before["malformed"] == 6, s["reasons"]
    assert s["foreign"] - before["foreign"] == 5, s["reasons"]
    assert all(abs(d) < 0.1 for d in s["d_hat_pct"])  # the 1000 rpm lies never reached d_hat
    assert s["silent_motors"] == [] and s["faulty_motor"] is None
    # the ESC bank saw the foreign RawCommand and ignored it: no command was taken from node 66
    st = rig.bus.stats
    assert st.foreign >= 1 and st.commands_lost == 0 and st.command_mismatch == 0


def test_random_garbage_never_breaks_the_listener(rig):
    import random
    rnd = random.Random(5)
    raw = _raw_bus(rig.iface)
    try:
        for _ in range(400):
            n = rnd.randint(0, 8)
            raw.send(can.Message(arbitration_id=rnd.getrandbits(29),
                                 data=bytes(rnd.getrandbits(8) for _ in range(n)),
                                 is_extended_id=True))
        rig.run_s(0.3)
    finally:
        raw.shutdown()
    s = rig.listener.status()
    assert s["malformed"] + s["foreign"] > 0
    assert all(abs(d) < 1.0 for d in s["d_hat_pct"])
    assert rig.listener._ep.reader.open_partials < 100
    assert rig.bus.stats.commands_lost == 0


def test_status_carries_plausible_esc_telemetry(rig):
    rig.run_s(0.1)
    esc = rig.listener.status()["esc"]
    assert sorted(esc) == [1, 2, 3, 4]
    for _m, e in esc.items():
        assert abs(e["rpm"] - 387.84 * 60 / (2 * math.pi)) < 5
        assert 14.0 < e["voltage_v"] < 16.8 and 0.5 < e["current_a"] < 10.0
        assert 280.0 < e["temperature_k"] < 350.0 and e["power_rating_pct"] == 51


def test_commands_on_the_wire_are_the_mixer_commands(rig):
    got = []
    node = dronecan.node.Node(make_driver(rig.iface))
    node.add_handler(RAW_COMMAND, lambda e: got.append([raw_to_throttle(x) for x in e.message.cmd]))
    try:
        rig.plant.set_motor_d(2, -12.0)  # d lives at the motor: not in the command
        for _ in range(5):
            rig.step()
            node.spin(0)
        thr = rig.bus.commanded_throttle_pct()
        assert len(got) == 5
        assert all(abs(a - b) < 0.01 for a, b in zip(got[-1], thr))
        eff = rig.plant.sense().motor_throttle_pct
        assert abs(eff[1] - (thr[1] - 12.0)) < 0.5  # the plant applied d on top
    finally:
        node.close()
