"""The shipped L1 sits at the knee of mavaug pareto (docs/PARETO.md, docs/LAWS.md): on paper-load
its delay margin is at least 2/3 of the baseline's, and Eq. 28 holds; the next K of the lead
family's grid (20 1/s) falls below that margin (opt-in: ``pytest -m family``; three delay margins,
about 10 s)."""

from __future__ import annotations

import pytest

from mavaug.analysis.certificate import certify
from mavaug.analysis.delay_margin import delay_margin
from mavaug.config import law_for, load_scenario
from mavaug.laws import OFF_LAW
from mavaug.pareto import HI_S, KNEE_MARGIN, _law_file

pytestmark = pytest.mark.family


def test_the_shipped_l1_is_at_the_knee_of_its_family():
    sc = load_scenario("paper-load")
    lf = law_for("l1", sc)
    assert lf.law.filter_shape == "lead"
    base = delay_margin(sc, law_for(OFF_LAW, sc), hi_s=HI_S).margin_s
    shipped = delay_margin(sc, lf, hi_s=HI_S).margin_s
    assert shipped >= KNEE_MARGIN * base
    assert certify(lf.law, sc.nominal).eq28_holds
    faster = delay_margin(sc, _law_file(sc, "l1-lead", 20.0), hi_s=HI_S).margin_s
    assert faster < KNEE_MARGIN * base < shipped
