"""One companion at a time, a bound on a spoofed u_a, and signed frames in their sending order:
the vehicle's session (sitl_plant/session.py) without a socket.

Peers are (link, address) tokens as the endpoint passes them; frames the session sends are
decoded with the codec, as the companion would.
"""

from __future__ import annotations

import pytest

from mavaug.companion import session as companion_session
from mavaug.mavlink import codec
from mavaug.mavlink.codec import signing
from sitl_plant import session as plant_session
from sitl_plant.session import HELD_BY, EndpointConfig, Others, PlantSession

pytestmark = pytest.mark.unit

A = ("udp", ("127.0.0.1", 40001))      # the first companion
B = ("udp", ("127.0.0.1", 40002))      # a second one (or a spoofer with the same identity)
KEY = bytes(range(32))


def _session(lockstep=False, signing=None, **kw):
    from mavaug.config import load_scenario
    from sitl_plant.sim import Plant
    lines = []
    s = PlantSession(Plant(load_scenario("paper-load").vehicle),
                     EndpointConfig(lockstep=lockstep, **kw), signing=signing, log=lines.append)
    return s, lines


def _u_a(t_us, u):
    return codec.SetActuatorTarget(*codec.COMPANION, t_us, *codec.PLANT, u), b""


def _texts(sends, to) -> list:
    dec = codec.Decoder(codec.AllowList([codec.PLANT]))
    return [ev.text for snd in sends if snd.to == to for ev in dec.decode(b"".join(snd.frames))
            if type(ev) is codec.StatusText]


def _tick(s, now, items_by_peer=()):
    s.begin_tick(now)
    out = []
    for peer, items in items_by_peer:
        out += s.on_samples(peer, items, now)
    return s.end_tick(now), out


def test_the_first_companion_holds_the_vehicle_and_a_second_is_refused_and_named():
    s, lines = _session(ua_slew_frac_per_s=1e12)
    dt = s.plant.dt_s
    res, _ = _tick(s, 0.0, [(A, [_u_a(0, (0.1, 0.0, 0.0))])])
    assert s.holder == A and res.u_a_applied
    # B answers the same tick with another u_a: dropped, told who holds, the others told of B
    s.begin_tick(dt)
    t = s.t_us
    out = s.on_samples(B, [_u_a(t, (-0.9, 0.0, 0.0))], dt)
    assert _texts(out, B) == [f"{HELD_BY}127.0.0.1:40001"]
    assert _texts(out, Others(B)) == ["other companion at 127.0.0.1:40002 refused"]
    s.on_samples(A, [_u_a(t, (0.1, 0.0, 0.0))], dt)
    res = s.end_tick(dt)
    assert res.u_a_nm[0] == pytest.approx(0.1 * s.lim[0])
    assert s.stats.other_companions == {"127.0.0.1:40002": 1}
    assert s.stats.drops["other_companion"] == 1
    assert any("another companion at 127.0.0.1:40002" in ln for ln in lines)
    # B again within 0.25 s: counted, not told again; the per-tick stream stays with A
    sends = s.begin_tick(2 * dt)
    assert s.on_samples(B, [_u_a(s.t_us, (-0.9, 0.0, 0.0))], 2 * dt) == []
    out = s.on_samples(B, [(codec.Heartbeat(*codec.COMPANION, 18, 8, 0, 0, 4), b"")], 0.3)
    assert _texts(out, B) == [f"{HELD_BY}127.0.0.1:40001"] and _texts(out, Others(B)) == []
    assert s.stats.other_companions["127.0.0.1:40002"] == 3
    assert sends[0].to == A
    s.end_tick(2 * dt)
    # A silent for more than ua_timeout_s (20 ms: 10 ticks) of vehicle time: B takes over
    k = 3
    while s.t_us <= 0.02e6 + t:
        _tick(s, k * dt)
        k += 1
    res, out = _tick(s, k * dt, [(B, [_u_a(int(round(k * dt * 1e6)), (-0.2, 0.0, 0.0))])])
    assert s.holder == B and res.u_a_applied and res.u_a_nm[0] == pytest.approx(-0.2 * s.lim[0])
    assert any("silent" in ln for ln in lines)


def test_the_companions_line_names_the_holder_and_it_does_not_engage():
    from test_companion_session import PLANT_ADDR, _session as comp_session  # noqa: F401
    from mavaug.config import load_scenario
    assert companion_session.HELD_BY == plant_session.HELD_BY
    ses, _ = comp_session(load_scenario("paper-load"))
    enc = codec.Encoder(*codec.PLANT)
    ses.receive(enc.statustext(4, f"{HELD_BY}127.0.0.1:40001"), PLANT_ADDR, 1.0)
    assert ses.notes == ["mavaug: another companion (127.0.0.1:40001) holds the vehicle; "
                         "not engaging"]
    assert ses.done and ses.held_by == "127.0.0.1:40001"


def test_a_spoofed_u_a_moves_the_applied_u_a_by_at_most_the_tracking_bound_per_tick():
    """The attack: u_a at -1.372 N m is tracked; a frame of the companion's identity, stamped
    with the current tick, asks +2.0 N m. From another address it is dropped; from the pinned
    address (spoofed source) the applied u_a moves by at most 5 % of the limit a tick."""
    s, _ = _session()
    dt = s.plant.dt_s
    lim = s.lim[0]
    good = (-1.372 / lim, 0.0, 0.0)
    k = 0
    while not s.guard.tracking or k < 200:          # the resume ramp, then tracking
        _tick(s, k * dt, [(A, [_u_a(int(round(k * dt * 1e6)), good)])])
        k += 1
    step_nm = 25.0 * lim * dt                        # ua_track_frac_per_s x T x dt
    assert step_nm == pytest.approx(0.05 * lim)
    prev = s.guard.applied_nm[0]
    assert prev == pytest.approx(-1.372, abs=1e-5)
    spoof = (2.0 / lim, 0.0, 0.0)
    for _ in range(5):                               # another address: never flies
        t = int(round(k * dt * 1e6))
        res, _ = _tick(s, k * dt, [(B, [_u_a(t, spoof)]), (A, [_u_a(t, good)])])
        assert res.u_a_nm[0] == pytest.approx(-1.372, abs=1e-5)
        k += 1
    steps = []
    for _ in range(10):                              # the pinned address: bounded per tick
        res, _ = _tick(s, k * dt, [(A, [_u_a(int(round(k * dt * 1e6)), spoof)])])
        steps.append(res.u_a_nm[0] - prev)
        prev = res.u_a_nm[0]
        k += 1
    assert max(abs(x) for x in steps) <= step_nm * (1 + 1e-9)
    assert steps[0] == pytest.approx(step_nm)
    assert s.stats.ua_track_limited_ticks == 10
    assert s.guard.tracking


def test_signed_ticks_arrive_in_stamp_order_so_none_is_lost_to_replay():
    """16 s of signed ticks (HEARTBEAT and SYS_STATUS once a second among them): every frame
    is signed in the order it is sent, so the receiving verifier refuses none as a replay."""
    signed = signing.Signing(signing.Signer(KEY, 0, signing.TimestampClock(None)),
                             signing.Verifier(KEY))
    s, _ = _session(lockstep=False, signing=signed, gcs_stream_hz=0.0, servo_rate_hz=0.0)
    dec = codec.Decoder(codec.companion_allow_list(ground=[]),
                        wanted=(codec.MSG.MAVLINK_MSG_ID_HIGHRES_IMU,
                                codec.MSG.MAVLINK_MSG_ID_HEARTBEAT),
                        verifier=signing.Verifier(KEY))
    dt = s.plant.dt_s
    n = int(round(16.0 / dt))
    imu = hb = 0
    for k in range(n):
        now = k * dt
        for snd in s.begin_tick(now):
            for ev in dec.decode(b"".join(snd.frames)):
                if type(ev) is codec.Imu:
                    imu += 1
                elif type(ev) is codec.Heartbeat:
                    hb += 1
        s.plant.advance((0.0, 0.0, 0.0))            # the session's end_tick, without u_a
    assert dec.drops.get("replay", 0) == 0 and sum(dec.drops.values()) == 0
    assert imu == n and hb == 16
