"""mavaug/pareto.py and mavaug pareto: the knee's rule, the multiples, the table, the refusals
(the chart itself is flown by ``mavaug pareto``: about a minute, not in the suite)."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from mavaug import pareto
from mavaug.cli import main
from mavaug.cli.pareto import format_table

pytestmark = pytest.mark.unit

FLOOR = {"reaction_s": 0.064, "max_error_deg": 0.2, "avg_error_deg": 0.02}
BASE_S = 0.024


def _p(family, knob, margin_s, peak, avg, eq28=True):
    p = pareto.Point(family=family, knob=knob, shipped=False, reaction_s=0.1,
                     max_error_deg=peak, avg_error_deg=avg, delay_margin_s=margin_s,
                     capped=False, eq28_holds=None if family == "mrac" else eq28,
                     small_gain=None if family == "mrac" else 1.2).as_dict()
    return pareto.with_multiples(p, FLOOR, BASE_S)


def test_multiples_of_the_floor_and_of_the_baselines_margin():
    p = _p("l1", 20.0, 0.016, 0.7, 0.1)
    assert p["peak_x_floor"] == pytest.approx(3.5)
    assert p["avg_x_floor"] == pytest.approx(5.0)
    assert p["margin_x_baseline"] == pytest.approx(2.0 / 3.0)


def test_knee_is_the_least_peak_with_the_margin_and_the_certificate():
    pts = [_p("l1", 10.0, 0.020, 0.9, 0.2),
           _p("l1", 20.0, 0.016, 0.7, 0.1),            # exactly 2/3 of 24 ms: kept
           _p("l1", 40.0, 0.0155, 0.5, 0.07),          # margin short
           _p("l1", 30.0, 0.018, 0.6, 0.08, eq28=False),  # Eq. 28 fails
           _p("l1-order2", 40.0, 0.015, 0.6, 0.09),
           _p("mrac", -1.8, 0.017, 0.8, 0.09)]
    assert pareto.knee(pts, "l1", BASE_S)["knob"] == 20.0
    assert pareto.knee(pts, "l1-order2", BASE_S) is None
    assert pareto.knee(pts, "mrac", BASE_S)["knob"] == -1.8     # no certificate to hold


def test_table_names_each_knee_and_whether_it_meets_the_aim():
    pts = [_p("l1", 20.0, 0.016, 0.7, 0.1), _p("l1", 120.0, 0.0125, 0.4, 0.04),
           _p("mrac", -1.8, 0.017, 0.45, 0.07)]
    ch = pareto.Chart(points=pts, floor=FLOOR, baseline_margin_s=BASE_S,
                      knees={f: pareto.knee(pts, f, BASE_S) for f in pareto.FAMILIES})
    text = format_table(ch)
    assert "l1           knob 20: margin 0.67 of the baseline's, peak 3.50x, average 5.00x" in text
    assert "(misses the aim)" in text and "(meets the aim)" in text
    assert "l1-order2    none" in text
    d = ch.as_dict()
    assert d["paper"]["l1"]["max_error_deg"] == 0.93 and d["knee_margin_fraction"] == 2.0 / 3.0


def test_jobs_cover_each_family_and_each_shipped_law():
    js = pareto.jobs()
    assert ("paper-load", "l1", None) in js and ("paper-load", "mrac", None) in js
    assert {f for _, f, _ in js} == set(pareto.FAMILIES)
    assert sum(1 for _, f, k in js if f == "mrac" and k == -1.8) == 0   # the shipped one once


def test_cli_refuses_an_unwritable_plot_before_flying(tmp_path):
    r = CliRunner().invoke(main, ["pareto", "--plot", str(tmp_path / "chart.xyz")])
    assert r.exit_code == 2
    assert "--plot" in r.output and ".xyz" in r.output
