"""In-process closed loop (plant -> augmenter -> plant) on the paper's scenarios (the delay
margin's instability test is in tests/integration/test_delay_margin.py)."""

from __future__ import annotations

import numpy as np
import pytest

from mavaug import engine, study
from mavaug.config import law_for, load_scenario

pytestmark = pytest.mark.integration

ADAPTIVE = ("l1", "mrac")


@pytest.fixture(scope="module")
def load_case():
    sc = load_scenario("paper-load")
    cmp_l1 = study.compare(sc, "l1")
    cmp_mrac = study.Comparison(scenario=sc, desired=cmp_l1.desired, nominal=cmp_l1.nominal,
                                adaptive=engine.run(sc, law_for("mrac", sc)))
    return sc, {"l1": cmp_l1, "mrac": cmp_mrac}


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_adaptation_cuts_average_error_at_least_5x_on_paper_load(kind, load_case):
    _, cmps = load_case
    cmp = cmps[kind]
    adaptive, nominal = cmp.rows()
    assert nominal.avg_error_deg > 1.0                       # the load does hurt the baseline
    assert adaptive.avg_error_deg * 5.0 <= nominal.avg_error_deg
    assert adaptive.max_error_deg * 3.0 <= nominal.max_error_deg
    assert adaptive.reaction_s < nominal.reaction_s
    assert not cmp.adaptive.fault_latched


def test_desired_response_is_the_undisturbed_baseline(load_case):
    _, cmps = load_case
    c = cmps["l1"]
    assert c.desired.law == "off" and c.nominal.law == "off"
    # before the load at 7 s the nominal run is the desired response, exactly
    before = c.nominal.t_s < 7.0
    assert np.array_equal(c.nominal.theta_rad[before], c.desired.theta_rad[before])
    # the desired response follows the 30 deg pulse: at the end of a high segment
    k = int(np.argmin(np.abs(c.desired.t_s - 5.9)))
    assert np.degrees(c.desired.theta_rad[k]) == pytest.approx(30.0, abs=1.0)


#: sup |e| after start-up on paper-load, rad/s: the paper reports about 0.04 for L1 and 0.12
#: for MRAC, whose observer is slower (its L); here L1 0.021, the direct MRAC 0.32 (its observer
#: is the nominal closed loop and sees the whole load until the gains have learnt it)
SUP_E_BOUND = {"l1": 0.05, "mrac": 0.5}


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_sup_prediction_error_is_small_after_start_up(kind, load_case):
    _, cmps = load_case
    assert 0.0 < cmps[kind].sup_e() < SUP_E_BOUND[kind]


def test_table_rows_have_the_json_schema(load_case):
    _, cmps = load_case
    out = study.table_load(cmps["l1"], study.PAPER_L1)
    for key in ("adaptive", "nominal", "paper_adaptive", "paper_nominal"):
        assert set(out[key]) == {"reaction_s", "max_error_deg", "avg_error_deg"}
    assert np.isfinite(out["sup_e_rad_s"])


# --------------------------------------------------------------------------------------------
# nominal model and true vehicle kept apart

HEAVY_SCENARIO = """
[scenario]
name = "heavy-pitch"
duration_s = 4.0
vehicle = "vehicle.toml"

[reference]
kind = "pulse"
axis = "pitch"
amplitude_deg = 20.0
start_s = 0.5
period_s = 1.0
duty = 0.5

[vehicle_overrides]
inertia_kg_m2 = [0.1, 0.15, 0.18]
damping_nm_s_rad = [-0.02, -0.05, -0.02]
"""


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_inertia_override_changes_the_plant_and_not_the_laws_nominal_model(kind, tmp_path):
    """The scenario says the true I_yy is 0.15 kg m^2 (the vehicle file's is 0.1) and the true
    pitch damping -0.05 N m s/rad (file: -0.02). The plant flies 0.15; the law keeps the vehicle
    file's nominal model: K0 = 1 / 0.1 = 10 1/(kg m^2) on pitch, A0 = -0.02, alpha3 starting at
    -H0 = (I_yy - I_zz, I_zz - I_xx, I_xx - I_yy) = (-0.08, 0.08, 0) of the nominal inertia. Every
    derived parameter equals that of paper-load (no override). In flight the mismatch is there
    to adapt to: with the true inertia 1.5 x the nominal one, L1's alpha2 (true value 1/1.5 - 1
    = -0.33) ends below -0.02 and the MRAC's theta_ub ((lambda - 1) / lambda = -0.5) below -0.05
    after 4 s (-0.038 and -0.098 measured; theta_ub adapts at 8.6 rad/s, and theta_omega takes
    part of the mismatch), where the same run on the nominal vehicle keeps them within 0.01 and
    0.02 (0.0065 and 0.0064 measured)."""
    path = tmp_path / "heavy.toml"
    path.write_text(HEAVY_SCENARIO)
    sc = load_scenario(path)
    base = load_scenario("paper-load")
    plant, aug = engine.setup(sc, law_for(kind, sc))
    assert plant.vehicle.inertia_kg_m2 == (0.1, 0.15, 0.18)
    assert plant.vehicle.damping_nm_s_rad == (-0.02, -0.05, -0.02)
    p = aug.law.p
    assert p.k0 == pytest.approx((10.0, 10.0, 1.0 / 0.18), rel=1e-12)
    assert p.a0 == (-0.02, -0.02, -0.02)
    assert p.init[2] == pytest.approx((-0.08, 0.08, 0.0), abs=1e-12)
    assert p == engine.setup(base, law_for(kind, base))[1].law.p
    # a vehicle passed to run() is the true vehicle too
    _, aug2 = engine.setup(base, law_for(kind, base), vehicle=sc.vehicle)
    assert aug2.law.p == p

    heavy = engine.run(sc, law_for(kind, sc))
    matched = engine.run(sc, law_for(kind, sc), vehicle=sc.nominal)
    name, moved, still = {"l1": ("alpha2", -0.02, 0.01), "mrac": ("theta_ub", -0.05, 0.02)}[kind]
    assert heavy.column(name)[-1] < moved
    assert np.abs(matched.column(name)).max() < still
