"""Helpers for the system tests: real processes (sitl-plant, mavaug) over UDP on 127.0.0.1."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from support.procenv import child_env

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
MAVAUG = [PY, "-c", "import sys; from mavaug.cli import main; sys.argv[0] = 'mavaug'; main()"]
PLANT = [PY, "-m", "sitl_plant.cli"]


def free_port() -> int:
    from mavaug.mavlink.links.udp import free_udp_port
    return free_udp_port()


def _env():
    return child_env(ROOT)


class Proc:
    """A child process with its stdout/stderr in files (no pipe can fill up and block it)."""

    def __init__(self, argv, workdir: Path, name: str, stdin=None):
        self.name = name
        self.out_path = workdir / f"{name}.out"
        self.err_path = workdir / f"{name}.err"
        self._out = open(self.out_path, "wb")
        self._err = open(self.err_path, "wb")
        self.p = subprocess.Popen(argv, stdout=self._out, stderr=self._err, env=_env(),
                                  cwd=str(ROOT), stdin=stdin)

    def wait(self, timeout=60.0) -> int:
        try:
            return self.p.wait(timeout)
        finally:
            self._out.flush()
            self._err.flush()

    def poll(self):
        return self.p.poll()

    def signal(self, sig):
        self.p.send_signal(sig)

    def kill(self):
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait(10)

    @property
    def out(self) -> str:
        self._out.flush()
        return self.out_path.read_text(errors="replace")

    @property
    def err(self) -> str:
        self._err.flush()
        return self.err_path.read_text(errors="replace")

    def close(self):
        self.kill()
        self._out.close()
        self._err.close()


class Procs:
    """Processes started in ``workdir`` (their output files there); :meth:`close` kills them."""

    def __init__(self, workdir: Path):
        self.all = []
        self.dir = workdir

    def start(self, argv, name, **kw):
        p = Proc(argv, self.dir, name, **kw)
        self.all.append(p)
        return p

    def plant(self, *args, name="plant"):
        return self.start(PLANT + [str(a) for a in args], name)

    def mavaug(self, *args, name="mavaug"):
        return self.start(MAVAUG + [str(a) for a in args], name)

    def run_mavaug(self, *args, timeout=60.0, name="cmd"):
        r = subprocess.run(MAVAUG + [str(a) for a in args], capture_output=True, text=True,
                           env=_env(), cwd=str(ROOT), timeout=timeout)
        return r

    def close(self):
        for p in self.all:
            p.close()


@pytest.fixture
def procs(tmp_path):
    """Start processes with ``procs.plant(...)``, ``procs.mavaug(...)``; all killed at the end."""
    ps = Procs(tmp_path)
    yield ps
    ps.close()


def wait_for(pred, timeout=30.0, every=0.05, what="condition"):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(every)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def read_csv(path) -> np.ndarray:
    """All complete rows of a CSV that may still be being written."""
    text = Path(path).read_text()
    lines = text.splitlines()
    if not text.endswith("\n"):
        lines = lines[:-1]
    if len(lines) < 2:
        return np.zeros(0, dtype=[(n, float) for n in (lines[0].split(",") if lines else ["x"])])
    names = lines[0].split(",")
    data = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    return np.rec.fromarrays(data.T, names=names)


def csv_last(path, col):
    """``col`` of the last complete row of a CSV that may still be being written (None before
    one): reads its two ends only (:func:`csv_ends`), cheap to poll on a long run."""
    try:
        ends = csv_ends(path)
    except ValueError:
        return None
    return None if ends is None else ends[1][col]


VEHICLE_TOML = ROOT / "configs" / "vehicle.toml"


def scenario_file(tmp_path, name, body: str) -> Path:
    """A scenario TOML in tmp_path on configs/vehicle.toml (given by absolute path)."""
    p = tmp_path / f"{name}.toml"
    p.write_text(f'[scenario]\nname = "{name}"\nvehicle = "{VEHICLE_TOML.as_posix()}"\n' + body)
    return p


def load_scenario_file(tmp_path, duration_s: float, load_at_s: float = 0.5) -> Path:
    """Zero reference, 0.5 kg on arm 3 at ``load_at_s``: u_a settles near -1.37 N m (pitch)."""
    return scenario_file(tmp_path, "load", f"duration_s = {duration_s}\n[[events]]\n"
                         f't_s = {load_at_s}\nkind = "load"\narm = 3\nmass_kg = 0.5\n')


SIGKILL = signal.SIGKILL
SIGINT = signal.SIGINT
SIGTERM = signal.SIGTERM


def csv_ends(path):
    """``(first, last)``: the first and the last complete data row of a CSV that may still be
    being written, each a dict column -> float; None while it has no complete data row (or does
    not exist). Reads the header, the first row and the file's last 64 KiB only: cheap to poll
    while a process writes at 500 rows/s (``read_csv`` parses every row)."""
    try:
        with open(path, "rb") as fh:
            head = fh.readline()
            first = fh.readline()
            if not head.endswith(b"\n") or not first.endswith(b"\n"):
                return None
            size = fh.seek(0, 2)
            start = max(len(head), size - 65536)
            fh.seek(start)
            tail = fh.read(size - start)
    except FileNotFoundError:
        return None
    lines = tail.split(b"\n")[:-1]          # what follows the last "\n" is not complete yet
    if start > len(head):
        lines = lines[1:]                   # the first one may be cut by the seek
    names = head.decode().rstrip("\n").split(",")

    def row(line):
        vals = line.decode().split(",")
        return dict(zip(names, map(float, vals))) if len(vals) == len(names) else None

    last = next((r for r in map(row, reversed(lines)) if r is not None), None)
    a = row(first.rstrip(b"\n"))
    return (a, last) if a is not None and last is not None else None
