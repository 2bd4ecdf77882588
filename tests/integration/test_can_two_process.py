"""Plant and companion in two processes over python-can's udp_multicast bus (real time).

The plant process (can_plant_process.py) runs the Plant and its ESC bus paced at 500 Hz until this
process tells it to stop; this process listens, injects d = -12 % through GetSet and checks d_hat.
Each step waits for the event it needs with a deadline a loaded machine meets; how fast the estimate
settles and a silent bus is seen are figures of ``benchmarks/bench_can.py --two-process``. Each test
picks its own UDP port, so parallel runs do not hear each other. Needs ``msgpack`` (python-can's
udp_multicast serialiser); skipped with the reason when the bus cannot be opened here.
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

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = Path(__file__).with_name("can_plant_process.py")
#: wall deadline for each awaited event: generous, so a loaded 2-core machine meets it
DEADLINE_S = 30.0


def _iface() -> str:
    return f"udp_multicast:239.74.163.2@{random.randint(20000, 60000)}"


def _multicast_or_skip(iface: str) -> None:
    try:
        open_bus(iface).shutdown()
    except Exception as exc:  # noqa: BLE001 - report why the bus is not available here
        pytest.skip(f"udp_multicast not available here: {type(exc).__name__}: {exc}")


def _start_plant(iface: str, max_duration_s: float = 600.0) -> subprocess.Popen:
    """The plant process, up and serving its bus (it runs until :func:`_stop_plant`)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, str(SCRIPT), iface, str(max_duration_s)], cwd=ROOT,
                            env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if line.strip() != "ready":
        proc.kill()
        pytest.fail(f"plant process did not start: {line!r} {proc.stderr.read()}")
    return proc


def _stop_plant(proc: subprocess.Popen) -> dict:
    """Tell the plant process to stop; its final CanBusStats."""
    out, err = proc.communicate("stop\n", timeout=60)
    assert proc.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


def _poll_until(lis: EscBusListener, pred, timeout_s: float = DEADLINE_S):
    """Poll the bus until ``pred(status)`` holds; the status, or None after ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        lis.poll(time.monotonic(), timeout_s=0.005)
        s = lis.status(time.monotonic())
        if pred(s):
            return s
    return None


@pytest.mark.parametrize("motor", [2])
def test_d_hat_across_two_processes_on_udp_multicast(motor):
    iface = _iface()
    _multicast_or_skip(iface)
    vehicle = load_vehicle("vehicle.toml")
    lis = EscBusListener(iface, EstimatorParams.from_vehicle(vehicle), start_s=time.monotonic())
    proc = _start_plant(iface)
    try:
        s = _poll_until(lis, lambda s: s["commands"] > 100 and None not in s["d_hat_pct"])
        assert s is not None, ("no RawCommands and esc.Status from the other process: "
                               f"{lis.status()}")
        assert all(abs(d) < 1.0 for d in s["d_hat_pct"]), s     # healthy motors: d_hat ~ 0
        held = set_esc_d(iface, motor, -12.0, timeout_s=DEADLINE_S)
        assert held == -12.0
        want = [-12.0 if i == motor - 1 else 0.0 for i in range(4)]
        s = _poll_until(lis, lambda s: all(d is not None and abs(d - w) < 1.0
                                       for d, w in zip(s["d_hat_pct"], want)))
        assert s is not None, lis.status()
        assert s["faulty_motor"] == motor
        assert s["malformed"] == 0 and s["foreign"] == 0
        stats = _stop_plant(proc)
        assert stats["commands_lost"] == 0, stats
        assert stats["d_pct"][motor - 1] == -12.0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        lis.close()


def test_a_plant_process_that_goes_quiet_is_reported_silent():
    iface = _iface()
    _multicast_or_skip(iface)
    lis = EscBusListener(iface, EstimatorParams.from_vehicle(load_vehicle("vehicle.toml")),
                         start_s=time.monotonic())
    proc = _start_plant(iface)
    try:
        s = _poll_until(lis, lambda s: s["statuses"] > 40)
        assert s is not None and s["silent_motors"] == [] and not s["command_silent"], s
        _stop_plant(proc)  # the plant's run ends: every ESC goes quiet
        s = _poll_until(lis, lambda s: len(s["silent_motors"]) == 4)
        assert s is not None, lis.status(time.monotonic())
        assert s["silent_motors"] == [1, 2, 3, 4] and s["command_silent"]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        lis.close()
