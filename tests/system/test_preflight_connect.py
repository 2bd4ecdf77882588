"""`mavaug connect`'s preflight check, and the chatter guard behind it, against `sitl-plant`.

On the 30 g micro of configs/vehicles/ (with its gyro noise), a law file whose adaptation is 30
times the shipped one's is refused before the first engage: one line naming the key, its value
and the value that passes, exit status 2, the vehicle flying its baseline. With --force it
flies, and the chatter guard catches it within 0.2 s of the first tick: the fault line in the
status, u_a faded out with no step above 1 % of the torque limit per tick at the vehicle. The
shipped law passes the preflight on the same vehicle.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from conftest import ROOT, free_port, read_csv

from mavaug.config import load_vehicle

pytestmark = pytest.mark.system

MICRO = ROOT / "configs" / "vehicles" / "micro-30g.toml"
TOO_FAST = 30.0


def _noisy_micro(tmp_path):
    """The micro with a MEMS gyro's noise (0.005 rad/s, 0.001 rad attitude): what excites a law
    that is too fast for the tick."""
    text = MICRO.read_text()
    text = re.sub(r"(?m)^gyro_noise_rad_s = .*$", "gyro_noise_rad_s = 0.005", text)
    text = re.sub(r"(?m)^attitude_noise_rad = .*$", "attitude_noise_rad = 0.001", text)
    p = tmp_path / "micro-noisy.toml"
    p.write_text(text)
    return p


def _too_fast_l1(tmp_path):
    """configs/l1.toml with every [law.adaptation_x_tick] value TOO_FAST times its own."""
    lines, table = [], None
    for line in (ROOT / "configs" / "l1.toml").read_text().splitlines():
        head = re.match(r"^\[(.+)\]", line)
        if head:
            table = head.group(1)
        m = re.match(r"^(\w+) = ([0-9.eE+-]+)$", line)
        if table == "law.adaptation_x_tick" and m:
            line = f"{m.group(1)} = {float(m.group(2)) * TOO_FAST!r}"
        lines.append(line)
    p = tmp_path / "l1-too-fast.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def _plant(procs, vehicle, port, tmp_path, duration_s=3.0):
    return procs.plant("--lockstep", "--config", vehicle, "--duration", duration_s,
                       "--out", f"udpout:127.0.0.1:{port}", "--wait-companion", 60,
                       "--csv", tmp_path / "plant.csv", "--quiet")


def test_a_law_too_fast_for_the_tick_is_refused_before_it_engages(procs, tmp_path):
    vehicle = _noisy_micro(tmp_path)
    port = free_port()
    plant = _plant(procs, vehicle, port, tmp_path, duration_s=1.0)
    r = procs.run_mavaug("connect", f"udp:127.0.0.1:{port}", "--law-file",
                         _too_fast_l1(tmp_path), "--config", vehicle, "--quiet", timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    err = r.stderr.strip().splitlines()
    assert len(err) == 1, r.stderr
    line = err[0]
    assert line.startswith("mavaug: error: preflight: law.adaptation_x_tick.")
    assert "is unstable at dt = 2 ms" in line and "passes" in line
    assert line.endswith("--force flies it anyway")
    plant.kill()


def test_forced_the_chatter_guard_fades_it_out_within_0_2_s(procs, tmp_path):
    vehicle = _noisy_micro(tmp_path)
    limit = np.asarray(load_vehicle(vehicle).torque_limit_nm)
    port = free_port()
    plant = _plant(procs, vehicle, port, tmp_path)
    r = procs.run_mavaug("connect", f"udp:127.0.0.1:{port}", "--law-file",
                         _too_fast_l1(tmp_path), "--config", vehicle, "--force",
                         "--status-period", 0.2, "--csv", tmp_path / "companion.csv",
                         "--vehicle-timeout", 1, timeout=90)
    assert plant.wait(60) == 0, plant.err
    assert "--force: flying a law the preflight refused" in r.stderr
    # one line when it latches (the run is over before a status line would show it)
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("mavaug: fault at t = "))
    assert "chatter guard: u_a on " in line and "lower law.adaptation_x_tick (sigma first)" in line
    d = read_csv(tmp_path / "plant.csv")
    ua = np.column_stack([d["u_a_roll_nm"], d["u_a_pitch_nm"], d["u_a_yaw_nm"]])
    step = np.abs(np.diff(np.vstack([np.zeros(3), ua]), axis=0))
    assert np.all(step <= 0.01 * limit * (1.0 + 1e-9)), (step.max(axis=0) / limit)
    c = read_csv(tmp_path / "companion.csv")
    k = int(np.argmax(c["fault"] > 0.5))
    assert c["fault"][k] > 0.5
    # the vehicle's clock (the tick stamps): the guard tripped within 0.2 s of the first tick
    assert (c["time_usec"][k] - c["time_usec"][0]) * 1e-6 <= 0.2
    assert np.all(ua[-50:] == 0.0)


def test_the_shipped_law_passes_the_preflight_on_the_micro(procs, tmp_path):
    vehicle = _noisy_micro(tmp_path)
    port = free_port()
    plant = _plant(procs, vehicle, port, tmp_path, duration_s=1.0)
    r = procs.run_mavaug("connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config",
                         vehicle, "--quiet", "--vehicle-timeout", 1, timeout=60)
    assert plant.wait(60) == 0, plant.err
    assert r.returncode in (0, 3), r.stdout + r.stderr
    assert re.search(r"preflight: l1 at dt = 2 ms passes; adaptation stable with [0-9.]+x",
                     r.stdout), r.stdout
    assert "FAULT" not in r.stdout
