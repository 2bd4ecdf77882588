"""The lead C(s)'s knee on the Pareto chart (docs/PARETO.md): on paper-load the lead filter of
mavaug pareto's l1-lead family (tau_l 0.4 tau_act, tau_f 0.05 tau_act) at K = 18 1/s keeps a delay
margin of at least 2/3 of the baseline's with Eq. 28 holding, and K = 20 falls below that margin
(opt-in: ``pytest -m family``; three delay margins, about 10 s)."""

from __future__ import annotations

import pytest

from mavaug.analysis.certificate import certify
from mavaug.analysis.delay_margin import delay_margin
from mavaug.config import law_for, load_scenario
from mavaug.laws import OFF_LAW
from mavaug.pareto import HI_S, KNEE_MARGIN, _law_file

pytestmark = pytest.mark.family


def test_the_lead_filters_knee_is_at_k_18():
    sc = load_scenario("paper-load")
    base = delay_margin(sc, law_for(OFF_LAW, sc), hi_s=HI_S).margin_s
    knee = _law_file(sc, "l1-lead", 18.0)
    assert knee.law.filter_shape == "lead" and knee.law.filter_tau_f_x_act == 0.05
    assert delay_margin(sc, knee, hi_s=HI_S).margin_s >= KNEE_MARGIN * base
    assert certify(knee.law, sc.nominal).eq28_holds
    faster = delay_margin(sc, _law_file(sc, "l1-lead", 20.0), hi_s=HI_S).margin_s
    assert faster < KNEE_MARGIN * base
