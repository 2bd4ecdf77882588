"""The linear estimates beside the delay margin (mavaug/analysis/linear.py), checked by other
means: the crossover and phase from the loop's formula evaluated at one frequency by hand, the
delay margin as the delay that closes the phase at crossover, the minimum phase-margin vehicle
as the minimum over the grid, and a load's inertia m l^2."""

from __future__ import annotations

import cmath
import dataclasses
import itertools
import math

import pytest

from mavaug.analysis import linear
from mavaug.config import load_scenario

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def vehicle():
    return load_scenario("paper-load").vehicle


def _loop(v, w, extra_delay_s=0.0, axis=1):
    s = 1j * w
    b = v.baseline
    td = v.input_delay_s + 0.5 / v.control_rate_hz + extra_delay_s
    p = 1.0 / (v.inertia_kg_m2[axis] * s * s - v.damping_nm_s_rad[axis] * s)
    g = cmath.exp(-s * td) / (v.motors.lag_s * s + 1.0)
    c = (b.rate_p_nm_s_rad[axis] + b.rate_i_nm_rad[axis] / s) * (b.attitude_p_1_s[axis] + s)
    c += b.rate_d_nm_s2_rad[axis] * s * s
    return c * g * p


def _variants(v):
    """The vehicle, one with a rate D term, one with a delay that leaves no phase margin, and one
    whose roll axis differs from its pitch axis."""
    kd = dataclasses.replace(v.baseline, rate_d_nm_s2_rad=(0.05, 0.05, 0.0))
    roll = dataclasses.replace(v, inertia_kg_m2=(0.2, 0.1, 0.18))
    return [(v, 1), (dataclasses.replace(v, baseline=kd), 1),
            (dataclasses.replace(v, input_delay_s=0.03), 1), (roll, 0), (roll, 1)]


def test_phase_margin_at_the_crossover(vehicle):
    for v, axis in _variants(vehicle):
        pm, wc = linear.phase_margin(v, axis)
        assert abs(_loop(v, wc, axis=axis)) == pytest.approx(1.0, abs=0.002)
        want = math.remainder(180.0 + math.degrees(cmath.phase(_loop(v, wc, axis=axis))), 360.0)
        assert pm == pytest.approx(want, abs=0.05)
    assert 20.0 < linear.phase_margin(vehicle)[0] < 70.0
    assert linear.phase_margin(dataclasses.replace(vehicle, input_delay_s=0.03))[0] < 0.0


def test_linear_delay_margin_closes_the_phase(vehicle):
    """At the crossover, the extra delay phi_m / w_c turns the loop's phase to -180 deg."""
    tau = linear.linear_delay_margin_s(vehicle)
    _, wc = linear.phase_margin(vehicle)
    ph = math.degrees(cmath.phase(_loop(vehicle, wc, tau)))
    assert abs(abs(ph) - 180.0) < 0.2
    # more inertia (a load) lowers the crossover and raises the margin
    assert linear.linear_delay_margin_s(vehicle, 1, 0.0392) > tau * 1.2
    roll = dataclasses.replace(vehicle, inertia_kg_m2=(0.2, 0.1, 0.18))
    pm0, wc0 = linear.phase_margin(roll, 0)
    assert linear.linear_delay_margin_s(roll, 0) == pytest.approx(math.radians(pm0) / wc0)
    assert linear.linear_delay_margin_s(roll, 0) != pytest.approx(tau)


def test_min_phase_margin_vehicle_is_the_grid_minimum(vehicle):
    got = linear.min_phase_margin_vehicle(vehicle)
    pms = []
    for si, sl in itertools.product(*linear.UNCERTAINTY_GRID.values()):
        v = dataclasses.replace(
            vehicle, inertia_kg_m2=tuple(x * si for x in vehicle.inertia_kg_m2),
            motors=dataclasses.replace(vehicle.motors, lag_s=vehicle.motors.lag_s * sl))
        pms.append(linear.phase_margin(v)[0])
    assert linear.phase_margin(got)[0] == pytest.approx(min(pms))
    assert linear.phase_margin(got)[0] < linear.phase_margin(vehicle)[0]
    # on another axis, that axis's margins are compared
    roll = dataclasses.replace(vehicle, inertia_kg_m2=(0.3, 0.1, 0.18))
    got0 = linear.min_phase_margin_vehicle(roll, 0)
    assert linear.phase_margin(got0, 0)[0] < linear.phase_margin(roll, 0)[0]
    assert got0.inertia_kg_m2[0] == pytest.approx(0.27)
    # a heavy roll axis: its worst corner is the largest inertia, while the pitch axis's (the
    # default axis) is the smallest, so the axis must reach phase_margin
    heavy = dataclasses.replace(vehicle, inertia_kg_m2=(1.0, 0.1, 0.18))
    assert linear.min_phase_margin_vehicle(heavy, 0).inertia_kg_m2[0] == pytest.approx(1.1)
    assert linear.min_phase_margin_vehicle(heavy, 1).inertia_kg_m2[0] == pytest.approx(0.9)


def test_final_load_inertia_of_paper_load():
    sc = load_scenario("paper-load")
    assert linear.final_load_inertia_kg_m2(sc) == pytest.approx(0.5 * 0.28 ** 2)
    # an x frame (every arm tip at x = +-l / sqrt 2), loads on arms 1 and 4, two on arm 1
    xv = dataclasses.replace(sc.vehicle, frame="x")
    ev = sc.config.events[0]
    loads = tuple(dataclasses.replace(ev, arm=a, mass_kg=m) for a, m in ((1, 0.2), (4, 0.3),
                                                                         (1, 0.1)))
    xs = dataclasses.replace(sc, vehicle=xv, config=dataclasses.replace(sc.config, events=loads))
    assert linear.final_load_inertia_kg_m2(xs) == pytest.approx(0.6 * 0.28 ** 2 / 2.0)
    # plus frame: arm 2 is on the pitch axis (arm 1 is not); the arm plane h below the pivot
    # adds m h^2
    pv = dataclasses.replace(sc.vehicle, com_offset_m=0.1)
    ps = dataclasses.replace(sc, vehicle=pv, config=dataclasses.replace(
        sc.config, events=(dataclasses.replace(ev, arm=2, mass_kg=0.5),)))
    assert linear.final_load_inertia_kg_m2(ps) == pytest.approx(0.5 * (0.28 ** 2 + 0.1 ** 2))
    cleared = dataclasses.replace(sc.config, events=sc.config.events + (
        dataclasses.replace(sc.config.events[0], t_s=9.0, kind="clear"),))
    assert linear.final_load_inertia_kg_m2(dataclasses.replace(sc, config=cleared)) == 0.0
