"""The preflight check (mavaug/analysis/preflight.py) on the vehicle family and on unfit laws."""

from __future__ import annotations

import dataclasses
import re

import pytest

from mavaug import family
from mavaug.analysis.preflight import preflight, with_bandwidths_scaled
from mavaug.config import law_for, load_vehicle
from sitl_plant.baseline_rules import vehicle_with_baseline

pytestmark = pytest.mark.unit

VEHICLES = ("micro-30g", "quad-250", "quad-450", "heavy-8kg")


@pytest.mark.parametrize("name, baseline", [(n, "pid") for n in VEHICLES]
                         + [("quad-450", "pd"), ("quad-450", "geometric")])
def test_the_shipped_laws_pass_on_every_vehicle_and_baseline(name, baseline):
    """(Every vehicle with every baseline: tests/family/test_preflight_family.py, opt-in.)"""
    v = vehicle_with_baseline(load_vehicle(family.vehicle_path(name)), baseline)
    got = {}
    for kind in ("l1", "mrac"):
        pf = got[kind] = preflight(law_for(kind), v)
        assert pf.ok, pf.lines
        assert min(a.scale_limit for a in pf.discrete.axes) > 4.0
    assert set(got["l1"].certificates) == {"roll", "pitch", "yaw"}


def test_a_law_too_fast_names_the_key_and_the_value_that_passes():
    v = load_vehicle(family.vehicle_path("micro-30g"))
    fast = with_bandwidths_scaled(law_for("l1"), 30.0)
    pf = preflight(fast, v)
    assert not pf.ok
    line = next(ln for ln in pf.lines if ".sigma = " in ln)
    m = re.match(r"preflight: law\.adaptation_x_tick\.sigma = ([0-9.]+) \(omega dt\).* at most "
                 r"([0-9.]+) \(omega dt\)", line)
    assert m, line
    assert float(m.group(1)) == pytest.approx(30.0 * law_for("l1").law.adaptation_x_tick.sigma,
                                              rel=1e-3)
    # the value it names passes (sigma alone)
    ok = float(m.group(2)) * 0.99
    law = fast.law
    only_sigma = dataclasses.replace(law, adaptation_x_tick=dataclasses.replace(
        law.adaptation_x_tick, alpha1=0.0, alpha2=0.0, lam=0.0, sigma=ok))
    assert preflight(dataclasses.replace(fast, law=only_sigma), v).ok


def test_a_tick_slower_than_the_law_was_built_for_is_refused():
    """L1 built for the test-bed's 500 Hz but ticking at 125 Hz: its sigma adaptation (omega dt
    0.89 at 2 ms) is unstable at 8 ms."""
    v = load_vehicle("vehicle")
    assert preflight(law_for("l1"), v).ok
    pf = preflight(law_for("l1"), v, dt_s=0.008)
    assert not pf.ok and any("sigma" in ln and "unstable at dt = 8 ms" in ln for ln in pf.lines)


def test_wide_damping_bounds_fail_the_certificate_on_the_heavy_lift_with_one_line():
    """alpha1 within +-5 1/s (the bound once tuned on the test-bed) is beyond what the 8 kg
    vehicle's baseline can be certified for: the line names the key, the pole and the fix."""
    v = load_vehicle(family.vehicle_path("heavy-8kg"))
    lf = law_for("l1")
    wide = dataclasses.replace(lf.law, bounds=dataclasses.replace(lf.law.bounds,
                                                                  alpha1_1_s=(-5.0, 5.0)))
    pf = preflight(dataclasses.replace(lf, law=wide), v)
    assert not pf.ok and len(pf.lines) == 3            # roll, pitch and yaw
    assert all("the L1 certificate does not hold on" in ln and "Eq. 28: a pole at +" in ln
               for ln in pf.lines)
    assert all(ln.startswith(f"preflight: law.k_filter_x_act = {lf.law.k_filter_x_act:g} ")
               for ln in pf.lines)


def test_a_baseline_without_a_rate_integrator_gets_finite_certificates():
    v = load_vehicle(family.vehicle_path("quad-450"))
    v0 = dataclasses.replace(v, baseline=dataclasses.replace(v.baseline,
                                                             rate_i_nm_rad=(0.0, 0.0, 0.0)))
    pf = preflight(law_for("l1"), v0)
    assert pf.ok
    for c in pf.certificates.values():
        assert c.eq28_max_real_1_s < 0.0
        assert 0.0 < c.small_gain < float("inf")


def test_a_vehicle_file_without_a_baseline_is_certified_on_the_rules_pid_with_a_note():
    """The PyFlyt Crazyflie's file describes no baseline: the schema's defaults (the test-bed's
    0.5 N m s/rad on a 1.4e-5 kg m^2 vehicle) would fail Eq. 28 by a wide margin; the rule's pid
    for the vehicle stands in, and the note says so."""
    from mavaug.config import BaselineConfig
    from mavaug.config.loader import CONFIG_DIR
    v = load_vehicle(CONFIG_DIR.parent / "examples" / "pyflyt_bridge" / "cf2x.toml") \
        if (CONFIG_DIR.parent / "examples").is_dir() else None
    if v is None:
        pytest.skip("examples/ is not installed with the package")
    assert v.baseline == BaselineConfig()
    pf = preflight(law_for("l1"), v)
    assert pf.ok and len(pf.notes) == 1 and "baseline rule's pid" in pf.notes[0]
    rule = preflight(law_for("l1"), vehicle_with_baseline(v, "pid"))
    assert rule.notes == () and all(
        pf.certificates[ax].eq28_max_real_1_s == rule.certificates[ax].eq28_max_real_1_s
        for ax in ("roll", "pitch", "yaw"))
