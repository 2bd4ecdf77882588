"""Stock ground-station peers see the SITL as a vehicle: a pymavlink/mavutil process, MAVProxy."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from conftest import PY, free_port, wait_for

MAVUTIL_PEER = r'''
import json, os, sys
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil
m = mavutil.mavlink_connection("udpin:127.0.0.1:%d")
hb = m.wait_heartbeat(timeout=20)
att = m.recv_match(type="ATTITUDE", blocking=True, timeout=20)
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
    time.sleep(0.3)
    procs.plant("--realtime", "--scenario", "paper-load", "--duration", 10,
                "--out", f"udpout:127.0.0.1:{port}")
    assert peer.wait(40) == 0, peer.err
    r = json.loads(peer.out)
    assert r["hb_type"] == 2 and r["hb_autopilot"] == 0       # MAV_TYPE_QUADROTOR, GENERIC
    assert r["src"] == [1, 1] and r["att_src"] == [1, 1] and r["mavlink20"]
    assert abs(r["pitch"]) < 1.0


def _mavproxy() -> str | None:
    p = Path(PY).parent / "mavproxy.py"
    return str(p) if p.exists() else shutil.which("mavproxy.py")


@pytest.mark.skipif(_mavproxy() is None, reason="MAVProxy (mavproxy.py) is not installed")
def test_mavproxy_connects_reads_the_attitude_and_the_parameters(procs, tmp_path):
    port = free_port()
    procs.plant("--realtime", "--scenario", "paper-load", "--duration", 30,
                "--out", f"udpout:127.0.0.1:{port}")
    mp = procs.start([PY, _mavproxy(), "--master", f"udp:127.0.0.1:{port}",
                      "--state-basedir", str(tmp_path), "--default-modules", "param"],
                     "mavproxy", stdin=subprocess.PIPE)
    wait_for(lambda: "Detected vehicle 1:1" in mp.out, 40, what="MAVProxy to see the vehicle")
    wait_for(lambda: "Received 17 parameters" in mp.out, 40, what="the parameter download")
    time.sleep(1.0)  # the reference steps to 30 deg at t = 1 s
    mp.p.stdin.write(b"status ATTITUDE\nparam show TRQ_LIM_P\n")
    mp.p.stdin.flush()
    wait_for(lambda: re.search(r"ATTITUDE \{.*pitch : ([-\d.e]+)", mp.out), 20,
             what="MAVProxy's ATTITUDE")
    wait_for(lambda: re.search(r"TRQ_LIM_P\s+2\.0", mp.out), 20, what="TRQ_LIM_P")
    pitch = float(re.search(r"ATTITUDE \{.*pitch : ([-\d.e]+)", mp.out).group(1))
    assert 0.1 < pitch < 0.7          # climbing to (or at) the 30 deg = 0.52 rad reference
    mp.p.stdin.write(b"param set MAVAUG_D2 -12\n")
    mp.p.stdin.flush()
    wait_for(lambda: "PARAM_SET MAVAUG_D2 = -12" in procs.all[0].err, 20,
             what="the plant to take MAVProxy's param set")
