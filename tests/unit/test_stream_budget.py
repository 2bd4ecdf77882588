"""The byte budget of a slow link: the control pair always goes, the telemetry gets what is left."""

from __future__ import annotations

import pytest

from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.links.budget import TelemetryBudget, msgid_of

pytestmark = pytest.mark.unit

ENC = codec.Encoder(*codec.PLANT)


def _tick(k: int) -> list:
    t = 2000 * k
    return [ENC.highres_imu(t, (0.1, 0.2, 0.3), (0.0, 0.0, -9.8)),
            ENC.attitude(t // 1000, (0.0, 0.1, 0.0), (0.1, 0.2, 0.3)),
            ENC.attitude_quaternion(t // 1000, (1.0, 0.0, 0.0, 0.0), (0.1, 0.2, 0.3)),
            ENC.actuator_control_target(t, (0.1, -0.2, 0.0))]


def _run(capacity_bytes_s: float, seconds: float = 2.0):
    b = TelemetryBudget(capacity_bytes_s)
    sent = {mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU: 0, mavlink2.MAVLINK_MSG_ID_ATTITUDE: 0,
            mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0,
            mavlink2.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET: 0}
    nbytes = 0
    n = int(seconds * 500)
    for k in range(n):
        out = b.select(_tick(k), k * 0.002)
        nbytes += sum(map(len, out))
        for f in out:
            sent[msgid_of(f)] += 1
    return b, sent, nbytes / seconds, n


def test_at_921600_baud_the_pair_goes_every_tick_and_the_attitude_fills_the_rest():
    cap = 92160.0
    b, sent, rate, n = _run(cap)
    assert sent[mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU] == n
    assert sent[mavlink2.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET] == n
    att, att_q = mavlink2.MAVLINK_MSG_ID_ATTITUDE, mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
    extra = sent[att] + sent[att_q]
    assert 0 < extra < 2 * n  # some of it, not all: the four do not fit
    assert rate <= 0.85 * cap * 1.01  # the bucket's share of the line, and no more
    assert rate >= 0.85 * cap * 0.95  # and it is used
    assert b.skipped[att] + b.skipped[att_q] == 2 * n - extra
    assert "ATTITUDE" in b.text() and "%" in b.text()


def test_a_fast_link_sends_everything_and_a_slow_one_only_the_pair():
    _, sent, _, n = _run(1e7)
    assert all(v == n for v in sent.values())
    _, sent, _, n = _run(5760.0)  # 57600 baud: not even the pair fits; the budget never cuts it
    assert sent[mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU] == n
    assert sent[mavlink2.MAVLINK_MSG_ID_ATTITUDE] == 0
    assert sent[mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION] == 0


def test_charged_answers_leave_less_for_the_telemetry():
    b = TelemetryBudget(92160.0)
    for k in range(1000):
        b.charge(60, k * 0.002)  # 60 bytes of answers every tick besides the pair
        b.select(_tick(k), k * 0.002)
    plain, *_ = _run(92160.0)
    assert 0 < sum(b.sent.values()) < sum(plain.sent.values())


def test_msgid_of_reads_both_versions():
    assert msgid_of(_tick(1)[0]) == mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU
    v1 = bytes([0xFE, 9, 0, 1, 1, 0]) + bytes(11)
    assert msgid_of(v1) == 0
