"""Every mavaug and sitl-plant command starts in a fraction of a second: the CLI imports no heavy
library that only one command needs (scipy.signal for the certificate, Dask and pyarrow for
campaigns, matplotlib for figures). A slow start costs every system test its time and once made
a companion die in its imports under a signal. Checked by the modules loaded, not by a clock."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.integration

HEAVY = ("scipy.signal", "scipy.stats", "dask", "distributed", "pyarrow", "matplotlib", "mavsdk")


@pytest.mark.parametrize("module", ["mavaug.cli", "sitl_plant.cli", "mavaug.companion"])
def test_starting_a_program_imports_no_heavy_library(module):
    code = (f"import json, sys; import {module}; "
            f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == [], f"importing {module} loads {r.stdout.strip()}"


def test_the_connect_preflight_imports_neither_python_control_nor_scipy_signal():
    """The preflight of every ``mavaug connect`` certifies L1 with python-control's Pade
    approximant, taken from its own module (mavaug/analysis/linear.py): importing the package
    (scipy.signal, matplotlib's setup) cost every connect about 0.8 s."""
    code = ("import json, sys; from mavaug.analysis.preflight import preflight; "
            "from mavaug.config import load_scenario, law_for; sc = load_scenario('paper-load'); "
            "ok = preflight(law_for('l1', sc), sc.vehicle, 0.002).ok; "
            "print(json.dumps([ok, [m for m in ('control', 'scipy.signal') if m in sys.modules]]))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == [True, []], r.stdout
