"""Stock ground-station peers see the SITL as a vehicle: a pymavlink/mavutil process, MAVProxy.

The SITL runs until the test ends (the fixture stops it); each step waits for its event."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import PY, free_port, wait_for

pytestmark = pytest.mark.system

MAVUTIL_PEER = r'''
import json, os, sys
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil
m = mavutil.mavlink_connection("udpin:127.0.0.1:%d")
print("listening", file=sys.stderr, flush=True)
hb = m.wait_heartbeat(timeout=60)
att = m.recv_match(type="ATTITUDE", blocking=True, timeout=60)
print(json.dumps({"hb_type": hb.type, "hb_autopilot": hb.autopilot,
                  "src": [hb.get_srcSystem(), hb.get_srcComponent()],
                  "mavlink20": m.WIRE_PROTOCOL_VERSION == "2.0",
                  "pitch": att.pitch, "att_src": [att.get_srcSystem(), att.get_srcComponent()]}))
'''


def test_a_separate_mavutil_process_gets_wait_heartbeat_and_attitude(procs, tmp_path):
    port = free_port()
    script = tmp_path / "peer.py"
    script.write_text(MAVUTIL_PEER % port)
    peer = procs.start([PY, str(script)], "peer")
    wait_for(lambda: "listening" in peer.err, 60, what="the peer to bind its port")
    procs.plant("--realtime", "--scenario", "paper-load", "--duration", 3600,
                "--out", f"udpout:127.0.0.1:{port}")
    assert peer.wait(90) == 0, peer.err
    r = json.loads(peer.out)
    assert r["hb_type"] == 2 and r["hb_autopilot"] == 0       # MAV_TYPE_QUADROTOR, GENERIC
    assert r["src"] == [1, 1] and r["att_src"] == [1, 1] and r["mavlink20"]
    assert abs(r["pitch"]) < 1.0


_ATT = re.compile(r"ATTITUDE \{time_boot_ms : (\d+), roll : [-\d.e]+, pitch : ([-\d.e]+)")


def _attitude_in_a_30_deg_segment(mp, timeout_s: float = 60.0) -> dict:
    def ask():
        n = len(_ATT.findall(mp.out))
        mp.p.stdin.write(b"status ATTITUDE\n")
        mp.p.stdin.flush()
        wait_for(lambda: len(_ATT.findall(mp.out)) > n, 30, what="MAVProxy's ATTITUDE")
        ms, pitch = _ATT.findall(mp.out)[-1]
        return {"t_s": int(ms) / 1000.0, "pitch": float(pitch)}

    def in_segment(att):
        return 1.5 <= (att["t_s"] - 1.0) % 10.0 < 5.0 and att["t_s"] >= 1.0

    return wait_for(lambda: a if in_segment(a := ask()) else None, timeout_s, every=0.3,
                    what="an ATTITUDE inside a 30 deg segment of the reference")


def _mavproxy() -> str | None:
    p = Path(PY).parent / "mavproxy.py"
    return str(p) if p.exists() else shutil.which("mavproxy.py")


@pytest.mark.skipif(_mavproxy() is None, reason="MAVProxy (mavproxy.py) is not installed")
def test_mavproxy_connects_reads_the_attitude_and_the_parameters(procs, tmp_path):
    port = free_port()
    procs.plant("--realtime", "--scenario", "paper-load", "--duration", 3600,
                "--out", f"udpout:127.0.0.1:{port}")
    mp = procs.start([PY, _mavproxy(), "--master", f"udp:127.0.0.1:{port}",
                      "--state-basedir", str(tmp_path), "--default-modules", "param"],
                     "mavproxy", stdin=subprocess.PIPE)
    wait_for(lambda: "Detected vehicle 1:1" in mp.out, 60, what="MAVProxy to see the vehicle")
    wait_for(lambda: "Received 17 parameters" in mp.out, 60, what="the parameter download")
    mp.p.stdin.write(b"param show TRQ_LIM_P\n")
    mp.p.stdin.flush()
    wait_for(lambda: re.search(r"TRQ_LIM_P\s+2\.0", mp.out), 60, what="TRQ_LIM_P")
    # the attitude MAVProxy shows, read while the reference holds 30 deg (paper-load's pulse:
    # 30 deg on [1, 6) s, 0 on [6, 11) s, period 10 s) and the step is 1.5 s old: ask again
    # until the vehicle time it shows is there
    att = _attitude_in_a_30_deg_segment(mp)
    assert 0.1 < att["pitch"] < 0.7, att   # at (or near) the 30 deg = 0.52 rad reference
    mp.p.stdin.write(b"param set MAVAUG_D2 -12\n")
    mp.p.stdin.flush()
    wait_for(lambda: "PARAM_SET MAVAUG_D2 = -12" in procs.all[0].err, 60,
             what="the plant to take MAVProxy's param set")
