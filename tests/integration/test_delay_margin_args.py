"""delay_margin()'s arguments reach every run it makes (mavaug/analysis/delay_margin.py).

- ``vehicle``: the reference run tau = 0 is judged against is of the same true vehicle as the
  delayed runs. A vehicle with seeded gyro noise (0.02 rad/s) makes the point: with the same
  vehicle in both, the deviation at tau = 0 is exactly zero; were the reference of the scenario's
  noise-free vehicle, the deviation would be the noise itself (above the 0.005 rad/s floor, and not
  decaying), and tau = 0 would be judged unstable, margin 0.
- ``hi_s`` defaults to 0.2 s: a loop that nothing excites (zero reference, no event) stays at
  rest whatever the delay, so the search is capped at the default, 400 physics steps of 0.5 ms,
  after three runs (the reference, tau = 0, tau = hi).
- A loop unstable with no delay at all has margin 0: a 5 kg load on the arm (13.7 N m of
  weight against a 2.5 N m torque limit) tips the test-bed past 90 deg at tau = 0, so the
  search stops after that one run, with an infinite growth at the margin and none at a stable
  delay.
- Every field of the result, and ``progress`` called once per delayed run with 1.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from mavaug.analysis.delay_margin import delay_margin
from mavaug.config import law_for, load_scenario
from mavaug.config.scenario import ReferenceConfig

pytestmark = pytest.mark.integration


def test_the_true_vehicle_reaches_the_reference_run():
    sc = load_scenario("paper-load")
    noisy = dataclasses.replace(sc.vehicle, sensors=dataclasses.replace(
        sc.vehicle.sensors, gyro_noise_rad_s=0.02, seed=7))
    calls = []
    dm = delay_margin(sc, law_for("off", sc), hi_s=0.002, vehicle=noisy, progress=calls.append)
    assert calls == [1, 1] and dm.law == "off" and dm.tol_s == 0.0005
    assert math.isfinite(dm.growth_at_stable_1_s)     # the 2 ms run was judged
    assert dm.stable_s == pytest.approx(0.002, abs=1e-12)   # tau = 0 and tau = 2 ms stable
    assert dm.capped and dm.evaluations == 3
    assert dm.margin_s == dm.stable_s    # capped: no unstable run, so no growth at a margin
    assert dm.growth_at_margin_1_s != dm.growth_at_margin_1_s


def test_the_largest_delay_tried_defaults_to_0_2_s():
    sc = load_scenario("paper-load")
    quiet = dataclasses.replace(sc, config=dataclasses.replace(
        sc.config, duration_s=10.0, events=(), reference=ReferenceConfig()))
    dm = delay_margin(quiet, law_for("off", quiet))
    step = 1.0 / sc.vehicle.physics_rate_hz
    assert dm.capped and dm.evaluations == 3
    assert dm.margin_s == dm.stable_s == pytest.approx(400 * step, abs=1e-12)
    assert dm.margin_s == pytest.approx(0.2, abs=1e-12)
    assert dm.law == "off" and dm.tol_s == step
    # a largest delay under two steps is one step (rounded down), not two
    one = delay_margin(quiet, law_for("off", quiet), hi_s=0.0007)
    assert one.capped and one.margin_s == pytest.approx(step, abs=1e-12) and one.evaluations == 3


def test_a_loop_unstable_without_delay_has_margin_0():
    sc = load_scenario("paper-load")
    heavy = dataclasses.replace(sc, config=dataclasses.replace(sc.config, events=tuple(
        dataclasses.replace(e, mass_kg=5.0) if e.kind == "load" else e
        for e in sc.config.events)))
    assert any(e.kind == "load" for e in heavy.config.events)
    calls = []
    dm = delay_margin(heavy, law_for("l1", heavy), hi_s=0.01, progress=calls.append)
    assert calls == [1] and dm.evaluations == 2
    assert (dm.margin_s, dm.stable_s, dm.tol_s, dm.law, dm.capped) == (0.0, 0.0, 0.0005, "l1",
                                                                          False)
    assert dm.growth_at_margin_1_s == float("inf")
    assert dm.growth_at_stable_1_s != dm.growth_at_stable_1_s    # NaN: no stable delay
