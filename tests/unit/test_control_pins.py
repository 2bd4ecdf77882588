"""The figures the certificate and the linear estimates gave before python-control computed their
Pade approximant and margins (recorded at HEAD c3a82fd with the hand-written code), pinned on
the code that computes them now.

Tolerances, each from what the old code could resolve:

- the certificate's L1 norms and Eq. 28 poles: rtol 1e-6. control.pade's coefficients differ
  from the old closed form in the last bit (relative 7e-16), and the L1 norm of a degree-14
  companion realisation turns that into up to 5e-10 relative (measured over the K sweep).
- the phase margin and crossover: the old code took the first point of a 20000-point log grid
  over 1e-2..1e3 rad/s below unity gain, so its crossover was up to one grid step above the
  true one (ratio 10^(5/19999), 5.8e-4 relative) and its phase margin off by the phase's slope
  over that step (here < 0.03 deg). python-control solves |L(j w)| = 1 on the polynomials, so
  the pin is: the new crossover in the old grid's step below the old one, the phase within
  0.05 deg; and, independently, the new figures against the loop with the exact delay
  e^{-s t_d} solved by brentq to 1e-6 (the Pade [6/6] is exact there to far better).
"""

from __future__ import annotations

import cmath
import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from mavaug.analysis import certificate
from mavaug.analysis import linear
from mavaug.config import law_for, load_scenario

pytestmark = pytest.mark.unit

#: (scenario, K or None for the law's): the old certify --json numbers (two scenarios, two K
#: and two sets of bounds; K = 40 on paper-load is the k_sweep's, pinned there by reproduce)
CERT = {
    ("paper-load", None): (0.821739530312441, 1.0570141564256796, 1.287123615708673,
                           -0.17542571923475342),
    ("paper-hover-thrust-loss", None): (0.6120195134167355, 0.6181823640327035,
                                        0.6209977042334118, -0.17525107158732306),
}
KEYS = ("small_gain", "small_gain_actuator", "small_gain_actuator_lam_lo", "eq28_max_real_1_s")

#: scenario -> the old phase_margin of its vehicle's pitch axis (deg, rad/s)
PM_OLD = {"paper-load": (43.271648533135334, 46.76635226920042),
          "paper-hover-thrust-loss": (33.645474206959165, 40.28842214429141)}
#: paper-load's old linear delay margins, unloaded and with its load (s)
DM_OLD = (0.01614906237120338, 0.02440794534280507)
GRID_STEP = 10.0 ** (5.0 / 19999) - 1.0


@pytest.mark.parametrize("name, k", sorted(CERT, key=str))
def test_certificate_figures_as_before(name, k):
    sc = load_scenario(name)
    law = law_for("l1", sc).law
    if sc.config.l1_law == "l1.toml":   # its figures were taken at 0.40 (shipped then)
        law = dataclasses.replace(law, filter_shape="poles", k_filter_x_act=0.40)
    c = certificate.certify(law, sc.nominal, k).as_dict()
    assert [c[key] for key in KEYS] == pytest.approx(CERT[(name, k)], rel=1e-6)


def test_pade_is_the_closed_form():
    """[6/6] at 21.5 ms: c_k = (2n-k)! n! / ((2n)! k! (n-k)!), num with (-T)^k, den with T^k."""
    t, n = 0.0215, certificate.PADE
    f = math.factorial
    ck = [f(2 * n - k) * f(n) / (f(2 * n) * f(k) * f(n - k)) for k in range(n + 1)]
    num, den = certificate.pade(t)
    assert num == pytest.approx([ck[k] * (-t) ** k / ck[n] / t ** n for k in range(n, -1, -1)],
                                rel=1e-14)
    assert den == pytest.approx([ck[k] * t ** k / ck[n] / t ** n for k in range(n, -1, -1)],
                                rel=1e-14)


def test_pade_is_python_controls_bit_for_bit():
    """linear.pade takes control.pade from control/delay.py loaded alone: the same numbers."""
    import control

    for t in (1e-4, 0.0035, 0.0215, 0.08):
        for n in (1, 3, certificate.PADE):
            num, den = certificate.pade(t, n)
            cn, cd = control.pade(t, n)
            assert np.array_equal(num, np.asarray(cn, float))
            assert np.array_equal(den, np.asarray(cd, float))


def _exact(v, axis=1):
    """(phase margin deg, crossover rad/s) of linear.py's loop with the delay e^{-s t_d}."""
    bg = linear.baseline_gains(v.baseline, axis)
    td = v.input_delay_s + 0.5 / v.control_rate_hz

    def loop(w):
        s = 1j * w
        c = (bg.kp + bg.ki / s) * (bg.katt + s) + bg.kd * s * s
        p = 1.0 / (v.inertia_kg_m2[axis] * s * s - v.damping_nm_s_rad[axis] * s)
        return c * cmath.exp(-s * td) / (v.motors.lag_s * s + 1.0) * p

    wc = brentq(lambda w: abs(loop(w)) - 1.0, 1.0, 200.0, xtol=1e-12)
    return math.remainder(180.0 + math.degrees(cmath.phase(loop(wc))), 360.0), wc


@pytest.mark.parametrize("name", sorted(PM_OLD))
def test_phase_margin_as_before_within_the_old_grid(name):
    v = load_scenario(name).vehicle
    pm, wc = linear.phase_margin(v)
    pm_old, wc_old = PM_OLD[name]
    assert wc_old / (1.0 + GRID_STEP) * (1.0 - 1e-9) <= wc <= wc_old * (1.0 + 1e-9)
    assert pm == pytest.approx(pm_old, abs=0.05)
    assert (pm, wc) == pytest.approx(_exact(v), rel=1e-6)


def test_linear_delay_margins_as_before():
    sc = load_scenario("paper-load")
    load = linear.final_load_inertia_kg_m2(sc)
    got = (linear.linear_delay_margin_s(sc.vehicle), linear.linear_delay_margin_s(sc.vehicle, 1,
                                                                                  load))
    # phi_m / w_c: the old grid's 5.8e-4 on w_c and 0.05 deg on phi_m, about 0.2 % together
    assert got == pytest.approx(DM_OLD, rel=2e-3)
    loaded = dataclasses.replace(sc.vehicle, inertia_kg_m2=tuple(
        x + (load if i == 1 else 0.0) for i, x in enumerate(sc.vehicle.inertia_kg_m2)))
    for v, dm in zip((sc.vehicle, loaded), got):
        pm, wc = _exact(v)
        assert dm == pytest.approx(math.radians(pm) / wc, rel=1e-6)


def test_min_phase_margin_vehicle_as_before():
    """reproduce's minimum phase-margin case: the same corner of the grid as before."""
    v = linear.min_phase_margin_vehicle(load_scenario("paper-load").vehicle)
    assert np.allclose(v.inertia_kg_m2, (0.09, 0.09, 0.162)) and v.motors.lag_s == 0.0225
