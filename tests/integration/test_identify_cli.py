"""``mavaug identify`` end to end on a vehicle CSV: the table, --json, --out, --plot, the exit
codes, the refusal to write a vehicle file from a refused log, and bad input in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from mavaug.cli import main
from mavaug.config import load_vehicle
from mavaug.identify.synthetic import fly_chirps, sysid_vehicle
from mavaug.mavlink.logs.tlog import CsvWriter
from sitl_plant.session import TICK_COLUMNS

pytestmark = pytest.mark.integration


def write_csv(path, rows):
    w = CsvWriter(path, TICK_COLUMNS)
    for r in rows:
        w.row([int(r[0]), *map(float, r[1:])])
    w.close()


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A vehicle CSV of 20 s chirps on each axis of configs/vehicle.toml, and the same flight
    decimated to 1 Hz (what a dataflash log at 1 Hz holds) and to 50 Hz (PX4's default)."""
    d = tmp_path_factory.mktemp("identify")
    v = sysid_vehicle(load_vehicle("configs/vehicle.toml"))
    rows = fly_chirps(v, duration_s=20.0, gap_s=1.0).rows
    good, slow, mid = d / "chirp.csv", d / "slow.csv", d / "mid.csv"
    write_csv(good, rows)
    write_csv(slow, rows[::500])
    write_csv(mid, rows[::10])
    return d, good, slow, mid


def run(*args):
    return CliRunner().invoke(main, ["identify", *map(str, args)])


def test_a_model_on_every_axis_with_its_file_and_figure(logs):
    d, good, *_ = logs
    out, png = d / "vehicle.toml", d / "fit.png"
    r = run(good, "--out", out, "--plot", png)
    assert r.exit_code == 0, r.output
    assert r.output.count("MODEL") == 3
    assert "normalised by the torque limit of configs/vehicle.toml" in r.output
    v = load_vehicle(str(out))
    assert v.inertia_kg_m2 == pytest.approx((0.1, 0.1, 0.18), rel=0.02)
    assert v.motors.lag_s == pytest.approx(0.015, rel=0.2)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_json_is_the_table_as_json(logs):
    _, good, *_ = logs
    r = run(good, "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["ok"] is True and d["vehicle_file"] is None and d["rate_hz"] == 500.0
    for axis, inertia in (("roll", 0.1), ("pitch", 0.1), ("yaw", 0.18)):
        a = d["axes"][axis]
        assert a["verdict"] == "model"
        assert a["inertia_kg_m2"]["value"] == pytest.approx(inertia, rel=0.02)
        assert a["inertia_kg_m2"]["lo95"] <= a["inertia_kg_m2"]["value"] \
            <= a["inertia_kg_m2"]["hi95"]
        for key in ("b", "a", "tau_s", "delay_s"):
            assert set(a[key]) == {"value", "lo95", "hi95"}
        assert a["vaf_heldout"] > 0.9 and a["excitation"]["coherence"] > 0.9


def test_a_1_hz_log_is_refused_and_no_vehicle_file_written(logs):
    """Exit 1, one REFUSED line per axis naming the rate; --out refused and not left behind
    (not even empty). 64 samples are too few to fit at all: not even --force writes a file."""
    d, _, slow, _ = logs
    out = d / "slow.toml"
    r = run(slow, "--out", out)
    assert r.exit_code == 1
    lines = [ln for ln in r.output.splitlines() if "REFUSED:" in ln]
    assert len(lines) == 3
    assert all("sample rate 1 Hz is below 100 Hz" in ln and "lag" in ln for ln in lines)
    assert "not writing" in r.output and "--force" in r.output
    assert not out.exists()
    r = run(slow, "--out", out, "--force")
    assert r.exit_code == 1 and "no positive b was fitted" in r.output
    assert not out.exists()


def test_force_writes_a_refused_fit_and_says_so(logs):
    """At 50 Hz the fit runs but the rate refuses it: --force writes the file, marked."""
    d, _, _, mid = logs
    out = d / "mid.toml"
    r = run(mid, "--out", out, "--force")
    assert r.exit_code == 1
    assert r.output.count("REFUSED: sample rate 50 Hz is below 100 Hz") == 3
    text = out.read_text()
    assert "WRITTEN WITH --force" in text and text.count("REFUSED") == 3
    assert load_vehicle(str(out)).control_rate_hz == 50.0


def test_bad_input_is_one_line_and_exit_2(logs, tmp_path):
    d, good, *_ = logs
    r = run(tmp_path / "nope.ulg")
    assert r.exit_code == 2 and "no such file" in r.output
    assert len(r.output.strip().splitlines()) == 1
    r = run(good, "--torque-limit-nm", "2,2")
    assert r.exit_code == 2 and "three finite numbers > 0" in r.output
    r = run(good, "--plot", tmp_path / "f.xyz")
    assert r.exit_code == 2 and "matplotlib cannot write" in r.output
    r = run(good, "--vehicle", tmp_path / "missing.toml")
    assert r.exit_code == 2


def test_the_torque_limit_option_scales_b_not_the_inertia(logs):
    """The CSV normalised by twice the limit: b doubles, the inertia stays."""
    _, good, *_ = logs
    a = json.loads(run(good, "--json").output)["axes"]["roll"]
    b = json.loads(run(good, "--json", "--torque-limit-nm", "4,4,0.6").output)["axes"]["roll"]
    assert b["b"]["value"] == pytest.approx(2 * a["b"]["value"], rel=1e-6)
    assert b["inertia_kg_m2"]["value"] == pytest.approx(a["inertia_kg_m2"]["value"], rel=1e-6)
    assert np.isfinite(b["tau_s"]["value"])
