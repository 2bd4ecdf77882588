"""Signing attacks that a key file, a restart or a key holder could make work, and the rules that
stop them: a frame accepted before a restart (clean or a crash) is a replay after it; a
timestamp far ahead of the wall clock is refused and one a little ahead locks no genuine sender
out; a flood of valid-signature streams cannot evict the wire identities' streams; a key file
that is a FIFO, a device, a directory or too large is one clear error at once, and a key file
others may read is a warning."""

from __future__ import annotations

import json
import os
import stat
import threading
import warnings

import pytest
from support import fuzz

from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.codec import signing

pytestmark = pytest.mark.integration

KEY = bytes(range(1, 33))
U = signing.UNITS_PER_S
TICK = U // 500                  # one control period at 500 Hz, in signing units
ADDED = {}                       # (ident, link) -> the time_usec of the next frame


def signed(ts: int, ident=codec.COMPANION, link: int = 0, key: bytes = KEY) -> bytes:
    """A frame from ``ident`` on ``link`` signed with ``key`` at timestamp ``ts``: u_a from the
    companion, a PARAM_REQUEST_READ from anyone else (time stamps in it always increase)."""
    e = codec.Encoder(*ident)
    n = ADDED[(ident, link)] = ADDED.get((ident, link), 0) + 1
    f = (e.set_actuator_control_target(1000 * n, (0.1, 0.0, 0.0)) if ident == codec.COMPANION
         else e.param_request_read(codec.PLANT, "TRQ_LIM_P"))
    msgid = f[7] | (f[8] << 8) | (f[9] << 16)
    return signing.sign_frame(f, mavlink2.mavlink_map[msgid].crc_extra, key, link, ts)


class Wall:
    """A wall clock the test moves (signing units)."""

    def __init__(self):
        self.t = signing.wall_timestamp()

    def __call__(self) -> int:
        return self.t


def plant(wall=None, **kw) -> codec.Decoder:
    kw.setdefault("reserved", signing.RESERVED_IDENTITIES)
    return fuzz.target_decoder("plant",
                               signing.Verifier(KEY, wall=wall or signing.wall_timestamp, **kw))


def key_file(tmp_path, name="k.key", mode=0o600):
    p = tmp_path / name
    p.write_bytes(KEY)
    p.chmod(mode)
    return p


# --------------------------------------------------------------------------------------------
# replays across restarts


def test_a_frame_accepted_before_a_clean_restart_is_a_replay_after_it(tmp_path):
    k = key_file(tmp_path)
    gcs = codec.Encoder(*codec.GCS, signer=signing.Signer(KEY, 0))
    recorded = gcs.param_set(codec.PLANT, "MAVAUG_D2", -12.0)
    s1 = signing.from_key_file(k, *codec.PLANT, reserved=signing.RESERVED_IDENTITIES)
    d1 = fuzz.target_decoder("plant", s1.verifier)
    assert len(d1.decode(recorded)) == 1
    s1.close()
    state = json.loads((tmp_path / "k.key.rx-1-1").read_text())
    assert state["clean"] is True and [r[:3] for r in state["streams"]] == [[0, 255, 190]]
    s2 = signing.from_key_file(k, *codec.PLANT, reserved=signing.RESERVED_IDENTITIES)
    d2 = fuzz.target_decoder("plant", s2.verifier)
    assert d2.decode(recorded) == [] and d2.drops == {signing.DROP_REPLAY: 1}
    assert len(d2.decode(gcs.param_set(codec.PLANT, "MAVAUG_D2", 0.0))) == 1   # the GCS goes on
    s2.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k.key", "k.key.rx-1-1",
                                                          "k.key.ts-1-1-0"]   # no temporary


def test_no_frame_accepted_before_a_crash_is_accepted_after_it(tmp_path):
    wall = Wall()
    state = tmp_path / "rx"
    v = signing.Verifier(KEY, wall=wall, state_path=state, reserved=signing.RESERVED_IDENTITIES)
    dec = fuzz.target_decoder("plant", v)
    recorded = []
    for _ in range(5000):                  # 10 s at 500 Hz, a GCS command every 0.2 s
        wall.t += TICK
        recorded.append(signed(wall.t))
        if len(recorded) % 100 == 0:
            recorded.append(signed(wall.t, codec.GCS))
    assert sum(len(dec.decode(f)) for f in recorded) == len(recorded)
    writes = v.persists
    assert 20 <= writes <= 1 + 10 / 0.5 + 2   # one at start, then one per 0.5 s of timestamps
    # the process dies: no close(); a new one starts from what was written
    v2 = signing.Verifier(KEY, wall=wall, state_path=state, reserved=signing.RESERVED_IDENTITIES)
    d2 = fuzz.target_decoder("plant", v2)
    assert all(d2.decode(f) == [] for f in recorded)
    assert d2.drops[signing.DROP_REPLAY] == len(recorded)
    # the genuine sender is accepted again at most persist_s (0.5 s) after its last frame
    first = None
    for k in range(1, 2000):
        wall.t += TICK
        if d2.decode(signed(wall.t)) and first is None:
            first = k
    assert first is not None and first * TICK <= U // 2 + TICK
    # and so is a stream the file did not know (it waits for the newest mark + 0.5 s too)
    assert d2.decode(signed(wall.t, (245, 17)))


def test_crash_after_crash_does_not_push_the_floor_ahead_of_the_clock(tmp_path):
    wall = Wall()
    state = tmp_path / "rx"
    v = signing.Verifier(KEY, wall=wall, state_path=state)
    fuzz.target_decoder("plant", v).decode(signed(wall.t))
    floors = []
    for _ in range(10):                    # ten crashes in a row, nothing heard in between
        v = signing.Verifier(KEY, wall=wall, state_path=state)
        floors.append(v.streams[(0, 1, 191)][0])
    assert floors == [floors[0]] * 10 and floors[0] == wall.t + U // 2
    v.close()                              # a clean exit keeps the crash floor
    v = signing.Verifier(KEY, wall=wall, state_path=state)
    assert v.streams[(0, 1, 191)][0] == wall.t + U // 2


def test_a_bad_receiver_state_file_is_a_clear_error(tmp_path):
    p = tmp_path / "rx"
    p.write_text('{"format": "something else"}')
    with pytest.raises(signing.SigningKeyError, match="not a receiver state"):
        signing.Verifier(KEY, state_path=p)
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(signing.SigningKeyError, match="is a FIFO"):
        signing.Verifier(KEY, state_path=tmp_path / "fifo")
    with pytest.raises(signing.SigningKeyError, match="cannot be written"):
        signing.Verifier(KEY, state_path=tmp_path / "no-such-dir" / "rx")


# --------------------------------------------------------------------------------------------
# timestamps ahead of the wall clock


@pytest.mark.parametrize("ahead", [signing.MAX_TIMESTAMP, 61 * U, 3 * U])
def test_a_frame_far_ahead_is_refused_and_the_genuine_stream_goes_on(ahead):
    wall = Wall()
    dec = plant(wall)
    assert dec.decode(signed(wall.t))
    ts = ahead if ahead == signing.MAX_TIMESTAMP else wall.t + ahead
    for _ in range(100):
        assert dec.decode(signed(ts)) == []
    assert dec.drops == {signing.DROP_FUTURE: 100}
    ok = 0
    for _ in range(500):
        wall.t += TICK
        ok += len(dec.decode(signed(wall.t)))
    assert ok == 500


def test_a_frame_1_5_s_ahead_is_accepted_once_and_locks_nobody_out():
    wall = Wall()
    dec = plant(wall)
    assert dec.decode(signed(wall.t))
    ahead = signed(wall.t + 3 * U // 2)    # a key holder's, on the companion's stream
    assert dec.decode(ahead)
    ok = 0
    for _ in range(5000):                  # 10 s: the genuine sender passes the ahead frame
        wall.t += TICK
        ok += len(dec.decode(signed(wall.t)))
        assert dec.decode(ahead) == []      # and the ahead frame stays a replay
    # one genuine frame is refused: the one at the ahead frame's very timestamp (1.5 s is a whole
    # number of ticks here), which cannot be told from a replay of it
    assert ok == 4999 and dec.drops == {signing.DROP_REPLAY: 5001}


@pytest.mark.parametrize("every_s, n", [(0.5, 10), (0.25, 40), (0.05, 200)])
def test_ahead_frames_every_fraction_of_a_second_cost_the_genuine_sender_little(every_s, n):
    wall = Wall()
    dec = plant(wall)
    ahead, ok, ticks = [], 0, 0
    step = int(every_s * U) // TICK
    for k in range(10_000):                # 20 s at 500 Hz
        wall.t += TICK
        if k % step == 0 and len(ahead) < n:  # a key holder, 1.5 s (and 30 us, off ticks) ahead
            ahead.append(signed(wall.t + 3 * U // 2 + 3))
            assert dec.decode(ahead[-1])
        ok += len(dec.decode(signed(wall.t)))
        ticks += 1
    assert all(dec.decode(f) == [] for f in ahead)
    # up to 16 runs ahead of the sender at once (1.5 s / every_s): nothing is lost; beyond,
    # the closest runs are joined and their gaps lost
    lost = ticks - ok
    live = 1.5 / every_s
    assert lost == 0 if live <= 16 else 0 < lost * TICK <= (n - 16) * int(every_s * U) + n * TICK


def test_a_frame_within_the_tolerance_locks_the_genuine_sender_out_for_less_than_it():
    wall = Wall()
    dec = plant(wall)
    assert dec.decode(signed(wall.t))
    t_ahead = wall.t + U // 2
    assert dec.decode(signed(t_ahead))      # 0.5 s ahead: an ordinary frame, the floor rises
    refused = accepted_from = None
    for k in range(1, 1000):
        wall.t += TICK
        if dec.decode(signed(wall.t)):
            accepted_from = accepted_from or k
        else:
            refused = k
    assert refused * TICK <= U // 2 < accepted_from * TICK <= U // 2 + TICK


@pytest.mark.parametrize("ahead_s", [59.0, 20.0, 1.9])
def test_a_key_holders_frame_far_ahead_then_a_restart_locks_out_for_at_most_2_s(tmp_path, ahead_s):
    """The attack: a right-key frame ahead_s ahead of the clock, as the companion, then the
    vehicle restarts. Beyond MAX_FUTURE_S it is dropped and moves no mark; within it the mark it
    leaves costs the genuine sender less than MAX_FUTURE_S after the restart."""
    wall = Wall()
    state = tmp_path / "rx"
    dec = plant(wall, state_path=state)
    assert dec.decode(signed(wall.t))
    assert bool(dec.decode(signed(wall.t + int(ahead_s * U)))) == (ahead_s < signing.MAX_FUTURE_S)
    for _ in range(50):
        wall.t += TICK
        assert dec.decode(signed(wall.t))
    dec.verifier.close()                     # the vehicle restarts (a clean exit)
    d2 = plant(wall, state_path=state)
    first = None
    for k in range(1, 5 * 500):
        wall.t += TICK
        if d2.decode(signed(wall.t)) and first is None:
            first = k
    assert first is not None and first * TICK <= 2 * U
    assert signing.MAX_FUTURE_S == 2.0


def test_a_sender_with_a_fast_clock_keeps_working_and_its_frames_stay_replays(tmp_path):
    wall = Wall()
    state = tmp_path / "rx"
    dec = plant(wall, state_path=state)
    frames = []
    for _ in range(2000):
        wall.t += TICK
        frames.append(signed(wall.t + 3 * U // 2))  # 1.5 s fast
    assert sum(len(dec.decode(f)) for f in frames) == 2000
    assert all(dec.decode(f) == [] for f in frames)
    dec.verifier.close()
    d2 = plant(wall, state_path=state)
    assert all(d2.decode(f) == [] for f in frames)
    assert d2.decode(signed(wall.t + 3 * U // 2 + TICK))


# --------------------------------------------------------------------------------------------
# the stream table under a key holder's flood


def test_a_flood_of_1000_new_streams_does_not_evict_the_wire_identities():
    wall = Wall()
    dec = plant(wall)
    old_u_a = signed(wall.t)
    assert dec.decode(old_u_a) and dec.decode(signed(wall.t, codec.GCS))
    n = 0
    for comp in (1, 2, 3, 4):              # (255, c) are allowed ground stations, not reserved
        for link in range(250):
            wall.t += 1
            n += len(dec.decode(signed(wall.t + U // 2, (255, comp), link)))  # 0.5 s ahead
    v = dec.verifier
    assert n == 1000 and len(v.streams) == 64 and v.evicted == 1000 - 62
    assert (0, 1, 191) in v.streams and (0, 255, 190) in v.streams
    wall.t += TICK
    assert dec.decode(signed(wall.t)) and dec.decode(signed(wall.t, codec.GCS))
    assert dec.decode(old_u_a) == [] and dec.drops[signing.DROP_REPLAY] == 1
    # a new stream of a reserved identity is not refused by the flood's evicted timestamps;
    # a new unreserved one is, until the wall clock passes them
    assert dec.decode(signed(wall.t, codec.GCS, link=5))
    assert dec.decode(signed(wall.t, (255, 9), link=5)) == []
    assert dec.drops[signing.DROP_OLD_STREAM] == 1
    # without reservation the same flood evicts the companion's stream
    plain = plant(Wall(), reserved=())
    plain.decode(signed(plain.verifier._wall()))
    for link in range(100):
        plain.decode(signed(plain.verifier._wall() + 1 + link, (255, 1), link))
    assert (0, 1, 191) not in plain.verifier.streams


def test_a_reserved_identity_keeps_a_few_streams_then_its_others_are_ordinary():
    wall = Wall()
    dec = plant(wall, links_per_reserved=4)
    for link in range(10):
        wall.t += 1
        assert dec.decode(signed(wall.t, codec.GCS, link))
    prot = [k for k, st in dec.verifier.streams.items() if st[4]]
    assert prot == [(link, 255, 190) for link in range(4)]
    with pytest.raises(ValueError, match="leave room"):
        signing.Verifier(KEY, reserved=signing.RESERVED_IDENTITIES, links_per_reserved=16)


# --------------------------------------------------------------------------------------------
# key files


def _within_a_second(fn, limit_s: float = 1.0):
    """fn()'s exception (or None), and that it came within ``limit_s`` (a second)."""
    out = {}

    def run():
        try:
            fn()
        except BaseException as exc:  # noqa: B036 - the test looks at whatever it was
            out["exc"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(limit_s)
    assert not t.is_alive(), f"no answer within {limit_s} s"
    return out.get("exc")


@pytest.mark.parametrize("kind, why", [("fifo", "is a FIFO"), ("zero", "is a character device"),
                                       ("dir", "is a directory"), ("big", "300 bytes, larger")])
def test_a_key_file_that_is_no_key_is_one_clear_error_at_once(tmp_path, kind, why):
    p = {"fifo": tmp_path / "fifo", "zero": "/dev/zero", "dir": tmp_path,
         "big": tmp_path / "big"}[kind]
    if kind == "fifo":
        os.mkfifo(p)
    if kind == "big":
        p.write_bytes(KEY * 9 + KEY[:12])
        p.chmod(0o600)
    exc = _within_a_second(lambda: signing.load_key(p))
    assert isinstance(exc, signing.SigningKeyError), repr(exc)
    msg = str(exc)
    assert msg.startswith(f"signing key file {p}: ") and why in msg and "\n" not in msg
    assert KEY.hex() not in msg and repr(KEY) not in msg


def test_a_key_file_others_may_read_is_a_warning_and_a_private_one_is_not(tmp_path):
    loose = key_file(tmp_path, "loose.key", 0o644)
    got = []
    assert signing.load_key(loose, on_warning=got.append) == KEY
    assert got == [f"signing key file {loose}: mode 0644 lets its group or others read or write "
                   "it (chmod 600 it)"]
    with pytest.warns(signing.KeyFileWarning, match="mode 0644"):
        signing.load_key(loose)
    s = signing.from_key_file(loose, *codec.GCS)
    assert s.warnings == got
    s.close()
    tight = key_file(tmp_path, "tight.key", 0o600)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert signing.load_key(tight) == KEY
    assert stat.S_IMODE(tight.stat().st_mode) == 0o600


def test_the_cli_tools_print_the_warning_and_refuse_a_fifo_at_once(tmp_path):
    from click.testing import CliRunner

    from mavaug.cli import main
    os.mkfifo(tmp_path / "fifo")
    r = _run(CliRunner(), main, ["engage", "--signing-key", str(tmp_path / "fifo"),
                                 "udpout:127.0.0.1:9"])
    assert r.exit_code == 2 and f"signing key file {tmp_path / 'fifo'}: is a FIFO" in r.output
    loose = key_file(tmp_path, "loose.key", 0o640)
    r = _run(CliRunner(), main, ["engage", "--timeout", "0.2", "--signing-key", str(loose),
                                 "udpout:127.0.0.1:9"])
    assert f"mavaug: warning: signing key file {loose}: mode 0640" in r.output


def _run(runner, cmd, argv):
    box = {}
    # a whole command, with a 0.2 s wait for a heartbeat: 5 s on a loaded machine
    exc = _within_a_second(lambda: box.setdefault("r", runner.invoke(cmd, argv)), 5.0)
    assert exc is None, exc
    return box["r"]
