"""The lead C(s)'s knee on the Pareto chart (docs/PARETO.md): on paper-load the lead filter of
mavaug pareto's l1-lead family (tau_l 0.4 tau_act, tau_f 0.05 tau_act) at K = 18 1/s keeps a delay
margin of at least 2/3 of the baseline's with Eq. 28 holding, and K = 20 falls below that margin;
and the shipped L1 is the paper filter's knee (opt-in: ``pytest -m family``; six delay margins,
about 20 s)."""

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


def test_the_shipped_l1_is_the_paper_filters_knee():
    """configs/l1.toml (the paper's C(s) at k_filter_x_act 0.37) keeps 2/3 of the baseline's
    margin with Eq. 28 holding, and 0.01 more (0.38) does not: the largest such value."""
    import dataclasses

    sc = load_scenario("paper-load")
    base = delay_margin(sc, law_for(OFF_LAW, sc), hi_s=HI_S).margin_s
    shipped = law_for("l1", sc)
    assert shipped.law.filter_shape == "poles" and shipped.law.filter_order == 1
    assert delay_margin(sc, shipped, hi_s=HI_S).margin_s >= KNEE_MARGIN * base
    assert certify(shipped.law, sc.nominal).eq28_holds
    law = dataclasses.replace(shipped.law, k_filter_x_act=shipped.law.k_filter_x_act + 0.01)
    more = dataclasses.replace(shipped, law=law)
    assert delay_margin(sc, more, hi_s=HI_S).margin_s < KNEE_MARGIN * base
