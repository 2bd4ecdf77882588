"""Plant and companion in two processes over python-can's udp_multicast bus (real time).

The plant process (can_plant_process.py) runs the Plant and its ESC bus paced at 500 Hz; this
process listens, injects d = -12 % through GetSet and checks d_hat. Each test picks its own UDP
port, so parallel runs do not hear each other. Needs ``msgpack`` (python-can's udp_multicast
serialiser); skipped with the reason when the bus cannot be opened here.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mavaug.can import EscBusListener, EstimatorParams, set_esc_d
from mavaug.can.adapter import open_bus
from mavaug.config import load_vehicle

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = Path(__file__).with_name("can_plant_process.py")


def _iface() -> str:
    return f"udp_multicast:239.74.163.2@{random.randint(20000, 60000)}"


def _multicast_or_skip(iface: str) -> None:
    try:
        open_bus(iface).shutdown()
    except Exception as exc:  # noqa: BLE001 - report why the bus is not available here
        pytest.skip(f"udp_multicast not available here: {type(exc).__name__}: {exc}")


def _start_plant(iface: str, duration_s: float) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, str(SCRIPT), iface, str(duration_s)], cwd=ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if line.strip() != "ready":
        proc.kill()
        pytest.fail(f"plant process did not start: {line!r} {proc.stderr.read()}")
    return proc


def _poll_for(lis: EscBusListener, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        lis.poll(time.monotonic(), timeout_s=0.005)


@pytest.mark.parametrize("motor", [2])
def test_d_hat_across_two_processes_on_udp_multicast(motor):
    iface = _iface()
    _multicast_or_skip(iface)
    vehicle = load_vehicle("vehicle.toml")
    lis = EscBusListener(iface, EstimatorParams.from_vehicle(vehicle), start_s=time.monotonic())
    proc = _start_plant(iface, 2.5)
    try:
        _poll_for(lis, 0.4)
        s = lis.status()
        assert s["commands"] > 100 and all(abs(d) < 1.0 for d in s["d_hat_pct"]), s
        held = set_esc_d(iface, motor, -12.0, timeout_s=1.0)
        assert held == -12.0
        t_write = time.monotonic()
        within = None
        while time.monotonic() < t_write + 0.5:
            lis.poll(time.monotonic(), timeout_s=0.005)
            d = lis.status()["d_hat_pct"]
            if within is None and abs(d[motor - 1] + 12.0) < 1.0:
                within = time.monotonic() - t_write
        s = lis.status()
        for i, d in enumerate(s["d_hat_pct"]):
            want = -12.0 if i == motor - 1 else 0.0
            assert abs(d - want) < 1.0, (i + 1, d, s)
        assert s["faulty_motor"] == motor and within is not None and within < 0.5
        assert s["malformed"] == 0 and s["foreign"] == 0
        out, err = proc.communicate(timeout=10)
        stats = json.loads(out.strip().splitlines()[-1])
        assert stats["commands_lost"] == 0, stats
        assert stats["d_pct"][motor - 1] == -12.0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        lis.close()


def test_silent_plant_process_is_reported_within_half_a_second():
    iface = _iface()
    _multicast_or_skip(iface)
    lis = EscBusListener(iface, EstimatorParams.from_vehicle(load_vehicle("vehicle.toml")),
                         start_s=time.monotonic())
    proc = _start_plant(iface, 0.6)
    try:
        _poll_for(lis, 0.3)
        assert lis.status()["silent_motors"] == []
        proc.wait(timeout=10)  # the plant's run ends: every ESC goes quiet
        t_end = time.monotonic()
        while time.monotonic() < t_end + 0.6 and len(lis.status(time.monotonic())["silent_motors"]) < 4:
            lis.poll(time.monotonic(), timeout_s=0.005)
        assert time.monotonic() - t_end < 0.5
        s = lis.status(time.monotonic())
        assert s["silent_motors"] == [1, 2, 3, 4] and s["command_silent"]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        lis.close()
