"""delay_margin()'s arguments reach every run it makes (mavaug/analysis/delay_margin.py).

- ``vehicle``: the reference run tau = 0 is judged against is of the same true vehicle as the
  delayed runs. A vehicle with seeded gyro noise (0.02 rad/s) makes the point: with the same
  vehicle in both, the deviation at tau = 0 is exactly zero; were the reference of the scenario's
  noise-free vehicle, the deviation would be the noise itself (above the 0.005 rad/s floor, and not
  decaying), and tau = 0 would be judged unstable, margin 0.
- ``hi_s`` defaults to 0.2 s: a loop that nothing excites (zero reference, no event) stays at
  rest whatever the delay, so the search is capped at the default, 400 physics steps of 0.5 ms,
  after three runs (the reference, tau = 0, tau = hi).
"""

from __future__ import annotations

import dataclasses

import pytest

from mavaug.analysis.delay_margin import delay_margin
from mavaug.config import law_for, load_scenario
from mavaug.config.scenario import ReferenceConfig

pytestmark = pytest.mark.integration


def test_the_true_vehicle_reaches_the_reference_run():
    sc = load_scenario("paper-load")
    noisy = dataclasses.replace(sc.vehicle, sensors=dataclasses.replace(
        sc.vehicle.sensors, gyro_noise_rad_s=0.02, seed=7))
    dm = delay_margin(sc, law_for("off", sc), hi_s=0.002, vehicle=noisy)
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
