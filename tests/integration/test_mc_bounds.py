"""The campaigns' bounds check covers every law with a projection: L1's 15 estimates and the
observer MRAC's 12 gains (mavaug/campaign/checks.py), so a gain outside
its bound is counted for MRAC too, not passed for want of L1's names."""

from __future__ import annotations

import numpy as np
import pytest

from mavaug import engine
from mavaug.config import law_for, load_scenario
from mavaug.laws.mrac_observer import GAINS, mrac_params
from mavaug.campaign.checks import check_run, projected_estimates

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("law, names", [("mrac", GAINS), ("l1", ("alpha1", "alpha2", "alpha3",
                                                                 "lam", "sigma"))])
def test_each_projected_estimate_is_checked_and_one_outside_its_bound_is_counted(law, names):
    sc = load_scenario("paper-load")
    lf = law_for(law, sc)
    r = engine.run(sc, lf)
    bounded = projected_estimates(lf, sc.vehicle, r.estimates)
    assert [b[0] for b in bounded] == list(names)
    n = len(r.t_s)
    ok = check_run(r, lf, sc.vehicle, np.zeros(n), 7.0)
    assert ok.bound_ok_ticks == n and ok.worst_bound_excess <= 0.0
    name, lo, hi = bounded[1]
    r.estimates[name][100, 1] = hi[1] + 0.25 * (hi[1] - lo[1])   # a quarter of the span out
    bad = check_run(r, lf, sc.vehicle, np.zeros(n), 7.0)
    assert bad.bound_ok_ticks == n - 1
    assert bad.worst_bound_excess == pytest.approx(0.5)            # in half-spans
    if law == "mrac":
        p = mrac_params(lf.law, sc.vehicle)
        assert tuple(lo) == tuple(p.lo[1]) and tuple(hi) == tuple(p.hi[1])


def test_a_law_without_projected_estimates_has_nothing_to_check():
    sc = load_scenario("paper-load")
    lf = law_for("off", sc)
    r = engine.run(sc, lf)
    assert projected_estimates(lf, sc.vehicle, r.estimates) == []
