"""Real ground stations against `sitl-plant --realtime`: MAVSDK (the native binding, in its own
process), MAVProxy with its default modules (MAVFTP on), and a QGroundControl-style connect
scripted with pymavlink (tests/support/qgc_handshake.py).

One vehicle for the module, sending to one UDP port per client. Each step waits for its event
with a generous deadline; how fast the parameters arrive is printed by
benchmarks/bench_ground_stations.py, not asserted here."""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
from pathlib import Path

import pytest
from conftest import PLANT, PY, Proc, free_port, wait_for

from mavaug.mavlink.codec import params
from mavaug.mavlink import mavlink2

pytestmark = pytest.mark.system

SUPPORT = Path(__file__).resolve().parents[1] / "support"
N_PARAMS = len(params.vehicle_params())
CLIENTS = ("mavsdk", "mavproxy", "qgc")


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    """sitl-plant --realtime sending to one port per client: (proc, {client: port}, workdir)."""
    d = tmp_path_factory.mktemp("ground_stations")
    ports = {c: free_port() for c in CLIENTS}
    outs = [a for c in CLIENTS for a in ("--out", f"udpout:127.0.0.1:{ports[c]}")]
    plant = Proc(PLANT + ["--realtime", "--scenario", "paper-load", "--duration", "3600", *outs],
                 d, "plant")
    started = []
    try:
        wait_for(lambda: "links:" in plant.err or plant.poll() is not None, 60,
                 what="the vehicle to start")
        assert plant.poll() is None, plant.err
        yield plant, ports, d, started
    finally:
        for p in started:
            p.close()
        plant.close()


def _mavproxy() -> str | None:
    p = Path(PY).parent / "mavproxy.py"
    return str(p) if p.exists() else shutil.which("mavproxy.py")


@pytest.mark.skipif(importlib.util.find_spec("mavsdk") is None,
                    reason="MAVSDK (pip install mavsdk, in the test extra) is not installed")
def test_mavsdk_reads_attitude_imu_identification_every_parameter_and_sets_a_fault(vehicle):
    plant, ports, d, started = vehicle
    client = Proc([PY, str(SUPPORT / "mavsdk_client.py"), str(ports["mavsdk"])], d, "mavsdk")
    started.append(client)
    assert client.wait(90) == 0, client.err[-3000:]
    r = json.loads(client.out)
    assert r["euler_t_us"] > 0 and all(abs(a) < 90.0 for a in r["euler_deg"])
    assert abs(sum(x * x for x in r["q_wxyz"]) - 1.0) < 1e-3
    assert all(abs(w) < 50.0 for w in r["rate_rad_s"])
    assert abs(r["accel_frd_m_s2"][2] + 9.81) < 2.0      # hovering: about -g on the down axis
    assert r["hardware_uid"].strip("0") != "" and r["legacy_uid"] != 0   # AUTOPILOT_VERSION
    from mavaug.config.cli_types import distribution_version
    major, minor = (int(x) for x in distribution_version().split(".")[:2])
    assert r["flight_sw"][:2] == [major, minor]
    names = {s.name for s in params.vehicle_params()}
    assert set(r["params"]) == names and r["params"]["TRQ_LIM_P"] == pytest.approx(2.0)
    assert r["params"]["MAVAUG_D2"] == 0.0
    assert r["d2_read_back"] == -12.0 and r["params_after"]["MAVAUG_D2"] == -12.0
    wait_for(lambda: "PARAM_SET MAVAUG_D2 = -12" in plant.err, 30,
             what="the vehicle to take MAVSDK's PARAM_SET")


def _ftp_answers(tlog: Path) -> list:
    """The FILE_TRANSFER_PROTOCOL frames from the vehicle in MAVProxy's own .tlog: (opcode,
    error) each."""
    from pymavlink import mavutil
    m = mavutil.mavlink_connection(str(tlog))
    out = []
    while (msg := m.recv_match(type="FILE_TRANSFER_PROTOCOL")) is not None:
        if msg.get_srcSystem() == 1 and msg.get_srcComponent() == 1:
            out.append((msg.payload[3], msg.payload[12]))
    return out


@pytest.mark.skipif(_mavproxy() is None, reason="MAVProxy (mavproxy.py) is not installed")
def test_mavproxy_with_default_modules_gets_every_parameter_after_an_ftp_nak(vehicle):
    plant, ports, d, started = vehicle
    state = d / "mavproxy_state"
    state.mkdir()
    mp = Proc([PY, _mavproxy(), "--master", f"udp:127.0.0.1:{ports['mavproxy']}",
               "--state-basedir", str(state), "--non-interactive"], d, "mavproxy")
    started.append(mp)
    wait_for(lambda: "Detected vehicle 1:1" in mp.out, 60, what="MAVProxy to see the vehicle")
    got = wait_for(lambda: re.search(r"Received (\d+) parameters( \(ftp\))?", mp.out), 60,
                   what="MAVProxy's parameter download")
    assert int(got.group(1)) == N_PARAMS and got.group(2) is None   # by PARAM_VALUE, not FTP
    mp.kill()
    text = mp.out
    assert "FTP: request timed out" not in text     # answered, not ignored
    assert "fence breach" not in text and "STABILIZE" not in text
    answers = _ftp_answers(next(state.rglob("*.tlog")))
    assert answers and answers[0] == (129, 7)       # NAK, ERR_UnknownCommand


def test_a_qgroundcontrol_style_connect_gets_an_answer_at_every_step(vehicle):
    from support.qgc_handshake import run
    _, ports, _, _ = vehicle
    steps = run(ports["qgc"])
    missing = [s.name for s in steps if not s.answered]
    assert not missing, f"no answer to {missing}"
    by = {s.name: s.detail for s in steps}
    assert by["vehicle HEARTBEAT"]["base_mode"] & mavlink2.MAV_MODE_FLAG_HIL_ENABLED
    assert by["AUTOPILOT_VERSION"]["capabilities"] & mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert by["PROTOCOL_VERSION"]["version"] == 200
    assert by["MAV_CMD_REQUEST_PROTOCOL_VERSION"]["version"] == 200
    for name in ("COMPONENT_METADATA", "COMPONENT_INFORMATION", "AVAILABLE_MODES"):
        assert by[f"REQUEST_MESSAGE {name}"]["result"] == mavlink2.MAV_RESULT_DENIED   # QGC goes on
    assert by["MAVFTP @PARAM/param.pack"] == {"opcode": 129, "error": 7}
    assert by["PARAM_REQUEST_LIST"]["count"] == N_PARAMS
    assert [by[f"MISSION_REQUEST_LIST {t}"]["count"] for t in ("mission", "fence", "rally")] \
        == [0, 0, 0]
    assert by["SET_MESSAGE_INTERVAL ATTITUDE 10 Hz"]["result"] == mavlink2.MAV_RESULT_DENIED
    # a ground station gets the per-tick streams at 50 Hz (the companion at 500), unchanged
    assert by["GET_MESSAGE_INTERVAL ATTITUDE"]["interval_us"] == 20000
    assert by["TIMESYNC"]["tc1"] > 0
    assert by["REQUEST_MESSAGE HOME_POSITION"]["result"] == mavlink2.MAV_RESULT_DENIED
    assert by["COMMAND_INT DO_REPOSITION"]["result"] == mavlink2.MAV_RESULT_UNSUPPORTED
