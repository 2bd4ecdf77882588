"""mavaug connect against an outside simulator: PyFlyt's QuadX through examples/pyflyt_bridge.

Opt-in (``pytest -m external``). The simulator is looked for in ``MAVAUG_PYFLYT_PYTHON`` (an
interpreter that imports PyFlyt and pymavlink; PyFlyt needs numpy < 2, so it usually lives in a
venv of its own: examples/pyflyt_bridge/README.md), else in this interpreter; without it every
test here is skipped with the reason.

Each fault is flown three times in lockstep over UDP on 127.0.0.1, ``mavaug connect --law off``,
``l1`` and ``mrac`` against ``bridge.py`` as real processes (examples/pyflyt_bridge/compare.py),
with the shipped law files and the bridge's seeded gyro noise. The figures are the bridge's over
the 3 s after the fault (bridge.py, ``window_metrics``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.external

ROOT = Path(__file__).resolve().parents[2]
COMPARE = ROOT / "examples" / "pyflyt_bridge" / "compare.py"
#: the shipped laws' motor chatter against the baseline's with no fault, at most this many times
#: it: the whole command (PyFlyt's height loop alone moves its common part by about 5 % a tick)
#: and its differential part, the part a chattering law moves. Here at 2ff0966: 1.00x and 1.08x
#: (L1), 1.00x and 1.03x (MRAC); the law files of f37c6d7 gave L1 2.35x differential (gyro noise
#: through its sigma estimate), those before it (28dfc25) 1.3x-1.6x and 37x-45x.
MAX_STEP_RATIO = 1.5
MAX_DIFF_STEP_RATIO = 1.5
_CACHE: dict = {}


def _sim_python() -> str:
    """An interpreter that imports PyFlyt and pymavlink, or skip with the reason."""
    env = os.environ.get("MAVAUG_PYFLYT_PYTHON")
    py = env or sys.executable
    r = subprocess.run([py, "-c", "import PyFlyt.core, pymavlink"], capture_output=True,
                       text=True, timeout=120)
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["?"])[-1]
        where = f"MAVAUG_PYFLYT_PYTHON={env}" if env else f"this interpreter ({py})"
        pytest.skip(f"PyFlyt is not importable by {where}: {last}. Install it in a venv of its "
                    "own (pip install PyFlyt pymavlink, or '.[external]'; "
                    "examples/pyflyt_bridge/README.md) and set MAVAUG_PYFLYT_PYTHON to its python")
    return py


def _rows(fault: str) -> dict:
    """law -> the bridge's figures for ``fault`` (off, l1, mrac), flown once per module."""
    if fault not in _CACHE:
        py = _sim_python()
        r = subprocess.run([sys.executable, str(COMPARE), "--sim-python", py, "--faults", fault,
                            "--json", "--bridge-arg=--ls-timeout=5"], capture_output=True,
                           text=True, timeout=110, cwd=ROOT)
        assert r.returncode == 0, r.stderr[-4000:]
        _CACHE[fault] = {row["law"]: row for row in json.loads(r.stdout.splitlines()[-1])}
    rows = _CACHE[fault]
    for law, row in rows.items():  # every tick was answered and flew the companion's u_a
        assert row["lockstep_misses"] == 0, (law, row)
        assert row["ua_applied_ticks"] == row["ticks"] > 0, (law, row)
    return rows


@pytest.mark.parametrize("fault", ["load", "thrust-loss"])
def test_the_shipped_laws_cut_the_attitude_error_after_the_fault(fault):
    rows = _rows(fault)
    off = rows["off"]["avg_err_deg"]
    assert off > 1.0, rows["off"]   # the fault tilts the baseline by degrees
    for law in ("l1", "mrac"):
        assert rows[law]["avg_err_deg"] < off, (law, rows[law], rows["off"])


def test_the_shipped_laws_do_not_chatter_the_motors_without_a_fault():
    rows = _rows("none")
    off = rows["off"]
    assert off["diff_step_rms_pct"] > 0.0, off   # the gyro noise moves the baseline too
    for law in ("l1", "mrac"):
        row = rows[law]
        assert row["motor_step_rms_pct"] <= MAX_STEP_RATIO * off["motor_step_rms_pct"], (law, row)
        assert row["diff_step_rms_pct"] <= MAX_DIFF_STEP_RATIO * off["diff_step_rms_pct"], \
            (law, row)
