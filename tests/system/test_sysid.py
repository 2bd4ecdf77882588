"""`mavaug sysid` against `sitl-plant --lockstep` (a 3-DOF x quadrotor) over UDP.

The excitation is a law, flown by the companion runtime: a pitch chirp of 20 % of the torque
limit from 1 to 8 Hz over 10 s, while the vehicle's baseline holds attitude. The log has the
chirp on pitch and nothing elsewhere, its spectrum covers the band, u_a never exceeds FRAC x the
limit, starts and ends at 0, and moves no more than the rate limit a tick while the augmenter
ramps. With a tiny attitude limit the run aborts: one line, exit status 4, u_a ramped out at
the rate limit, and the logs complete.
"""

from __future__ import annotations

import json
import math
import re
from concurrent.futures import ThreadPoolExecutor
from signal import SIGCONT, SIGSTOP

import numpy as np
import pytest
from conftest import ROOT, Procs, csv_last, free_port, read_csv, wait_for

from mavaug.companion.ticklog import csv_columns
from mavaug.config import load_vehicle
from mavaug.mavlink import codec
from support.tlog_read import tlog_records

pytestmark = pytest.mark.system

VEHICLE = ROOT / "tests" / "support" / "sysid_vehicle.toml"
FRAC, F_MIN_HZ, F_MAX_HZ, DURATION_S = 0.2, 1.0, 8.0, 10.0
LIMIT_NM = 2.0                            # pitch torque limit (TRQ_LIM_P of the vehicle)
DT_S = 0.002                              # 500 Hz
RATE_STEP_NM = 5.0 * LIMIT_NM * DT_S      # rate_limit_frac_per_s x limit x one period: 1 %
LEAD_S = 1.0                              # the plan's rest before the window (engage ramp)
SYSID = ["--axis", "pitch", "--duration", DURATION_S, "--amplitude", FRAC, "--f-min", F_MIN_HZ,
         "--f-max", F_MAX_HZ, "--quiet"]


#: the paper's vehicle in 3-DOF, and a 450-class quadrotor of the vehicle family (pitch limit
#: 1.17 N m, lighter and softer: the same FRAC swings it ~12 deg where the first moves 0.5 deg)
VEHICLES = {"paper-3dof": VEHICLE, "quad-450": ROOT / "configs" / "vehicles" / "quad-450.toml"}


def _fly(procs, tmp_path, *extra, vehicle=VEHICLE):
    port = free_port()
    plant_csv, plant_json = tmp_path / "plant.csv", tmp_path / "plant.json"
    log, tlog = tmp_path / "sysid.csv", tmp_path / "sysid.tlog"
    plant = procs.plant("--lockstep", "--config", vehicle, "--duration", 14.0,
                        "--out", f"udpout:127.0.0.1:{port}", "--wait-companion", 60,
                        "--csv", plant_csv, "--stats-json", plant_json, "--quiet")
    r = procs.run_mavaug("sysid", f"udp:127.0.0.1:{port}", *SYSID, "--log", log, "--tlog", tlog,
                         *extra, timeout=100)
    assert plant.wait(60) == 0, plant.err
    return r, read_csv(log), log, tlog, read_csv(plant_csv), json.loads(plant_json.read_text())


def _ticks_in(line: str) -> int:
    return int(re.search(r"\((\d+) ticks", line).group(1))


@pytest.fixture(scope="module")
def chirp_flights(tmp_path_factory):
    """The chirp on each of VEHICLES, flown at once (lockstep: a run's numbers do not depend on
    the wall clock; each pair has its own port and directory): name -> future of _fly's result
    and the run's directory."""
    runs = {}
    with ThreadPoolExecutor(len(VEHICLES)) as pool:
        for name, vehicle in VEHICLES.items():
            ps = Procs(tmp_path_factory.mktemp(f"chirp-{name}"))
            runs[name] = (pool.submit(_fly, ps, ps.dir, "--config", vehicle,
                                      "--max-attitude-deg", 30, vehicle=vehicle), ps)
        yield runs
        for _, ps in runs.values():
            ps.close()


@pytest.mark.parametrize("name", list(VEHICLES))
def test_sysid_injects_a_pitch_chirp_that_covers_the_band_within_the_limits(chirp_flights,
                                                                            name):
    vehicle = VEHICLES[name]
    limit_nm = load_vehicle(vehicle).torque_limit_nm[1]       # the vehicle's TRQ_LIM_P
    rate_step_nm = 5.0 * limit_nm * DT_S
    run, ps = chirp_flights[name]
    r, c, log, tlog, p, pst = run.result()
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    axis = [ln for ln in lines if ln.startswith("sysid: pitch: chirp")]
    assert len(axis) == 1, r.stdout
    assert (f"1-8 Hz, {FRAC * limit_nm:.4g} N m (20 % of {limit_nm:g} N m), 10 s from t = 1 s"
            in axis[0])
    done = lines[-1]
    assert done.startswith(f"sysid: done: log {log}") and done.endswith(f"mavaug identify {log}")

    # the log: the companion's tick CSV as it is, the law's own columns after it
    names = list(c.dtype.names)
    assert names[:20] == csv_columns([], None)
    assert names[20:] == [f"{n}_{a}_{u}" for n, u in (("exc", "nm"), ("exc_f", "hz"))
                          for a in ("roll", "pitch", "yaw")]
    assert len(c) == _ticks_in(done) >= int((LEAD_S + DURATION_S + 1.0) / DT_S) - 5
    assert np.all(np.diff(c["time_usec"]) == DT_S * 1e6)            # every tick, in order
    ua = c["u_a_pitch_nm"]
    a_nm = FRAC * limit_nm
    assert np.all(c["u_a_roll_nm"] == 0.0) and np.all(c["u_a_yaw_nm"] == 0.0)
    assert np.max(np.abs(ua)) <= a_nm                                 # never beyond FRAC x limit
    assert np.max(np.abs(ua)) >= 0.99 * a_nm
    assert abs(ua[0]) < 1e-9 and abs(ua[-1]) < 1e-9                  # ramped at both ends
    assert np.all(c["fault"] == 0) and np.all(c["stale"] == 0)

    # the chirp covers the band: 95 % of u_a's energy in [f_min, f_max], and every half
    # octave of it holds at least 5 % (a log chirp puts 1/6 in each of these 6)
    n = 1 << 16
    pw = np.abs(np.fft.rfft(ua, n)) ** 2
    f = np.fft.rfftfreq(n, DT_S)

    def share(lo, hi):
        return pw[(f >= lo) & (f < hi)].sum() / pw.sum()

    assert share(F_MIN_HZ, F_MAX_HZ) >= 0.95
    edges = F_MIN_HZ * 2.0 ** np.arange(0.0, 3.01, 0.5)
    shares = [share(lo, hi) for lo, hi in zip(edges[:-1], edges[1:])]
    assert min(shares) >= 0.05, shares
    # ... on the chirp's schedule: the law's instantaneous frequency sweeps f_min to f_max
    t_law = (c["time_usec"] - c["time_usec"][0]) * 1e-6 + DT_S
    inside = (t_law > LEAD_S) & (t_law < LEAD_S + DURATION_S)
    np.testing.assert_allclose(c["exc_f_pitch_hz"][inside],
                               F_MIN_HZ * (F_MAX_HZ / F_MIN_HZ) ** ((t_law[inside] - LEAD_S)
                                                                    / DURATION_S), rtol=1e-6)

    # the augmenter's engage ramp (gain < 1) moves u_a at most the rate limit a tick, and so
    # does the taper-in, at f_min; the taper-out keeps |u_a| under A w(tau)
    step = np.abs(np.diff(ua))
    ramp = c["gain"][1:] < 1.0
    assert np.count_nonzero(ramp) >= 200
    assert np.max(step[ramp]) <= rate_step_nm
    taper_in = t_law[1:] < LEAD_S + 1.0
    assert np.max(step[taper_in]) <= rate_step_nm
    tau = LEAD_S + DURATION_S - t_law
    out = (tau > 0) & (tau < 1.0)
    w = 0.5 * (1 - np.cos(np.pi * tau[out]))
    assert np.all(np.abs(ua[out]) <= a_nm * w + 1e-12)
    # no jump anywhere: no step above the chirp's own slope at f_max
    assert np.max(step) <= a_nm * 2 * math.pi * F_MAX_HZ * DT_S * 1.01

    # the vehicle flew it: its applied pitch u_a is the companion's, tick by tick (float32)
    assert pst["lockstep_misses"] <= 1              # the one after the companion left
    t_plant = np.round(p["t_s"] * 1e6).astype(np.int64)
    idx = np.searchsorted(t_plant, c["time_usec"].astype(np.int64))
    assert np.all(t_plant[idx] == c["time_usec"].astype(np.int64))
    np.testing.assert_allclose(p["u_a_pitch_nm"][idx], ua, rtol=1e-6, atol=1e-7)
    assert np.max(np.abs(p["pitch_rad"][idx])) > math.radians(0.1)  # and it moved

    # the tlog holds every answer
    tx = [s for _, s in tlog_records(tlog) if type(s) is codec.SetActuatorTarget]
    assert len(tx) == len(c)


def test_sysid_aborts_on_the_attitude_limit_ramps_u_a_out_and_completes_its_logs(procs,
                                                                                  tmp_path):
    limit_deg = 0.25
    r, c, log, tlog, _, _ = _fly(procs, tmp_path, "--max-attitude-deg", limit_deg)
    assert r.returncode == 4, r.stdout + r.stderr
    said = [ln for ln in (r.stdout + r.stderr).splitlines() if "aborted" in ln]
    assert len(said) == 1 and said == r.stderr.splitlines(), r.stderr
    line = said[0]
    m = re.match(r"sysid: aborted at t = (\d+\.\d) s on pitch: pitch attitude (-?\d+\.\d+) deg "
                 r"beyond the 0.25 deg limit; u_a ramped out; log (\S+) \((\d+) ticks\)", line)
    assert m, line
    t_abort_s = float(m.group(1))
    assert LEAD_S < t_abort_s < LEAD_S + DURATION_S
    assert abs(float(m.group(2))) > limit_deg
    assert m.group(3) == str(log)

    # the log is complete: every answered tick, the last line whole (read_csv drops a partial)
    assert log.read_text().endswith("\n") and len(c) == int(m.group(4))
    fault = c["fault"] == 1
    k = int(np.argmax(fault))                  # the first tick flown with the latch
    assert k > 0 and np.all(fault[k:])
    pitch_deg = np.degrees(np.abs(c["pitch_rad"]))
    # the tick before it was the first beyond the limit, at the time the line says
    assert pitch_deg[k - 1] > limit_deg and np.all(pitch_deg[:k - 1] <= limit_deg)
    t_law = (c["time_usec"] - c["time_usec"][0]) * 1e-6 + DT_S
    assert abs(t_law[k - 1] - t_abort_s) <= 0.05 + 1e-9
    ua = c["u_a_pitch_nm"]
    assert abs(ua[k - 1]) > 5 * RATE_STEP_NM            # there was something to ramp out
    # the ramp-out: no step larger than 1 % of the limit per tick, down to 0, held there
    steps = np.abs(np.diff(ua[k - 1:]))
    assert np.max(steps) <= RATE_STEP_NM * (1 + 1e-9)
    zero = np.nonzero(ua == 0.0)[0]
    z = int(zero[zero >= k][0])
    assert np.all(ua[z:] == 0.0)
    assert z - (k - 1) >= int(abs(ua[k - 1]) / RATE_STEP_NM)    # it took the ramp's ticks
    assert (len(c) - z) * DT_S >= 0.5 - 1e-9                    # then 0.5 s at 0 in the log
    assert np.all(c["u_a_roll_nm"] == 0.0) and np.all(c["u_a_yaw_nm"] == 0.0)
    # the tlog is complete too: every answer in the CSV is in it
    tx = [s for _, s in tlog_records(tlog) if type(s) is codec.SetActuatorTarget]
    assert len(tx) == len(c)


def test_sysid_aborts_when_the_link_goes_stale_and_fades_u_a_out_at_the_rate_limit(procs,
                                                                                   tmp_path):
    port = free_port()
    log, tlog = tmp_path / "sysid.csv", tmp_path / "sysid.tlog"
    plant = procs.plant("--lockstep", "--config", VEHICLE, "--duration", 40.0,
                        "--out", f"udpout:127.0.0.1:{port}", "--wait-companion", 60, "--quiet")
    m = procs.mavaug("sysid", f"udp:127.0.0.1:{port}", *SYSID[:2], "--duration", 30.0,
                     *SYSID[4:], "--log", log, "--tlog", tlog)
    # inside the pitch window, then the vehicle freezes: no tick comes
    wait_for(lambda: (csv_last(log, "t_s") or 0.0) > LEAD_S + 1.5, 60, what="the chirp")
    plant.signal(SIGSTOP)
    try:
        assert m.wait(60) == 4, m.out + m.err
    finally:
        plant.signal(SIGCONT)
    said = m.err.splitlines()
    assert len(said) == 1, m.err
    mt = re.match(r"sysid: aborted at t = (\d+\.\d) s on pitch: the link went stale: no tick "
                  r"from the vehicle for 1 s; u_a ramped out; log \S+ \((\d+) ticks\)", said[0])
    assert mt, said[0]
    c = read_csv(log)
    assert len(c) == int(mt.group(2))                      # every answered tick, flushed
    t_last_us = int(c["time_usec"][-1])
    t_law = (t_last_us - c["time_usec"][0]) * 1e-6 + DT_S
    assert abs(t_law - float(mt.group(1))) <= 0.05 + 1e-9
    # the tlog: the last tick's answer, then the stale fade echoing it, 1 % of the limit a step
    tx = [s for _, s in tlog_records(tlog) if type(s) is codec.SetActuatorTarget]
    echo = [s.torque_norm[1] * LIMIT_NM for s in tx if s.time_usec == t_last_us]
    assert echo[0] == pytest.approx(c["u_a_pitch_nm"][-1], abs=1e-6)    # float32 on the wire
    u = np.array(echo)
    zero = np.flatnonzero(u == 0.0)
    assert len(zero) and np.all(u[zero[0]:] == 0.0)
    assert np.max(np.abs(np.diff(u))) <= RATE_STEP_NM * (1 + 1e-6) + 1e-6
    assert zero[0] >= int(abs(u[0]) / RATE_STEP_NM)
    assert len(tx) == len(c) + len(echo) - 1               # nothing but answers and the fade
    assert plant.wait(60) == 0, plant.err


def test_sysid_refuses_an_amplitude_beyond_the_bound_in_one_line(procs):
    r = procs.run_mavaug("sysid", "udp:127.0.0.1:9", "--axis", "pitch", "--amplitude", 0.5)
    assert r.returncode == 2
    assert r.stderr.splitlines() == [
        "mavaug: error: Invalid value for '--amplitude': '0.5' is out of range; allowed: a finite "
        "number in (0, 0.3]"], r.stderr
