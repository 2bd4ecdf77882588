"""The whole chain on a vehicle the laws were not written for, every step a real process:

    sitl-plant (the 450-class of configs/vehicles/, gyro noise on)  <-  mavaug sysid --axis all
    mavaug identify sysid.csv --out fitted.toml                      (the model, checked on truth)
    mavaug tune fitted.toml --out law.toml                           (a checked law)
    sitl-plant --scenario load.toml  <-  mavaug connect --law-file law.toml --config fitted.toml

The identified inertia is within 5 % and the lag within 20 % of the SITL's truth on every axis;
tune writes a law that passes its checks; flown on the true vehicle, that law cuts the average
attitude error after a load of 10 % of the weight at half an arm at least 2x against the
baseline alone, with no fault latched and no chatter (the commanded torque's tick-to-tick step
within 1.5x of the baseline alone's on every axis).
"""

from __future__ import annotations

import json
import re
import tomllib
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from conftest import ROOT, free_port, read_csv

from mavaug.config import load_vehicle

pytestmark = pytest.mark.system

VEHICLE = ROOT / "configs" / "vehicles" / "quad-450.toml"
LOAD_AT_S, WINDOW_S = 2.0, 3.0


def _truth(tmp_path):
    text = VEHICLE.read_text()
    text = re.sub(r"(?m)^gyro_noise_rad_s = .*$", "gyro_noise_rad_s = 0.005", text)
    text = re.sub(r"(?m)^attitude_noise_rad = .*$", "attitude_noise_rad = 0.001", text)
    p = tmp_path / "truth.toml"
    p.write_text(text)
    return p


def _load_scenario(tmp_path, truth):
    v = load_vehicle(truth)
    p = tmp_path / "load.toml"
    p.write_text(f'[scenario]\nname = "chain-load"\nvehicle = "{truth.as_posix()}"\n'
                 f"duration_s = {LOAD_AT_S + WINDOW_S}\n[[events]]\nt_s = {LOAD_AT_S}\n"
                 f'kind = "load"\narm = 1\nmass_kg = {0.1 * v.mass_kg}\narm_fraction = 0.5\n')
    return p


def _fly(procs, tmp_path, scenario, name, *law_args):
    port = free_port()
    csv = tmp_path / f"{name}.csv"
    plant = procs.plant("--lockstep", "--scenario", scenario, "--out",
                        f"udpout:127.0.0.1:{port}", "--wait-companion", 60, "--csv", csv,
                        "--quiet", name=f"plant-{name}")
    r = procs.run_mavaug("connect", f"udp:127.0.0.1:{port}", *law_args, "--quiet",
                         "--vehicle-timeout", 2, timeout=120)
    assert plant.wait(60) == 0, plant.err
    d = read_csv(csv)
    t = d["t_s"]
    att = np.column_stack([d["roll_rad"], d["pitch_rad"]])
    win = (t >= LOAD_AT_S) & (t <= LOAD_AT_S + WINDOW_S)
    err_deg = np.degrees(np.sqrt(np.sum(att[win] ** 2, axis=1)))
    cmd = np.column_stack([d["u_cmd_roll_nm"], d["u_cmd_pitch_nm"], d["u_cmd_yaw_nm"]])
    # the RMS of the commanded torque's tick-to-tick step, per axis, as a share of the limit
    step = np.sqrt(np.mean(np.diff(cmd, axis=0) ** 2, axis=0))
    return r, float(err_deg.mean()), step


def test_sysid_identify_tune_connect_on_a_vehicle_of_the_family(procs, tmp_path):
    truth = _truth(tmp_path)
    tv = load_vehicle(truth)
    # 1. sysid: a chirp on each axis in turn, 15 s each, over UDP in lockstep
    port = free_port()
    plant = procs.plant("--lockstep", "--config", truth, "--duration", 60, "--out",
                        f"udpout:127.0.0.1:{port}", "--wait-companion", 60, "--quiet",
                        name="plant-sysid")
    log = tmp_path / "sysid.csv"
    r = procs.run_mavaug("sysid", f"udp:127.0.0.1:{port}", "--axis", "all", "--duration", 15,
                         "--amplitude", 0.15, "--f-min", 0.5, "--f-max", 15, "--config", truth,
                         "--log", log, "--quiet", timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert plant.wait(60) == 0, plant.err
    # 2. identify: the model, within 5 % (inertia) and 20 % (lag) of the truth on every axis
    fitted = tmp_path / "fitted.toml"
    r = procs.run_mavaug("identify", log, "--vehicle", truth, "--out", fitted, "--json",
                         timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    fv = tomllib.loads(fitted.read_text())["vehicle"]
    inertia = np.asarray(fv["inertia_kg_m2"])
    assert np.all(np.abs(inertia / np.asarray(tv.inertia_kg_m2) - 1.0) < 0.05), inertia
    assert abs(fv["motors"]["lag_s"] / tv.motors.lag_s - 1.0) < 0.20, fv["motors"]["lag_s"]
    # 3. tune: a law chosen on the fitted model, passing its checks
    law = tmp_path / "law.toml"
    r = procs.run_mavaug("tune", fitted, "--out", law, "--json", "--grid", "0.7,0.85,1,1.2",
                         timeout=180)
    assert r.returncode == 0, r.stdout + r.stderr
    t = json.loads(r.stdout)
    chosen = t["chosen"]
    assert chosen["ok"] and chosen["preflight_ok"] and chosen["margin_ratio"] >= 2.0 / 3.0
    assert law.read_text().startswith("# Written by `mavaug tune")
    # 4. connect: the tuned law on the true vehicle, against the baseline alone, after a load
    scenario = _load_scenario(tmp_path, truth)
    # the two lockstep pairs fly at once (their numbers do not depend on the wall clock)
    with ThreadPoolExecutor(1) as pool:
        off = pool.submit(_fly, procs, tmp_path, scenario, "off", "--law", "off",
                          "--config", fitted)
        r_on, on_deg, on_step = _fly(procs, tmp_path, scenario, "on", "--law-file", law,
                                     "--config", fitted)
        r_off, off_deg, off_step = off.result()
    assert "preflight: l1" in r_on.stdout and "passes" in r_on.stdout, r_on.stdout
    assert "FAULT" not in r_on.stdout
    assert off_deg / on_deg >= 2.0, (off_deg, on_deg)
    # no chatter: the commanded torque moves from tick to tick about as much as the baseline's
    # alone (the family's criterion, 1.5x, on every axis)
    assert np.all(on_step <= 1.5 * off_step), (on_step, off_step)
    print(f"chain: I {inertia.round(5).tolist()} (truth {list(tv.inertia_kg_m2)}), lag "
          f"{fv['motors']['lag_s'] * 1e3:.2f} ms (truth {tv.motors.lag_s * 1e3:g}), tuned "
          f"k_filter_x_act {chosen['knob']:.3g} at margin {chosen['margin_ratio']:.2f}; load: "
          f"off {off_deg:.3f} deg, on {on_deg:.3f} deg ({off_deg / on_deg:.2f}x)")
