"""A ground station reads the companion's parameters through the vehicle: ``sitl-plant`` and
``mavaug connect`` as real processes, a stock pymavlink client on the vehicle's ground port
asking 1/191 (docs/MAVLINK.md, "Companion parameters"). It gets every MAVAUG_ parameter of the
law with the law file's value, and a PARAM_SET of one is refused (the value unchanged, a
STATUSTEXT, a line in mavaug's output). The status lines show the attitude."""

from __future__ import annotations

import math
import time

import pytest
from conftest import free_port, wait_for

from mavaug.companion import params
from mavaug.config import law_for, load_vehicle
from mavaug.mavlink import mavlink2  # noqa: F401  (MAVLINK20 before pymavlink's mavutil)

pytestmark = pytest.mark.system

COMPANION = (1, 191)


def _collect(conn, want: int, deadline_s: float, ask) -> dict:
    """PARAM_VALUE from the companion by name, asking again every 0.5 s (UDP) until ``want``
    names came."""
    got: dict = {}
    end = time.monotonic() + deadline_s
    next_ask = 0.0
    while len(got) < want and time.monotonic() < end:
        if time.monotonic() >= next_ask:
            conn.mav.heartbeat_send(6, 8, 0, 0, 4)      # GCS, INVALID autopilot, ACTIVE
            ask()
            next_ask = time.monotonic() + 0.5
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
        if m is not None and (m.get_srcSystem(), m.get_srcComponent()) == COMPANION:
            got[m.param_id] = m
    return got


def _texts(conn, seconds: float) -> list:
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        m = conn.recv_match(type=["STATUSTEXT", "PARAM_VALUE"], blocking=True, timeout=0.2)
        if m is not None and (m.get_srcSystem(), m.get_srcComponent()) == COMPANION:
            out.append(m)
            if m.get_type() == "PARAM_VALUE":
                return out
    return out


def test_a_ground_station_lists_the_companions_gains_and_cannot_set_them(procs):
    from pymavlink import mavutil  # after mavlink2 above has set MAVLINK20
    p_comp, p_gcs = free_port(), free_port()
    procs.plant("--realtime", "--out", f"udpout:127.0.0.1:{p_comp}",
                "--out", f"udp:127.0.0.1:{p_gcs}", "--quiet")          # until stopped
    m = procs.mavaug("connect", f"udp:127.0.0.1:{p_comp}", "--law", "l1", "--status-period", 0.25)
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{p_gcs}", source_system=255,
                                      source_component=190)
    try:
        # a status line: the companion runs (the vehicle relays to it once it has heard it)
        wait_for(lambda: any(ln.startswith("mavaug: t=") and " att " in ln
                             for ln in m.out.splitlines()), 60, what="a status line")
        rows = params.values(law_for("l1"), load_vehicle("vehicle"))   # the companion's: 500 Hz
        got = _collect(conn, len(rows), 30.0, lambda: conn.mav.param_request_list_send(1, 191))
        assert sorted(got) == sorted(r.name for r, _ in rows), sorted(got)
        for i, (r, v) in enumerate(rows):
            g = got[r.name]
            assert math.isclose(g.param_value, v, rel_tol=1e-6, abs_tol=1e-9), (r.name, g, v)
            assert (g.param_index, g.param_count) == (i, len(rows)), r.name
        assert 15.0 < got["MAVAUG_L1_K"].param_value < 40.0        # K, 1/s (about 20 here)
        # a PARAM_SET of a read-only gain: refused, the value unchanged
        conn.mav.param_set_send(1, 191, b"MAVAUG_L1_K_XACT", 2.0,
                                mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        answers = _texts(conn, 20.0)
        texts = [a.text for a in answers if a.get_type() == "STATUSTEXT"]
        assert "MAVAUG_L1_K_XACT=2 rejected: read-only" in texts, answers
        assert answers[-1].get_type() == "PARAM_VALUE"
        assert math.isclose(answers[-1].param_value, law_for("l1").law.k_filter_x_act,
                            rel_tol=1e-6)
        wait_for(lambda: "PARAM_SET MAVAUG_L1_K_XACT = 2 refused" in m.out, 30,
                 what="mavaug's line for the refusal")
    finally:
        conn.close()        # the processes are stopped by the fixture (a clean stop: elsewhere)
