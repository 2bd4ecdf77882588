"""Bad input to the two programs ends in one line and exit status 2, before any work starts.

Through the real command lines (the console scripts ``mavaug`` and ``sitl-plant`` beside
``sys.executable``): a config file at one of its limits (size, nesting, events, a long value, a
law number out of range), a float option that is NaN, inf or outside its range, an output path
that could not be written. Each must return (the subprocess deadline is 30 s; the times are in
``benchmarks/bench_bad_input.py``), with exit status 2, one line on stderr naming the option,
key or file, and no traceback.

Text from the wire is printed with its control characters escaped (``mavaug inject`` against a
vehicle that answers with an escape sequence), and a PARAM_SET with a NaN value is answered by
sitl-plant (PARAM_VALUE of the value held, STATUSTEXT "not finite").

The table of command lines is ``tests/support/bad_input.py``; the benchmark runs the same one.
"""

from __future__ import annotations

import signal
import subprocess
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from support.bad_input import (
    DEADLINE_S,
    ROOT,
    Case,
    cases,
    free_port,
    program,
    run,
    write_files,
)

from mavaug.mavlink.codec.peer_text import printable

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def bad_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad-input")
    write_files(d)
    return d


_IDS = [c.id for c in cases(Path("/ids-only"))]


@pytest.fixture(scope="module")
def refusals(bad_dir):
    """Every case's run, two at a time (each is its own process; a CPU each): id -> future of
    :func:`run`'s result."""
    with ThreadPoolExecutor(2) as pool:
        yield {c.id: pool.submit(run, c) for c in cases(bad_dir)}


@pytest.mark.parametrize("case_id", _IDS)
def test_bad_input_is_refused_in_one_line_with_exit_2(bad_dir, refusals, case_id):
    case = next(c for c in cases(bad_dir) if c.id == case_id)
    r, _ = refusals[case_id].result()
    err = r.stderr.strip()
    assert r.returncode == 2, (r.returncode, err[-2000:])
    assert "Traceback" not in r.stderr + r.stdout
    lines = err.splitlines()
    assert len(lines) == 1, err[-2000:]
    assert len(lines[0]) < 700
    for name in case.names:
        assert name in lines[0], (name, lines[0])


def test_a_refused_inject_sends_nothing(bad_dir):
    from mavaug.mavlink.links.udp import UdpLink
    port = free_port()
    with UdpLink(f"udp:127.0.0.1:{port}") as sink:
        for extra in (("--d", "nan"), ("--d", "inf"), ("--d", "1", "--for", "nan")):
            r, _ = run(Case("x", ("mavaug", "inject", "thrust-loss", "--motor", "2", *extra,
                                  f"udpout:127.0.0.1:{port}"), ()))
            assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert sink.recv(0.2) is None


def test_every_output_path_is_checked_before_the_run(bad_dir):
    out = bad_dir / "left.png"
    r, _ = run(Case("x", ("mavaug", "simulate", "paper-load", "--plot", out, "--log",
                          "/nonexistent/x.csv"), ()))
    assert r.returncode == 2
    # the plot's path passed its check (an empty file, written by the run), the log's did not
    assert out.exists() and out.stat().st_size == 0


# --------------------------------------------------------------------------------------------
# text from the wire


@pytest.mark.parametrize("text, shown", [
    ("plain", "plain"),
    ("\x1b[2J\x1b[31mred", "\\x1b[2J\\x1b[31mred"),
    ("a\nb\rc\td\\e\x00\x7f", "a\\nb\\rc\\td\\\\e\\x00\\x7f"),
    ("\u202eevil", "\\u202eevil"),
])
def test_printable_escapes_control_characters(text, shown):
    assert printable(text) == shown
    assert printable(text).isprintable()


def test_printable_cuts_long_text_after_a_whole_escape():
    assert printable("x" * 100, 10) == "x" * 10 + "... (100 characters)"
    assert printable("abc\x1b" * 10, 6) == "abc... (40 characters)"   # \x1b would not fit


class _FakeVehicle:
    """A vehicle on a bound UDP port that answers every PARAM_SET with the value 0 and a
    STATUSTEXT holding control characters."""

    TEXT = "\x1b[2J\x1b[31mPWNED\x07"

    def __init__(self):
        from mavaug.mavlink.links.udp import UdpLink
        self.port = free_port()
        self.link = UdpLink(f"udp:127.0.0.1:{self.port}")
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        from mavaug.mavlink import codec, mavlink2
        dec = codec.Decoder(codec.plant_allow_list())
        mav = mavlink2.MAVLink(None, *codec.PLANT)
        peer = None
        next_hb = 0.0
        while not self.stop.is_set():
            got = self.link.recv(0.05)
            if got is not None:
                data, peer = got
                for ev in dec.decode(data):
                    if type(ev) is codec.ParamSet:
                        for msg in (mavlink2.MAVLink_param_value_message(
                                        ev.param_id.encode(), 0.0, mavlink2.MAV_PARAM_TYPE_REAL32,
                                        1, 0),
                                    mavlink2.MAVLink_statustext_message(
                                        mavlink2.MAV_SEVERITY_ERROR, self.TEXT.encode())):
                            self.link.sendto(msg.pack(mav), peer)
            if peer is not None and time.monotonic() >= next_hb:
                hb = mavlink2.MAVLink_heartbeat_message(mavlink2.MAV_TYPE_QUADROTOR,
                                                        mavlink2.MAV_AUTOPILOT_GENERIC,
                                                        0, 0, 0, 3)
                self.link.sendto(hb.pack(mav), peer)
                next_hb = time.monotonic() + 0.2

    def close(self):
        self.stop.set()
        self.thread.join(5)
        self.link.close()


def test_inject_prints_the_vehicles_reason_with_control_characters_escaped():
    v = _FakeVehicle()
    try:
        r, _ = run(Case("x", ("mavaug", "inject", "load", "--arm", "3", "--mass", "2",
                              "--timeout", "10", f"udpout:127.0.0.1:{v.port}"), ()))
    finally:
        v.close()
    assert r.returncode == 1, r.stderr                       # refused: it holds 0, not 2
    out = r.stdout + r.stderr
    assert "\x1b" not in out and "\x07" not in out
    assert "REJECTED: \\x1b[2J\\x1b[31mPWNED\\x07" in r.stdout


def _texts_until(c, who, start: int, want: str, timeout_s: float = DEADLINE_S) -> list[str]:
    """``c``'s STATUSTEXTs from ``who`` since index ``start``, polled until one holds ``want``
    (or ``timeout_s`` passes)."""
    end = time.monotonic() + timeout_s
    texts = c.texts_from(who, start)
    while not any(want in t for t in texts) and time.monotonic() < end:
        c.poll(0.02)
        texts = c.texts_from(who, start)
    return texts


def test_a_nan_param_set_is_answered_and_a_bad_name_logged_escaped():
    from mavaug.mavlink import codec, mavlink2
    from mavaug.mavlink.links.client import GcsClient
    port = free_port()
    plant = subprocess.Popen(program("sitl-plant") + ["--realtime", "--duration", "600", "--out",
                                                       f"udp:127.0.0.1:{port}"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                             cwd=ROOT)
    try:
        with GcsClient(f"udpout:127.0.0.1:{port}") as c:
            c.wait_heartbeat(timeout_s=DEADLINE_S)
            mav = mavlink2.MAVLink(None, *codec.GCS)   # our encoder refuses NaN: pymavlink's own
            frame = mavlink2.MAVLink_param_set_message(*codec.PLANT, b"MAVAUG_D1", float("nan"),
                                                       mavlink2.MAV_PARAM_TYPE_REAL32).pack(mav)
            n0 = len(c.statustexts)
            pv = None
            end = time.monotonic() + DEADLINE_S
            while pv is None and time.monotonic() < end:
                c.link.send(frame)                           # again each 0.5 s until answered
                resend = time.monotonic() + 0.5
                while pv is None and time.monotonic() < resend:
                    pv = next((e for e in c.poll(0.02) if type(e) is codec.ParamValue
                               and e.param_id == "MAVAUG_D1"), None)
            assert pv is not None, "no PARAM_VALUE for a NaN PARAM_SET"
            assert pv.value == 0.0                           # the value held
            texts = _texts_until(c, codec.PLANT, n0, "MAVAUG_D1=nan rejected: not finite")
            assert any("MAVAUG_D1=nan rejected: not finite" in t for t in texts), texts
            evil = mavlink2.MAVLink_param_set_message(*codec.PLANT, b"\x1b[2J\x1b]0;x\x07", 1.0,
                                                      mavlink2.MAV_PARAM_TYPE_REAL32).pack(mav)
            n1 = len(c.statustexts)
            c.link.send(evil)
            # its STATUSTEXT answer: the plant has handled (and logged) it
            _texts_until(c, codec.PLANT, n1, "rejected: unknown parameter")
    finally:
        plant.send_signal(signal.SIGINT)
        try:
            _, err = plant.communicate(timeout=DEADLINE_S)
        except subprocess.TimeoutExpired:
            plant.kill()
            _, err = plant.communicate()
    assert "PARAM_SET MAVAUG_D1=nan rejected: not finite" in err, err[-2000:]
    assert "\\x1b[2J\\x1b]0;x\\x07 rejected: unknown parameter" in err, err[-2000:]
    assert "\x1b" not in err and "\x07" not in err
