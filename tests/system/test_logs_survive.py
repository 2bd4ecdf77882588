"""Logs survive: SIGKILL leaves readable logs; a log that cannot be written is a
clear error at start; a disk that fills mid-run stops logging, not control.

The 100-kill version is ``benchmarks/bench_kill_logs.py`` (it also measures how much a kill loses,
a wall-clock figure); its trial runner, ``tests/support/kill_logs.py``, is used here.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest
from conftest import MAVAUG, PLANT, ROOT, _env, free_port
from support import kill_logs

pytestmark = pytest.mark.system


# ---------------------------------------------------------------------------------------------
# SIGKILL


TRIALS = [("mavaug", False, 0.37), ("mavaug", True, 0.61), ("plant", False, 0.29),
          ("plant", True, 0.45)]


@pytest.fixture(scope="module")
def sigkill_trials(tmp_path_factory):
    """The four trials below, run at once (each pair has its own port and directory; what is
    checked is what the logs hold, which no timing changes): trial -> result or exception."""
    base = tmp_path_factory.mktemp("sigkill")

    def one(victim, lockstep, extra_s):
        # the kill comes extra_s after the victim's two files were each seen to grow three
        # times after their first content: the logs are written while the program runs, not at
        # its exit (lost=False: how much a kill loses is the benchmark's wall-clock figure)
        return kill_logs.run_trial(base / f"{victim}-{lockstep}", victim, lockstep, extra_s,
                                   dump=True, after_logging=True, after_flushes=3, lost=False)

    with ThreadPoolExecutor(len(TRIALS)) as pool:
        runs = {t: pool.submit(one, *t) for t in TRIALS}
        return {t: f.exception() or f.result() for t, f in runs.items()}


@pytest.mark.parametrize("victim,lockstep,extra_s", TRIALS)
def test_sigkill_while_logging_leaves_logs_readable(sigkill_trials, victim, lockstep, extra_s):
    r = sigkill_trials[(victim, lockstep, extra_s)]
    if isinstance(r, BaseException):
        raise r
    tl, cv = r["tlog"], r["csv"]
    assert r["early_exit"] is None                      # killed while running
    # pymavlink (mavutil and mavlogdump.py) reads every complete record, no BAD_DATA, no error
    assert tl["ok"], tl["error"]
    assert tl["records"] > 10 and tl["bad_data"] == 0
    assert r["tlog_gap_s"] is not None                  # records were on disk at the kill
    # the csv module reads every complete row with the header's columns, all numbers
    assert cv["ok"], cv["error"]
    assert cv["rows"] > 10
    # how old the oldest record lost at the kill is (0.2 s flushes: ~0.2 s, at most 1 s) is a
    # wall-clock figure: benchmarks/bench_kill_logs.py measures it over 100 kills
    assert r["survivor_rc"] == 0


def test_pymavlink_reads_a_tlog_cut_at_any_byte_to_its_last_complete_record(tmp_path):
    os.environ.setdefault("MAVLINK20", "1")
    from mavaug.mavlink import codec
    from mavaug.mavlink.logs.tlog import TlogWriter
    enc = codec.Encoder(*codec.COMPANION)
    path = tmp_path / "a.tlog"
    with TlogWriter(path) as w:
        for k in range(40):
            w.write_many([enc.set_actuator_control_target(2000 * k, (0.1, -0.2, 0.0)),
                          enc.named_value_float(2 * k, "mvg_gain", 1.0)], 1.7e9 + 0.002 * k)
    data = path.read_bytes()
    n_all, end = kill_logs.walk_tlog(data)
    assert n_all == 80 and end == len(data)
    cut = tmp_path / "cut.tlog"
    for size in range(len(data) - 3 * 40, len(data) + 1):   # inside the last records
        cut.write_bytes(data[:size])
        n, _ = kill_logs.walk_tlog(data[:size])
        msgs = kill_logs.read_tlog(cut)
        assert [m[1] for m in msgs].count("BAD_DATA") == 0
        assert len(msgs) == n


# ---------------------------------------------------------------------------------------------
# start-up checks


def _mount_tmpfs(path, opts):
    path.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(path)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")


def _umount(path):
    subprocess.run(["umount", "-l", str(path)], capture_output=True)


@pytest.fixture
def small_fs(tmp_path):
    """A 256 KiB tmpfs (root only)."""
    d = tmp_path / "small"
    _mount_tmpfs(d, "size=256k")
    yield d
    _umount(d)


def _bad_path(case, tmp_path, request):
    if case == "missing directory":
        return tmp_path / "no" / "such" / "dir" / "x.log", "No such file or directory", {}
    if case == "a directory":
        return tmp_path, "it is a directory", {}
    if case == "permission denied":
        d = tmp_path / "locked"
        d.mkdir(mode=0o555)
        if os.geteuid() == 0:   # root ignores the mode: run as nobody
            if not shutil.which("setpriv"):
                pytest.skip("root, and no setpriv to run as another user")
            prefix = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]
            # nobody must be able to read the checkout (a clone under a 0700 mktemp dir is not)
            probe = subprocess.run(prefix + [sys.executable, "-c", "import mavaug, sitl_plant"],
                                   capture_output=True, text=True, cwd="/")
            if probe.returncode != 0:
                pytest.skip("user nobody cannot import the project from this checkout: "
                            + (probe.stderr.strip().splitlines() or ["?"])[-1])
            return d / "x.log", "Permission denied", {"prefix": prefix}
        return d / "x.log", "Permission denied", {}
    if case == "read-only file system":
        d = tmp_path / "ro"
        _mount_tmpfs(d, "ro,size=64k")
        request.addfinalizer(lambda: _umount(d))
        return d / "x.log", "Read-only file system", {}
    if case == "full disk":
        d = tmp_path / "full"
        _mount_tmpfs(d, "size=64k")
        request.addfinalizer(lambda: _umount(d))
        with open(d / "filler", "wb") as fh:
            try:
                fh.write(bytes(1 << 20))
                fh.flush()
            except OSError:
                pass
        return d / "x.log", "No space left on device", {}
    if case == "/dev/full":
        return "/dev/full", "No space left on device", {}
    raise AssertionError(case)


CASES = ["missing directory", "a directory", "permission denied", "read-only file system",
         "full disk", "/dev/full"]


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("program", ["mavaug", "sitl-plant"])
def test_a_log_that_cannot_be_written_is_a_one_line_error_at_start_exit_2(tmp_path, request,
                                                                         program, case):
    path, reason, kw = _bad_path(case, tmp_path, request)
    # --log for one program, --csv for the other, swapped from case to case: both get covered
    opt = ("--log", "--csv")[(CASES.index(case) + (program == "mavaug")) % 2]
    port = free_port()
    if program == "mavaug":
        argv = MAVAUG + ["connect", f"udp:127.0.0.1:{port}", "--heartbeat-timeout", "5",
                         opt, str(path)]
    else:
        argv = PLANT + ["--realtime", "--duration", "5", "--out", f"udpout:127.0.0.1:{port}",
                        opt, str(path)]
    env = _env()
    if kw.get("prefix"):
        env["PYTHONDONTWRITEBYTECODE"] = "1"
        argv = kw["prefix"] + argv
    r = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=str(ROOT), timeout=60)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    # the output paths are checked before anything starts, and the line names the option
    assert lines[0].startswith(f"{program}: error: {opt} '{path}': cannot write"), lines[0]
    assert reason in lines[0]
    # it failed before anything ran: mavaug did not start waiting for a vehicle
    assert "waiting for the vehicle" not in r.stdout


# ---------------------------------------------------------------------------------------------
# the disk fills during the run


def _lockstep_pair(tmp_path, tag, mavaug_logs, plant_tlog):
    """A lockstep paper-load run of 4 s of vehicle time (the plant's --duration) with a generous
    tick timeout; mavaug runs until the plant has finished, then gets SIGINT."""
    port = free_port()
    pcsv = tmp_path / f"plant_{tag}.csv"
    plant = subprocess.Popen(PLANT + ["--lockstep", "--wait-companion", "60", "--lockstep-timeout",
                                      "30", "--scenario", "paper-load", "--duration", "4",
                                      "--out", f"udpout:127.0.0.1:{port}", "--csv", str(pcsv),
                                      "--log", str(plant_tlog), "--quiet"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=_env(), cwd=str(ROOT))
    out, err = tmp_path / f"mavaug_{tag}.out", tmp_path / f"mavaug_{tag}.err"
    with open(out, "wb") as fo, open(err, "wb") as fe:
        mp = subprocess.Popen(MAVAUG + ["connect", f"udp:127.0.0.1:{port}", "--law", "l1",
                                        "--config", "paper-load", "--status-period", "0.25",
                                        "--heartbeat-timeout", "60", "--log", str(mavaug_logs[0]),
                                        "--csv", str(mavaug_logs[1])],
                              stdout=fo, stderr=fe, env=_env(), cwd=str(ROOT))
        try:
            p_out, p_err = plant.communicate(timeout=90)
            mp.send_signal(signal.SIGINT)
            mp.wait(60)
        finally:
            for q in (plant, mp):
                if q.poll() is None:
                    q.kill()
                    q.wait(10)
    m = subprocess.CompletedProcess(mp.args, mp.returncode, out.read_text(), err.read_text())
    return m, plant.returncode, p_err, pcsv


def test_a_disk_that_fills_mid_run_stops_logging_not_control(tmp_path, small_fs):
    full = _lockstep_pair(tmp_path, "full", (small_fs / "m.tlog", small_fs / "m.csv"),
                          small_fs / "plant.tlog")
    clean = _lockstep_pair(tmp_path, "clean", (tmp_path / "m.tlog", tmp_path / "m.csv"),
                           tmp_path / "plant.tlog")
    for m, prc, perr, _ in (full, clean):
        assert m.returncode == 0 and prc == 0, (m.stdout, m.stderr, perr)
        assert "ticks (4.000 s vehicle time)" in perr and "lockstep misses 0" in perr, perr
    m, _, perr, pcsv = full
    # control went on: the vehicle flew exactly what it flew with room on the disk (lockstep is
    # deterministic), every tick answered
    assert pcsv.read_bytes() == clean[3].read_bytes()
    assert "done: 2000 ticks" in m.stdout
    # and the failure is said once at the time, in each status line after, and in the summaries
    assert m.stdout.count("log error: ") >= 1 and "control goes on" in m.stdout
    assert "No space left on device" in m.stdout
    # each status line after says so; the vehicle's end of the run (0.2 s of wall time here, in
    # lockstep) may come before the first 0.25 s status period is over
    out = m.stdout.splitlines()
    k = next(i for i, ln in enumerate(out) if "log error: " in ln)
    assert all("LOG STOPPED:" in ln and "records dropped" in ln for ln in out[k:]
               if ln.startswith("mavaug: t="))
    assert "records dropped)" in m.stderr
    assert "sitl-plant: log error:" in perr and "LOG STOPPED:" in perr
    dropped = [int(x.split("(")[-1].split()[0]) for x in m.stderr.splitlines()
               if "records dropped)" in x]
    assert dropped and all(d > 100 for d in dropped)
    # what did reach the small disk reads to its last complete record
    for f in ("m.tlog", "plant.tlog"):
        t = kill_logs.check_tlog(small_fs / f, dump=False)
        assert t["ok"] and t["torn_bytes"] == 0 and t["records"] > 0, t
    c = kill_logs.check_csv(small_fs / "m.csv", "time_usec")
    assert c["ok"] and c["torn"] == 0, c
    # and the clean run's logs did not drop anything
    assert "LOG STOPPED" not in clean[0].stdout and "LOG STOPPED" not in clean[2]
