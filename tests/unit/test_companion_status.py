"""The status line of ``mavaug connect`` (mavaug/companion/status.py ``status_line``) and where
it goes (mavaug/companion/console.py): what it says (the attitude, or the attitude error when a
reference is known, u_a in % of its limit, the counts by the summary's names), that a terminal
gets it redrawn in place while a pipe gets one line per period, and that the session takes the
reference from the vehicle's ATTITUDE_TARGET while it is fresh."""

from __future__ import annotations

import io
import math

import pytest

from mavaug.companion.console import ERASE_TO_EOL, Console
from mavaug.companion.status import StatusNumbers, status_line

pytestmark = pytest.mark.unit

_D = math.radians


def _numbers(**kw) -> StatusNumbers:
    base = dict(t_s=12.345, rate_hz=499.6, missed=0, engaged=True, gain=1.0,
                u_a_nm=(0.0, -0.1, 0.02), stale=False, fault_reason=None, vehicle_misses=0,
                stale_events=9, euler_rad=(_D(1.2), _D(-3.4), _D(90.0)),
                u_a_limit_nm=(1.5, 2.0, 0.5))
    base.update(kw)
    return StatusNumbers(**base)


def test_the_line_shows_the_attitude_labelled_as_such_u_a_in_percent_and_stale_events():
    line = status_line(_numbers(), 76.0, 120.4, {})
    assert line == ("mavaug: t=12.3 s  rate 500 Hz  p50/p99 76/120 us  att r+1.2 p-3.4 y+90.0 "
                    "deg  u_a r+0.0 p-5.0 y+4.0 %  engaged gain 1.00  stale events 9  drops 0")
    # 145 characters (the line before, without the attitude: 178 for the same numbers)
    assert len(line) < 150 and "missed" not in line        # missed ticks only when there are


def test_with_a_reference_the_line_shows_the_error_wrapped_to_180_degrees():
    line = status_line(_numbers(euler_ref_rad=(_D(0.0), _D(-3.0), _D(-170.0))), 1.0, 2.0, {})
    assert "att err r-1.2 p+0.4 y+100.0 deg" in line
    assert "att none" in status_line(_numbers(euler_rad=None), 1.0, 2.0, {})


def test_counts_flags_and_drops_by_their_names():
    line = status_line(_numbers(missed=3, vehicle_misses=2, stale=True, refused=True,
                                fault_reason="chatter", engaged=False, gain=0.25,
                                u_a_limit_nm=None), 1.0, 2.0, {"bad_crc": 4, "replay": 0},
                       "LOG STOPPED: disk full")
    assert "disengaged gain 0.25  STALE(vehicle refuses u_a)  FAULT(chatter)  LOG STOPPED: " \
           "disk full  stale events 9  missed ticks 3  vehicle misses 2  drops 4 (bad_crc 4)" \
           in line
    assert "u_a r+0.000 p-0.100 y+0.020 N m" in line      # no limit known: N m
    assert "stale events" not in status_line(_numbers(stale_events=None), 1.0, 2.0, {})


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_a_terminal_gets_the_line_redrawn_in_place_and_a_newline_before_a_message():
    out = _Tty()
    con = Console(out, width=40)
    assert con.tty
    con.status("mavaug: t=1.0 s  rate 500 Hz")
    con.status("mavaug: t=2.0 s  rate 500 Hz  and a tail beyond the width")
    con.message("mavaug: stop requested")
    con.status("mavaug: t=3.0 s")
    con.end()
    con.end()                                   # once only
    text = out.getvalue()
    assert text == ("\rmavaug: t=1.0 s  rate 500 Hz" + ERASE_TO_EOL
                    + "\rmavaug: t=2.0 s  rate 500 Hz  and a tai" + ERASE_TO_EOL
                    + "\nmavaug: stop requested\n"
                    + "\rmavaug: t=3.0 s" + ERASE_TO_EOL + "\n")
    assert len("mavaug: t=2.0 s  rate 500 Hz  and a tai") == 39   # the width less one: no wrap


def test_a_pipe_gets_one_line_per_status_period():
    out = io.StringIO()                         # isatty() is False
    con = Console(out)
    assert not con.tty
    con.status("mavaug: t=1.0 s")
    con.message("mavaug: note")
    con.status("mavaug: t=2.0 s")
    con.end()
    assert out.getvalue() == "mavaug: t=1.0 s\nmavaug: note\nmavaug: t=2.0 s\n"
    forced = io.StringIO()
    Console(forced, tty=True, width=80).status("x")
    assert forced.getvalue() == "\rx" + ERASE_TO_EOL


def _target(enc, q, mask=0) -> bytes:
    from mavaug.mavlink import codec
    frame = enc.pack(codec.MSG.MAVLink_attitude_target_message(10, mask, q, 0.0, 0.0, 0.0, 0.5))
    return frame         # the session decodes it


def test_the_session_shows_the_error_against_the_vehicles_attitude_target():
    from test_companion_session import GCS_ADDR, PLANT_ADDR, _session, _tick

    from mavaug.config import load_scenario
    from mavaug.mavlink import codec
    ses, _ = _session(load_scenario("paper-load"))
    ses.open(0.0)
    ses.receive(_tick(2000), PLANT_ADDR, 0.002)    # its ATTITUDE: pitch 0.01 rad
    assert ses._status_numbers(0.01).euler_ref_rad is None    # none known: the attitude shown
    half = math.radians(5.0) / 2.0                 # a pitch of 5 deg asked
    ses.receive(_target(codec.Encoder(*codec.GCS), (math.cos(half), 0.0, math.sin(half), 0.0)),
                GCS_ADDR, 0.003)
    assert ses._status_numbers(0.01).euler_ref_rad is None    # not the vehicle's: ignored
    ses.receive(_target(codec.Encoder(*codec.PLANT), (math.cos(half), 0.0, math.sin(half), 0.0)),
                PLANT_ADDR, 0.004)
    s = ses._status_numbers(0.5)
    assert s.euler_ref_rad == pytest.approx((0.0, math.radians(5.0), 0.0), abs=1e-6)
    assert "att err r+0.0 p+4.4 y+0.0 deg" in status_line(s, 1.0, 2.0, {})  # 5 - 0.573 deg
    assert ses._status_numbers(2.0).euler_ref_rad is None     # over 1 s old: no reference
    ses.receive(_target(codec.Encoder(*codec.PLANT), (1.0, 0.0, 0.0, 0.0), mask=128), PLANT_ADDR,
                2.1)
    assert ses._status_numbers(2.2).euler_ref_rad is None     # attitude ignored in the target


def test_a_link_that_drops_whole_ticks_evenly_counts_them_lost_for_the_too_slow_line():
    """A 57,600 baud pty passes one tick in 8.5: the stamps step 17 ms, the companion measures
    58.8 Hz and sees no gap, but SIM_RATE_HZ said 500 Hz; the ticks it promised and did not come
    are the lost ones (mavaug.companion.runner.Companion._lost_ticks)."""
    from types import SimpleNamespace

    from mavaug.companion.runner import Companion

    def lost(param_hz, rate_hz, missed):
        me = SimpleNamespace(session=SimpleNamespace(info=SimpleNamespace(rate_param_hz=param_hz)),
                             status_period_s=1.0)
        return Companion._lost_ticks(me, SimpleNamespace(missed=missed, rate_hz=rate_hz))

    assert lost(500.0, 58.8, 0) == 441
    assert lost(500.0, 58.8, 7) == 7            # gaps seen: those
    assert lost(500.0, 490.0, 0) == 0           # within the rate tolerance
    assert lost(None, 58.8, 0) == 0             # no SIM_RATE_HZ: nothing to go by
