"""The L1 certificate (mavaug/analysis/certificate.py): its numbers, checked by other means.

- the L1 norm from the eigen-decomposition equals the integral of |h| from scipy.signal.impulse;
- the Pade approximant of the delay matches e^{-j w t} over the loop's band;
- the small-gain numbers of paper-load's pitch axis (|alpha1|, |alpha2| <= 0.5): 0.99 at K = 20,
  lambda = 1; 1.25 with the actuator in the loop; 1.45 at lambda = 0.1 (C(s) alone) - the
  figures computed outside the project;
- Eq. 28: G_d stable at every corner for K from 0.7 to 80; with K -> 0 (no augmentation) its
  poles are the baseline loop's with the uncertainty left in, found from the plant polynomial
  directly; a destabilising uncertainty is found unstable.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import signal

from mavaug.analysis import certificate
from mavaug.config import law_for, load_scenario

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def setup():
    sc = load_scenario("paper-load")
    lf = law_for("l1", sc)
    # the paper's first-order C(s) at k_filter_x_act 0.40, as shipped (a lead filter's
    # certificate: tests/unit/test_certificate_lead.py)
    law = dataclasses.replace(lf.law, filter_shape="poles", k_filter_x_act=0.40)
    return law, sc.vehicle, certificate.loop_for(law, sc.vehicle)


def test_l1_norm_matches_the_impulse_response_integral(setup):
    _, _, lp = setup
    (g2n, g2d), (g3n, g3d) = certificate.g2_g3(lp, 20.0, actuator=True)
    t = np.linspace(0.0, 120.0, 80001)
    for num, den in ((g2n, g2d), (g3n, g3d)):
        _, h = signal.impulse((num, den), T=t)
        assert certificate.l1_norm(num, den) == pytest.approx(np.trapezoid(np.abs(h), t), rel=1e-3)
    # a first-order lag 1 / (s + 1) has L1 norm 1; an unstable system has none
    assert certificate.l1_norm([1.0], [1.0, 1.0]) == pytest.approx(1.0, rel=1e-4)
    assert certificate.l1_norm([1.0], [1.0, -1.0]) == float("inf")


def test_pade_matches_the_delay():
    w = np.linspace(0.0, 300.0, 301)
    num, den = certificate.pade(0.003)
    approx = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
    assert np.max(np.abs(approx - np.exp(-1j * w * 0.003))) < 1e-9
    assert certificate.pade(0.0) == (pytest.approx([1.0]), pytest.approx([1.0]))


def test_small_gain_numbers_of_paper_load(setup):
    law, vehicle, lp = setup
    assert certificate.small_gain(lp, 20.0, 0.5, 0.5) == pytest.approx(0.99, abs=0.006)
    assert certificate.small_gain(lp, 20.0, 0.5, 0.5, actuator=True) == pytest.approx(1.25,
                                                                                      abs=0.006)
    assert certificate.small_gain(lp, 20.0, 0.5, 0.5, lam=0.1) == pytest.approx(1.45, abs=0.006)
    c = certificate.certify(law, vehicle)
    k = 0.40 / 0.018                                      # k_filter_x_act / tau_act, 1/s
    assert c.k_filter_1_s == pytest.approx(k, rel=1e-14)
    assert c.small_gain == pytest.approx(certificate.small_gain(lp, k, 0.1,
                                                                0.5))    # alpha1: 1 1/s x 0.1
    assert c.small_gain_actuator_lam_lo > c.small_gain_actuator > 1.0 > c.small_gain
    assert not c.small_gain_holds and c.eq28_holds
    d = c.as_dict()
    assert d["small_gain_holds"] is False and d["eq28_holds"] is True
    # a larger K filters less of the uncertainty out: the norm falls with K (C(s) alone)
    assert certificate.small_gain(lp, 2.0, 0.1, 0.5) > c.small_gain > certificate.small_gain(lp,
                                                                                             80.0,
                                                                                             0.1,
                                                                                             0.5)


def test_eq28_holds_at_every_corner(setup):
    law, vehicle, lp = setup
    for k in (0.7, 2.0, 5.0, 10.0, 20.0, 40.0, 80.0):
        for a1 in (-0.5, 0.5):
            for a2 in (-0.5, 0.5):
                for lam in (0.1, 1.0, 2.0):
                    for act in (False, True):
                        assert certificate.eq28_max_real(lp, k, a1, a2, lam, act) < -0.01
    c = certificate.certify(law, vehicle,
                            0.7)       # the law's bounds: |alpha1| <= 1 1/s x 0.1 kg m^2
    worst = max(certificate.eq28_max_real(lp, 0.7, a1, a2, lam, True)
                for a1 in (-0.1, 0.1) for a2 in (-0.5, 0.5) for lam in (0.1, 1.0, 2.0))
    assert c.eq28_max_real_1_s == pytest.approx(worst) and c.eq28_holds
    assert certificate.eq28_max_real(lp, 0.7, *c.eq28_worst_corner, True) == pytest.approx(worst)


def test_eq28_without_augmentation_is_the_perturbed_baseline(setup):
    """K -> 0: C = 0, M = 1, and G_d's poles are those of
    r_d (s - K0 (A0 + alpha1)) + K0 (1 + alpha2) r_n = 0 (the baseline on the uncertain plant)."""
    _, _, lp = setup
    pn, pd = certificate.pade(lp.delay_s)
    # kd = 0: the D filter's (t_f s + 1) is a common factor of R's numerator and denominator
    assert lp.kd == 0.0
    tf = [lp.tf_s, 1.0]
    r_n = np.polymul(tf, np.polymul(pn, np.polymul([lp.kp, lp.ki], [1.0, lp.katt])))
    r_d = np.polymul(tf, np.polymul(np.polymul([lp.lag_s, 1.0], pd), [1.0, 0.0, 0.0]))
    for a1, a2 in ((0.5, 0.5), (5.0, 0.0), (0.0, -1.2), (-0.5, -0.5)):
        char = np.polyadd(np.polymul(r_d, [1.0, -lp.k0 * (lp.a0 + a1)]),
                          lp.k0 * (1.0 + a2) * r_n)
        want = np.sort_complex(np.roots(char))
        k = 1e-6
        got = certificate.eq28_poles(lp, k, a1, a2, 1.0, actuator=False)
        # the filter's own pole, near -K lambda (moved by the loop, but still ~0)
        filt = np.abs(got) == np.min(np.abs(got))
        assert filt.sum() == 1 and np.abs(got[filt][0]) < 1e-4
        np.testing.assert_allclose(np.sort_complex(got[~filt]), want, rtol=1e-5, atol=1e-6)
    # damping of +5 N m s/rad or a baseline gain of -0.2 is beyond the loop: unstable at K = 20
    assert certificate.eq28_max_real(lp, 20.0, 5.0, 0.0, 1.0, actuator=True) > 0.0
    assert certificate.eq28_max_real(lp, 20.0, 0.0, -1.2, 1.0, actuator=True) > 0.0


def test_certificate_fields_defaults_and_axis(setup):
    """What mutation testing found unpinned: the record's fields and dict, eq28's default
    (C(s) alone), the actuator at the lower lambda bound, and the axis reaching the loop."""
    law, vehicle, lp = setup
    assert certificate.eq28_max_real(lp, 20.0, 0.5, 0.5, 1.0) == certificate.eq28_max_real(lp, 20.0,
                                                                                           0.5, 0.5,
                                                                                           1.0,
                                                                                           False)
    assert certificate.eq28_max_real(lp, 20.0, 0.5, 0.5, 1.0) != certificate.eq28_max_real(lp, 20.0,
                                                                                           0.5, 0.5,
                                                                                           1.0,
                                                                                           True)
    assert np.array_equal(certificate.eq28_poles(lp, 20.0, 0.5, 0.5, 1.0),
                          certificate.eq28_poles(lp, 20.0, 0.5, 0.5, 1.0, False))
    # alpha1's bound is a multiple of the pitch inertia 0.1 kg m^2: [-2, 4] 1/s = [-0.2, 0.4]
    bounds = dataclasses.replace(law.bounds, alpha1_1_s=(-2.0, 4.0), alpha2=(-0.3, 0.1),
                                 lam=(0.2, 1.5))
    c = certificate.certify(dataclasses.replace(law, bounds=bounds), vehicle, 20.0)
    assert (c.alpha1_max, c.alpha2_max, c.lam_lo) == (pytest.approx(0.4, rel=1e-15), 0.3, 0.2)
    assert c.small_gain_actuator_lam_lo == pytest.approx(
        certificate.small_gain(lp, 20.0, 0.4, 0.3, lam=0.2, actuator=True), rel=1e-12)
    assert c.small_gain_actuator == pytest.approx(
        certificate.small_gain(lp, 20.0, 0.4, 0.3, actuator=True), rel=1e-12)
    d = c.as_dict()
    assert d == {"k_filter_1_s": 20.0, "alpha1_max": 0.4, "alpha2_max": 0.3, "lam_lo": 0.2,
                 "small_gain": c.small_gain, "small_gain_actuator": c.small_gain_actuator,
                 "small_gain_actuator_lam_lo": c.small_gain_actuator_lam_lo,
                 "small_gain_holds": c.small_gain_holds,
                 "eq28_max_real_1_s": c.eq28_max_real_1_s,
                 "eq28_worst_corner": list(c.eq28_worst_corner), "eq28_holds": c.eq28_holds}
    assert c.small_gain_holds is (max(c.small_gain_actuator, c.small_gain_actuator_lam_lo) < 1)
    # the roll axis of a vehicle whose roll inertia differs is another loop
    v2 = dataclasses.replace(vehicle, inertia_kg_m2=(0.2, 0.1, 0.18))
    roll = certificate.certify(law, v2, 20.0, axis=0)
    assert certificate.loop_for(law, v2, 0).k0 == pytest.approx(5.0)
    assert roll.small_gain != pytest.approx(certificate.certify(law, v2, 20.0, axis=1).small_gain)


def test_l1_norm_of_simple_systems():
    """By hand: ||(s + 2) / (s + 1)||_1 = 1 (the direct term) + 1; ||3||_1 = 3;
    ||1 / (s + 0.1)||_1 = 10 (a slow pole: the horizon must reach it); an integrator, an
    unstable pole and an improper system have none."""
    assert certificate.l1_norm([1.0, 2.0], [1.0, 1.0]) == pytest.approx(2.0, rel=1e-4)
    assert certificate.l1_norm([3.0], [1.0]) == pytest.approx(3.0)
    assert certificate.l1_norm([1.0], [1.0, 0.1]) == pytest.approx(10.0, rel=1e-4)
    assert certificate.l1_norm([1.0], [1.0, 0.0]) == float("inf")
    assert certificate.l1_norm([1.0], [1.0, -0.5]) == float("inf")
    assert certificate.l1_norm([1.0, 0.0, 1.0], [1.0, 1.0]) == float("inf")
    np.testing.assert_array_equal(certificate._strip([0.0, 0.0]), [0.0])
    np.testing.assert_array_equal(certificate._strip([0.0, 2.0, 0.0]), [2.0, 0.0])


def test_g2_g3_defaults_are_lambda_1_and_c_alone(setup):
    _, _, lp = setup
    a = certificate.g2_g3(lp, 20.0)
    b = certificate.g2_g3(lp, 20.0, 1.0, False)
    for (n1, d1), (n2, d2) in zip(a, b):
        np.testing.assert_array_equal(n1, n2)
        np.testing.assert_array_equal(d1, d2)
    assert certificate.g2_g3(lp, 20.0, 2.0)[0][1].tolist() != b[0][1].tolist()
