"""The flight-log readers (mavaug/flightlogs/): mavaug's CSVs as their writers write them, the
stretch choice and the uniform grid, and the one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

from mavaug.companion.ticklog import TickLog, csv_columns
from mavaug.config import load_vehicle
from mavaug.flightlogs import FlightLogError, assemble, read_flight_log
from mavaug.flightlogs.types import dense_stretches, stream_rate_hz
from mavaug.identify.synthetic import fly_chirps, sysid_vehicle
from mavaug.mavlink.logs.tlog import CsvWriter
from sitl_plant.session import TICK_COLUMNS

pytestmark = pytest.mark.unit

LIM = (2.0, 2.0, 0.3)


@pytest.fixture(scope="module")
def short_flight():
    """3 s of pitch chirp on the 3-DOF SITL (1 s of rest either side)."""
    v = sysid_vehicle(load_vehicle("configs/vehicle.toml"))
    return fly_chirps(v, axes=(1,), duration_s=3.0, gap_s=1.0, amplitude_frac=0.2)


def test_the_vehicle_csv_reads_back_as_flown(short_flight, tmp_path):
    """``sitl-plant --csv``'s columns, written by its CsvWriter: u is u_cmd over the limit,
    omega the gyro, the reference the applied u_a; the grid is the ticks at 500 Hz."""
    path = tmp_path / "plant.csv"
    w = CsvWriter(path, TICK_COLUMNS)
    for r in short_flight.rows:
        w.row([int(r[0]), *map(float, r[1:])])
    w.close()
    log = read_flight_log(path, LIM)
    fl = short_flight.log
    assert log.kind == "mavaug-plant-csv" and log.rate_hz == pytest.approx(500.0)
    assert len(log.t_s) == len(fl.t_s)
    np.testing.assert_allclose(log.u_norm, fl.u_norm, atol=1e-9)
    np.testing.assert_allclose(log.omega_rad_s, fl.omega_rad_s, atol=1e-9)
    np.testing.assert_allclose(log.u_ref_norm, fl.u_ref_norm, atol=1e-9)
    assert log.torque_limit_nm == LIM


def test_the_companion_csv_is_saturated_u_b_plus_u_a(tmp_path):
    """The companion's tick CSV (records.csv_columns, TickLog.csv_row): u = sat(u_b + u_a)
    over the limit, the reference u_a over the limit; the law's columns after are ignored."""
    path = tmp_path / "companion.csv"
    w = CsvWriter(path, csv_columns(["sigma"], None))
    n = 400
    rng = np.random.default_rng(0)
    ub = rng.uniform(-2.5, 2.5, (n, 3)) * np.array(LIM) / 2.0
    ua = rng.uniform(-0.5, 0.5, (n, 3)) * np.array(LIM)
    om = rng.standard_normal((n, 3))
    for k in range(n):
        w.row(TickLog(time_usec=1_000_000 + 2000 * k, omega_rad_s=tuple(map(float, om[k])),
                      u_b_nm=tuple(map(float, ub[k])), u_a_nm=tuple(map(float, ua[k])),
                      euler_rad=(0.0, 0.0, 0.0),
                      engaged=True, gain=1.0, stale=False, fault=False, stale_events=0,
                      estimates={"sigma": [0.0, 0.0, 0.0]}, esc=None).csv_row(50.0))
    w.close()
    with open(path, "a") as fh:
        fh.write("1800000,1.8,50.0,0.1")   # a last line cut by a kill: dropped
    log = read_flight_log(path, LIM)
    assert log.kind == "mavaug-companion-csv" and len(log.t_s) == n
    assert log.t_s[0] == pytest.approx(1.0) and log.rate_hz == pytest.approx(500.0)
    lim = np.array(LIM)
    np.testing.assert_allclose(log.u_norm, np.clip(ub + ua, -lim, lim) / lim, atol=1e-9)
    np.testing.assert_allclose(log.u_ref_norm, ua / lim, atol=1e-9)
    np.testing.assert_allclose(log.omega_rad_s, om, atol=1e-9)


def test_bad_logs_get_one_line_naming_the_file(tmp_path):
    csv = tmp_path / "plant.csv"
    csv.write_text(",".join(TICK_COLUMNS) + "\n" + ",".join(["0"] * len(TICK_COLUMNS)) + "\n")
    with pytest.raises(FlightLogError, match=r"plant\.csv: .*--torque-limit-nm"):
        read_flight_log(csv)
    other = tmp_path / "other.csv"
    other.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(FlightLogError, match=r"other\.csv: not a mavaug tick CSV"):
        read_flight_log(other, LIM)
    bad = tmp_path / "bad.csv"
    bad.write_text(",".join(TICK_COLUMNS) + "\n" + ",".join(["x"] * len(TICK_COLUMNS)) + "\n")
    with pytest.raises(FlightLogError, match=r"line 2, column t_s: 'x' is not a number"):
        read_flight_log(bad, LIM)
    with pytest.raises(FlightLogError, match="no such file"):
        read_flight_log(tmp_path / "missing.ulg")
    with pytest.raises(FlightLogError, match="unknown log format '.txt'"):
        (tmp_path / "x.txt").write_text("hi")
        read_flight_log(tmp_path / "x.txt")
    with pytest.raises(FlightLogError, match="not a ULog"):
        (tmp_path / "x.ulg").write_bytes(b"\x00" * 64)
        read_flight_log(tmp_path / "x.ulg")
    with pytest.raises(FlightLogError, match="allowed three finite numbers > 0"):
        read_flight_log(csv, (2.0, 0.0, 1.0))


def test_the_densest_stretch_is_chosen():
    """A log at 10 Hz for 100 s with 6 s at 400 Hz inside (as PX4 logs a fast stretch): the
    fast stretch, its rate, and a note saying so."""
    slow = np.arange(0.0, 100.0, 0.1)
    fast = np.arange(40.0, 46.0, 0.0025)
    t = np.sort(np.concatenate([slow[(slow < 40.0) | (slow >= 46.0)], fast]))
    runs = dense_stretches(t)
    assert len(runs) == 1 and t[runs[0][0]] == pytest.approx(40.0)
    u = np.column_stack([np.sin(t), np.cos(t), t * 0])
    log = assemble("x.ulg", "ulog", t, u, t, u)
    assert log.rate_hz == pytest.approx(400.0, rel=0.01)
    assert log.t_s[0] == pytest.approx(40.0) and log.duration_s == pytest.approx(6.0, abs=0.01)
    assert any("stretch 40.00..46.00 s" in n for n in log.notes)
    np.testing.assert_allclose(np.diff(log.t_s), 1.0 / log.rate_hz, rtol=1e-9)
    assert stream_rate_hz(slow) == pytest.approx(10.0)


def test_the_grid_is_the_slower_stream_and_unix_stamps_count_from_zero():
    """Torque at 50 Hz, gyro at 250 Hz, stamped in Unix time: a 50 Hz grid from t = 0, the gyro
    interpolated onto it, both rates recorded."""
    t0 = 1.7e9
    tu = t0 + np.arange(0, 10, 0.02)
    tw = t0 + np.arange(0, 10, 0.004)
    u = np.column_stack([np.sin(tu - t0)] * 3)
    w = np.column_stack([np.cos(tw - t0)] * 3)
    log = assemble("x.ulg", "ulog", tu, u, tw, w)
    assert log.rate_hz == pytest.approx(50.0) and log.t_s[0] == 0.0
    assert log.streams["torque_rate_hz"] == pytest.approx(50.0)
    assert log.streams["rate_rate_hz"] == pytest.approx(250.0)
    np.testing.assert_allclose(log.omega_rad_s[:, 0], np.cos(log.t_s), atol=1e-4)
    with pytest.raises(FlightLogError, match="too few samples"):
        assemble("y.ulg", "ulog", tu[:5], u[:5], tw, w)
