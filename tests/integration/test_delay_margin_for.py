"""delay_margin_for (mavaug/analysis/delay_margin.py): the nominal loop's margin from a vehicle
and a law file, no scenario file (engine runs of 5 s, a 10 deg step at 0.5 s).

- the baseline alone on configs/vehicle.toml: 16 ms, within one physics step (0.5 ms) of the
  linear estimate phi_m / w_c = 16.1 ms (mavaug/analysis/linear.py), the bracket one step wide;
- a law (L1) lowers it and stays positive; a law file given by its path is the same law;
- a 3-DOF vehicle (mode = "attitude") on roll, whose roll loop is the pitch loop's: the same margin;
- bad input: one clear ValueError (an axis a pitch-mode vehicle does not fly, a run too short).
"""

from __future__ import annotations

import dataclasses

import pytest

from mavaug.analysis.delay_margin import (
    NOMINAL_STEP_S,
    InstabilityTest,
    delay_margin_for,
    nominal_scenario,
)
from mavaug.analysis.linear import linear_delay_margin_s
from mavaug.config import CONFIG_DIR, law_for, load_vehicle

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle("vehicle.toml")


@pytest.fixture(scope="module")
def baseline(vehicle):
    return delay_margin_for(vehicle)


def test_baseline_margin_is_the_linear_estimate(vehicle, baseline):
    dm = baseline
    assert dm.law == "off" and not dm.capped
    assert dm.tol_s == 1.0 / vehicle.physics_rate_hz
    assert dm.margin_s - dm.stable_s == pytest.approx(dm.tol_s)
    assert dm.margin_s == pytest.approx(linear_delay_margin_s(vehicle), abs=dm.tol_s)
    assert dm.growth_at_stable_1_s < -0.2 < dm.growth_at_margin_1_s
    assert dm.evaluations <= 12


def test_a_law_lowers_the_margin_and_a_path_is_the_same_law(vehicle, baseline):
    l1 = delay_margin_for(vehicle, law_for("l1"))
    assert l1.law == "l1" and 0.0 < l1.margin_s < baseline.margin_s
    by_path = delay_margin_for(vehicle, str(CONFIG_DIR / "l1.toml"))
    assert by_path.as_dict() == l1.as_dict()


def test_a_three_axis_vehicle_on_roll(vehicle, baseline):
    v3 = dataclasses.replace(vehicle, mode="attitude")
    assert v3.inertia_kg_m2[0] == v3.inertia_kg_m2[1]
    assert v3.baseline.rate_p_nm_s_rad[0] == v3.baseline.rate_p_nm_s_rad[1]
    roll = delay_margin_for(v3, axis="roll")
    assert roll.margin_s == pytest.approx(baseline.margin_s, abs=roll.tol_s)


def test_nominal_scenario_and_bad_input(vehicle):
    sc = nominal_scenario(vehicle, amplitude_deg=5.0, duration_s=4.0)
    ref = sc.config.reference
    assert (ref.kind, ref.axis, ref.amplitude_deg, ref.start_s) == ("step", "pitch", 5.0,
                                                                   NOMINAL_STEP_S)
    assert sc.config.duration_s == 4.0 and sc.config.events == () and sc.nominal is vehicle
    with pytest.raises(ValueError, match="pitch-mode vehicle flies the pitch axis only"):
        delay_margin_for(vehicle, axis="roll")
    with pytest.raises(ValueError, match="axis = 'up'"):
        nominal_scenario(vehicle, axis="up")
    with pytest.raises(ValueError, match="duration_s = 2.0"):
        delay_margin_for(vehicle, duration_s=2.0, test=InstabilityTest())
