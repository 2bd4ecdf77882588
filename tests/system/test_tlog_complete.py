"""Both programs' .tlog hold every frame of the link, decoded or not: pymavlink's mavlogdump.py
counts the same messages per type in each .tlog as a capture of the link does.

The capture is a relay process between sitl-plant and mavaug connect (tests/support/udp_tap.py),
which parses each datagram with pymavlink's own parser. The run ends so that nothing is in
flight to a program when it stops: the relay stops forwarding to the companion, the companion
drains and is stopped (its last frames still reach the vehicle), then the vehicle is stopped,
then the relay."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest
from conftest import PY, ROOT, SIGINT, free_port, wait_for

pytestmark = pytest.mark.system

MAVLOGDUMP = str(Path(PY).parent / "mavlogdump.py")
TAP = str(ROOT / "tests" / "support" / "udp_tap.py")


def _mavlogdump_counts(*tlogs: Path) -> list:
    """Messages per type in each .tlog, as mavlogdump.py prints them (the dumps run at once)."""
    ps = [subprocess.Popen([PY, MAVLOGDUMP, "--format", "json", str(t)], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True) for t in tlogs]
    out = []
    for p in ps:
        stdout, stderr = p.communicate(timeout=120)
        assert p.returncode == 0, stderr
        c = Counter()
        for line in stdout.splitlines():
            if line.startswith("{"):
                c[json.loads(line)["meta"]["type"]] += 1
        out.append(c)
    return out


def test_each_tlog_has_every_frame_the_link_carried(procs, tmp_path):
    cport, vport = free_port(), free_port()
    ctlog, ptlog, counts_path = (tmp_path / "mavaug.tlog", tmp_path / "plant.tlog",
                                 tmp_path / "capture.json")
    m = procs.mavaug("connect", f"udp:127.0.0.1:{cport}", "--law", "l1", "--log", ctlog,
                     "--status-period", "0.25", "--heartbeat-timeout", "60")
    wait_for(lambda: "waiting for the vehicle's heartbeat" in m.out, 60, what="companion bound")
    tap = procs.start([PY, TAP, str(vport), str(cport), str(counts_path)], "tap")
    wait_for(lambda: "tap: ready" in tap.out, 60, what="relay bound")
    plant = procs.plant("--realtime", "--out", f"udpout:127.0.0.1:{vport}", "--log", ptlog)
    wait_for(lambda: m.out.count("t=") >= 2, 60, what="two status lines")
    tap.signal(signal.SIGUSR1)                 # nothing more to the companion
    time.sleep(0.5)                            # it drains what was sent to it
    m.signal(SIGINT)
    assert m.wait(60) == 0, m.err
    time.sleep(0.3)                            # the vehicle reads the companion's last frames
    plant.signal(SIGINT)
    assert plant.wait(60) == 0, plant.err
    tap.signal(signal.SIGTERM)
    assert tap.wait(60) == 0, tap.err
    cap = {k: Counter(v) for k, v in json.loads(counts_path.read_text()).items()}
    link_vehicle = cap["from_vehicle"] + cap["to_vehicle"]
    link_companion = cap["to_companion"] + cap["from_companion"]
    # frames neither program decodes are on the link, and so in the logs
    for t in ("ATTITUDE_QUATERNION", "SERVO_OUTPUT_RAW", "HIGHRES_IMU",
              "SET_ACTUATOR_CONTROL_TARGET", "HEARTBEAT"):
        assert link_vehicle[t] > 0, (t, link_vehicle)
    assert link_companion["HIGHRES_IMU"] > 100  # 0.5 s of ticks at least
    in_plant_tlog, in_mavaug_tlog = _mavlogdump_counts(ptlog, ctlog)
    assert in_plant_tlog == link_vehicle
    assert in_mavaug_tlog == link_companion
