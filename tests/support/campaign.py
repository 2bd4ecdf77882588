"""Helpers for the campaign tests: a tiny spec, the CLI as a process, tables to compare."""

from __future__ import annotations

import dataclasses
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
MAVAUG = [PY, "-c", "import sys; from mavaug.cli import main; sys.argv[0] = 'mavaug'; main()"]
DASK = Path(PY).parent / "dask"

#: a tiny campaign: episodes of 1 s, every law, events and the delay onset inside [0.2, 0.8] s
TINY = """\
[campaign]
name = "tiny"
scenario = "paper-load"
duration_s = {duration_s}
episodes = {episodes}
seed = {seed}
laws = ["off", "l1", "mrac"]
batch_episodes = {batch}

[reference]
kinds = ["pulse", "step"]
amplitudes_deg = [20.0, 30.0]
start_s = 0.1
period_s = 0.8

[load]
count = [0, 2]
mass_kg = [0.0, 0.8]
t_s = [0.2, 0.8]

[thrust_loss]
count = [0, 2]
d_pct = [-30.0, 0.0]
t_s = [0.2, 0.8]

[mismatch]
inertia_scale = [0.8, 1.25]
motor_lag_s = [0.012, 0.02]
extra_delay_s = [{delay_lo}, {delay_hi}]
delay_onset_s = [0.2, 0.8]
"""


def write_spec(path: Path, episodes: int = 4, seed: int = 5, batch: int = 1,
               duration_s: float = 1.0, delay: tuple[float, float] = (0.0, 0.006)) -> Path:
    """Write the tiny spec to ``path``; return it."""
    path.write_text(TINY.format(episodes=episodes, seed=seed, batch=batch,
                                duration_s=duration_s, delay_lo=delay[0], delay_hi=delay[1]))
    return path


def env(**extra) -> dict:
    """The environment of a child process: this checkout first on the path, unbuffered."""
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    e["PYTHONUNBUFFERED"] = "1"
    e.update(extra)
    return e


def free_tcp_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _same(v):
    return "nan" if isinstance(v, float) and v != v else v


def rows_comparable(rows: list[dict]) -> list[dict]:
    """Rows without the run time (the one column that is wall time), NaN as "nan" so that
    equal rows compare equal."""
    return [{k: _same(v) for k, v in r.items() if k != "run_s"} for r in rows]


def comparable(table) -> list[dict]:
    """:func:`rows_comparable` of a pyarrow table's rows."""
    return rows_comparable(table.to_pylist())


def wait_for(pred, timeout_s: float, what: str, proc: subprocess.Popen | None = None,
             poll_s: float = 0.05):
    """Wait until ``pred()`` is truthy (return it); fail after ``timeout_s`` or if ``proc``
    exits first."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"{what}: the process exited with {proc.returncode} first")
        time.sleep(poll_s)
    raise AssertionError(f"{what}: not within {timeout_s} s")


def with_delay_events(scenario, grow=(0.3, 0.012), shrink=(0.6, 0.002)):
    """``scenario`` with two delay events of its own: the extra delay set to grow[1] s at
    grow[0] s, then to shrink[1] s at shrink[0] s (the campaign's onset may fall between)."""
    from mavaug.config import EventConfig

    evs = (*scenario.config.events, EventConfig(t_s=grow[0], kind="delay", delay_s=grow[1]),
           EventConfig(t_s=shrink[0], kind="delay", delay_s=shrink[1]))
    return dataclasses.replace(scenario, config=dataclasses.replace(scenario.config, events=evs))
