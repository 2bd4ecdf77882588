"""The two MAVLink sessions through an in-memory pipe (mavaug/pipe.py) fly as the in-process
engine does, to the wire's float32 rounding; the system test of the demo shows that over UDP
they give the same rows bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from mavaug import engine, pipe
from mavaug.config import law_for, load_scenario

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("law", ["l1", "off"])
def test_the_sessions_through_the_pipe_fly_as_the_engine(law):
    sc = load_scenario("paper-load")
    run = pipe.fly_over_pipe(sc, law, duration_s=9.0)      # the 0.5 kg load lands at 7 s
    ref = engine.run(sc, law_for(law, sc))
    n = len(run.rows)
    assert n == 4500 and np.all(run.rows[:, -2] == 1.0)    # every tick flew a u_a from the wire
    assert run.datagrams > 2 * n                           # each tick: telemetry out, u_a back
    r = run.result
    assert np.max(np.abs(r.euler_rad[:, 1] - ref.euler_rad[:n, 1])) < 1e-6
    assert np.max(np.abs(r.u_a_nm - ref.u_a_nm[:n])) < 1e-5
    if law == "l1":
        assert np.max(np.abs(r.u_a_nm[:, 1])) > 0.5        # the law did work against the load
        assert np.nanmax(np.abs(r.estimates["sigma"][:, 1] - ref.estimates["sigma"][:n, 1])) < 1e-4
    else:
        assert np.all(r.u_a_nm == 0.0)
