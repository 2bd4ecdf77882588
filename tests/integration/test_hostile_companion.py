"""Field validation end to end: the companion runtime over real UDP against a
scripted vehicle that mixes, around every genuine tick, frames with NaN, inf, out-of-range
values, a wrong actuator group and time stamps going backwards (and, at connect, implausible
torque limits). Its answers must be exactly those of a clean run: no bad value reaches u_a."""

from __future__ import annotations

import math
import threading

import pytest

from mavaug.companion import Companion
from mavaug.config import law_for, load_scenario
from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.links.base import monotonic
from mavaug.mavlink.links.udp import UdpLink

pytestmark = pytest.mark.integration

NAN, INF = float("nan"), float("inf")
LIM = (1.0, 2.0, 0.5)
N_TICKS = 500
DT_US = 2000


def _signal(k):
    t = k * 0.002
    return ((0.0, 0.3 * math.sin(3.0 * t), 0.0), (0.0, -0.35 + 0.1 * math.cos(2.0 * t), 0.0))


def _bad_frames(k, t_us):
    """Frames a hostile or broken vehicle could send around tick k (from the vehicle's id)."""
    mav = mavlink2.MAVLink(None, *codec.PLANT)
    old = max(0, t_us - 3 * DT_US)
    nxt = t_us + DT_US // 2
    imu = lambda t, g=(0, 0, 0), a=(0, 0, -9.81): mavlink2.MAVLink_highres_imu_message(  # noqa: E731
        t, *a, *g, 0, 0, 0, 0, 0, 0, 0, 0b111111, 0)
    act = lambda t, u=(0, 0, 0), grp=0: mavlink2.MAVLink_actuator_control_target_message(  # noqa: E731
        t, grp, list(u) + [0.0] * 5)
    cases = [
        imu(nxt, (0.0, NAN, 0.0)), imu(nxt, (INF, 0.0, 0.0)), imu(nxt, (0.0, 0.0, -1e4)),
        imu(nxt, a=(0.0, NAN, -9.81)), imu(nxt, a=(0.0, 0.0, 3e3)),
        imu(old, (0.0, 0.9, 0.0)),                               # valid values, old time
        act(nxt, (0.0, NAN, 0.0)), act(nxt, (0.0, -INF, 0.0)), act(nxt, (0.0, 1.5, 0.0)),
        act(nxt, (7.0, 0.0, 0.0)), act(nxt, (0.0, 0.5, 0.0), grp=1),
        act(old, (0.0, 0.9, 0.0)),                               # valid values, old time
        mavlink2.MAVLink_attitude_message(nxt // 1000, 0.0, NAN, 0.0, 0, 0, 0),
        mavlink2.MAVLink_attitude_message(nxt // 1000, 4.0, 0.0, 0.0, 0, 0, 0),
        mavlink2.MAVLink_attitude_message(nxt // 1000, 0.0, 0.0, 0.0, 0, 99.0, 0),
        mavlink2.MAVLink_attitude_quaternion_message(nxt // 1000, 0.5, 0.5, 0.0, 0.0, 0, 0, 0,
                                                     [0] * 4),
        mavlink2.MAVLink_param_value_message(b"TRQ_LIM_P", NAN, mavlink2.MAV_PARAM_TYPE_REAL32, 20,
                                             5),
    ]
    a, b = cases[k % len(cases)], cases[(7 * k + 3) % len(cases)]
    return a.pack(mav), b.pack(mav)


class FakeVehicle:
    def __init__(self, port, hostile):
        self.link = UdpLink(f"udpout:127.0.0.1:{port}")
        self.enc = codec.Encoder(*codec.PLANT)
        self.dec = codec.Decoder(codec.AllowList([codec.COMPANION]))
        self.hostile = hostile
        self.answers = []
        self.bad_sent = 0
        self.quaternions = 0   # bad ATTITUDE_QUATERNIONs: the companion does not read them

    def serve_connect(self, timeout=10.0):
        end = monotonic() + timeout
        next_hb = 0.0
        names = set()
        while monotonic() < end and len(names) < 5:
            if monotonic() >= next_hb:
                self.link.send(self.enc.heartbeat(mavlink2.MAV_TYPE_QUADROTOR,
                                                  mavlink2.MAV_AUTOPILOT_GENERIC))
                next_hb = monotonic() + 0.05
            got = self.link.recv(0.01)
            if got is None:
                continue
            for ev in self.dec.decode(got[0]):
                if type(ev) is codec.ParamRequestRead:
                    names.add(ev.param_id)
                    vals = {"TRQ_LIM_R": 1.0, "TRQ_LIM_P": 2.0, "TRQ_LIM_Y": 0.5,
                            "SIM_LOCKSTEP": 1.0, "SIM_RATE_HZ": 500.0}
                    if self.hostile and ev.param_id.startswith("TRQ_LIM"):
                        mav = mavlink2.MAVLink(None, *codec.PLANT)
                        for v in (NAN, INF, -1.0, 0.0, 1.0e9):   # first the implausible ones
                            self.link.send(mavlink2.MAVLink_param_value_message(
                                ev.param_id.encode(), v, mavlink2.MAV_PARAM_TYPE_REAL32, 20,
                                0).pack(mav))
                            self.bad_sent += 1
                    self.link.send(self.enc.param_value(ev.param_id, vals[ev.param_id],
                                                        mavlink2.MAV_PARAM_TYPE_REAL32, 20, 0))
        assert len(names) == 5
        # like sitl-plant --lockstep: tick only once the companion says it is ACTIVE
        while monotonic() < end:
            got = self.link.recv(0.05)
            if got is not None and any(type(ev) is codec.Heartbeat
                                       and ev.system_status == mavlink2.MAV_STATE_ACTIVE
                                       for ev in self.dec.decode(got[0])):
                return
        raise AssertionError("the companion never said ACTIVE")

    def fly(self):
        for k in range(1, N_TICKS + 1):
            t_us = k * DT_US
            g, ub = _signal(k)
            tick = [self.enc.highres_imu(t_us, g, (0.0, 0.0, -9.81)),
                    self.enc.attitude(t_us // 1000, (0.0, 0.01, 0.0), g),
                    self.enc.actuator_control_target(t_us,
                                                     tuple(u / lim for u, lim in zip(ub, LIM)))]
            if self.hostile:
                b1, b2 = _bad_frames(k, t_us)
                self.quaternions += (b1[7] == mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION) \
                    + 2 * (b2[7] == mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION)
                self.link.send(b1)                                   # before the tick
                self.link.send(b"".join([tick[0], b2, tick[1], tick[2]]))  # inside it
                self.link.send(b2)                                   # and after it
                self.bad_sent += 3
            else:
                self.link.send(b"".join(tick))
            end = monotonic() + 2.0
            while monotonic() < end:
                got = self.link.recv(0.05)
                if got is None:
                    continue
                hit = False
                for ev in self.dec.decode(got[0]):
                    if type(ev) is codec.SetActuatorTarget:
                        self.answers.append((ev.time_usec, ev.torque_norm))
                        hit |= ev.time_usec == t_us
                if hit:
                    break
            else:
                raise AssertionError(f"no answer to tick {k}")


def _run(hostile, csv_path):
    sc = load_scenario("paper-load")
    link = UdpLink("udp:127.0.0.1:0")
    # with a CSV the companion also reads ATTITUDE (to log it)
    comp = Companion(link, law_for("l1", sc), sc.vehicle, quiet=True, out=lambda s: None,
                     csv_path=csv_path)
    veh = FakeVehicle(link.local_address[1], hostile)
    done = threading.Event()
    err = []

    def companion():
        try:
            comp.connect(10.0)
            comp.run(until=done.is_set)
        except Exception as exc:  # noqa: BLE001
            err.append(exc)

    th = threading.Thread(target=companion, daemon=True)
    th.start()
    try:
        veh.serve_connect()
        veh.fly()
    finally:
        done.set()
        th.join(10)
        comp.close()
        veh.link.close()
    assert not err, err
    return comp, veh


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile_companion")
    return _run(False, d / "clean.csv"), _run(True, d / "hostile.csv")


def test_bad_fields_in_every_field_read_never_change_what_the_companion_answers(runs):
    (c0, v0), (c1, v1) = runs
    assert c1.info.torque_limit_nm == LIM and c1.info.params_from_vehicle  # the genuine limits
    t0 = [t for t, _ in v0.answers]
    t1 = [t for t, _ in v1.answers]
    assert t0 == t1 == [k * DT_US for k in range(1, N_TICKS + 1)]   # no answer to a bad tick
    assert [u for _, u in v0.answers] == [u for _, u in v1.answers]  # bit for bit
    assert all(math.isfinite(x) and abs(x) <= 1.0 for _, u in v1.answers for x in u)
    assert c1.stats.ticks == c0.stats.ticks == N_TICKS and c1.stats.vehicle_restarts == 0
    assert max(abs(u[1]) for _, u in v1.answers) > 0.05                # u_a was working


def test_every_bad_frame_is_counted_under_its_reason(runs):
    (c0, _), (c1, v1) = runs
    assert c0.dec.drop_total() == 0
    d = c1.dec.drops
    assert d[codec.DROP_FIELD] > 0 and d[codec.DROP_TIME] > 0
    assert d["implausible_param"] == 3 * 3                   # -1, 0, 1e9 for each TRQ_LIM_*
    # every bad frame sent is a drop, but the quaternions, which the companion does not read
    assert c1.dec.drop_total() == v1.bad_sent - v1.quaternions
    assert c1.dec.ignored - c0.dec.ignored == v1.quaternions > 0


def test_the_companion_logs_the_same_ticks_with_the_same_values(runs, tmp_path_factory):
    (c0, _), (c1, _) = runs
    rows = []
    for c in (c0, c1):
        lines = open(c._csv_path).read().splitlines()
        head = lines[0].split(",")
        keep = [i for i, h in enumerate(head) if h != "latency_us"]
        rows.append([[ln.split(",")[i] for i in keep] for ln in lines[1:]])
    assert len(rows[0]) == N_TICKS and rows[0] == rows[1]
