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
