"""The L1 certificate with the second-order C(s) = (K lam)^2 / (s + K lam)^2 (the law's
filter_order = 2; mavaug/analysis/certificate.py), against the closed loop simulated block by
block as tests/unit/test_certificate_baseline.py does for the first-order filter.

The loop (plant, attitude integrator, rate integrator, D filter, the actuator's lag and a Pade
delay from scipy.interpolate.pade on u_b and on u_a) is assembled here as a state-space model
with the filter as two equal first-order stages; ||G3||_1 and ||G2||_1 come from its impulse
response (scipy.signal.lsim, trapezoid rule), and Eq. 28's poles from the eigenvalues of the
loop closed with w = alpha1 omega - alpha2 g_b. The vehicle is paper-load's without the rate
integrator, so that the slowest mode decays in seconds (the test stays quick).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mavaug.analysis import certificate
from mavaug.config import law_for, load_scenario
from support.certificate_loop import closed_loop, simulated_norms

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def loop():
    sc = load_scenario("paper-load")
    v = sc.nominal
    v = dataclasses.replace(v, baseline=dataclasses.replace(v.baseline,
                                                            rate_i_nm_rad=(0.0, 0.0, 0.0)))
    law = dataclasses.replace(law_for("l1", sc).law, filter_order=2, filter_shape="poles")
    return certificate.loop_for(law, v), law, v


def _closed_loop(lp, k_1_s, lam, actuator):
    """(A, b, c_g3, c_g2) with C(s) as two stages kl / (s + kl) on the impulse w."""
    return closed_loop(lp, k_1_s, lam, actuator, stages=2)


def _norms(lp, k_1_s, lam, actuator):
    """(||G3||_1, ||G2||_1) of the two-stage loop's impulse response (lsim)."""
    return simulated_norms(lp, k_1_s, lam, actuator, stages=2)


@pytest.mark.parametrize("actuator", [False, True], ids=["no actuator", "actuator"])
def test_order2_norms_match_the_simulated_loop(loop, actuator):
    lp, _, _ = loop
    k = 40.0
    (g2n, g2d), (g3n, g3d) = certificate.g2_g3(lp, k, actuator=actuator, order=2)
    g3, g2 = _norms(lp, k, 1.0, actuator)
    assert certificate.l1_norm(g3n, g3d) == pytest.approx(g3, rel=2e-3)
    assert certificate.l1_norm(g2n, g2d) == pytest.approx(g2, rel=2e-3)
    # and it is not the first-order filter's
    (f2n, f2d), _ = certificate.g2_g3(lp, k, actuator=actuator)
    assert abs(certificate.l1_norm(f2n, f2d) / g2 - 1.0) > 0.01


def test_order2_eq28_poles_are_the_closed_loops(loop):
    lp, _, _ = loop
    k, a2, lam = 40.0, 0.5, 0.1
    for a1 in (-0.01, 0.01):
        a, b, c3, c2 = _closed_loop(lp, k, lam, True)
        ev = np.linalg.eigvals(a + np.outer(b, a1 * c3 - a2 * c2))
        # the rate integrator's state without k_i: a mode at 0 that w never reaches
        want = np.max(ev.real[np.abs(ev) > 1e-9])
        got = certificate.eq28_max_real(lp, k, a1, a2, lam, actuator=True, order=2)
        assert got == pytest.approx(want, rel=1e-5, abs=1e-6)


def test_certify_reads_the_laws_filter_order(loop):
    _, law, v = loop
    c2 = certificate.certify(law, v)
    c1 = certificate.certify(dataclasses.replace(law, filter_order=1), v)
    assert c2.filter_order == 2 and c2.as_dict()["filter_order"] == 2
    assert "filter_order" not in c1.as_dict()
    assert c2.small_gain_actuator != pytest.approx(c1.small_gain_actuator, rel=1e-3)
    assert c2.eq28_holds
    with pytest.raises(ValueError, match="filter order 3"):
        certificate.c_filter(40.0, 1.0, 3)
