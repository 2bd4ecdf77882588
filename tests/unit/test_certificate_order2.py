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
import math

import numpy as np
import pytest
from scipy import signal
from scipy.interpolate import pade as scipy_pade

from mavaug.analysis import certificate as C
from mavaug.config import law_for, load_scenario

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def loop():
    sc = load_scenario("paper-load")
    v = sc.nominal
    v = dataclasses.replace(v, baseline=dataclasses.replace(v.baseline,
                                                            rate_i_nm_rad=(0.0, 0.0, 0.0)))
    law = dataclasses.replace(law_for("l1", sc).law, filter_order=2)
    return C.loop_for(law, v), law, v


def _delay_ss(delay_s, order=C.PADE):
    an = [(-1.0) ** k / math.factorial(k) for k in range(2 * order + 1)]
    p, q = scipy_pade(an, order, order)
    num = np.array([c * delay_s ** k for k, c in enumerate(p.coeffs[::-1])])[::-1]
    den = np.array([c * delay_s ** k for k, c in enumerate(q.coeffs[::-1])])[::-1]
    return signal.tf2ss(num / den[0], den / den[0])


def _closed_loop(lp, k_1_s, lam, actuator):
    """(A, b, c_g3, c_g2) with C(s) as two stages kl / (s + kl) on the impulse w."""
    ap, bp, cp, dp = _delay_ss(lp.delay_s)
    npd = ap.shape[0]
    i_w, i_th, i_z, i_f, i_pb = 0, 1, 2, 3, 4
    i_lb = i_pb + npd
    i_c1 = i_lb + 1
    i_c2 = i_c1 + 1
    i_pa = i_c2 + 1
    i_la = i_pa + npd
    n = i_la + 1
    a = np.zeros((n, n))
    b = np.zeros(n)
    kl = k_1_s * lam
    ub = np.zeros(n)
    ub[i_w] = -lp.kp - lp.kd / lp.tf_s
    ub[i_th] = -lp.kp * lp.katt
    ub[i_z] = lp.ki
    ub[i_f] = lp.kd / lp.tf_s
    a[i_th, i_w] = 1.0
    a[i_z, i_w], a[i_z, i_th] = -1.0, -lp.katt
    a[i_f, i_w], a[i_f, i_f] = 1.0 / lp.tf_s, -1.0 / lp.tf_s
    sb = slice(i_pb, i_pb + npd)
    a[sb, sb] = ap
    a[sb, :] += np.outer(bp[:, 0], ub)
    a[i_lb, sb] += cp[0] / lp.lag_s
    a[i_lb, :] += dp[0, 0] * ub / lp.lag_s
    a[i_lb, i_lb] -= 1.0 / lp.lag_s
    a[i_c1, i_c1], b[i_c1] = -kl, kl
    a[i_c2, i_c2], a[i_c2, i_c1] = -kl, kl
    sa = slice(i_pa, i_pa + npd)
    a[sa, sa] = ap
    a[sa, i_c2] += bp[:, 0]
    a[i_la, sa] += cp[0] / lp.lag_s
    a[i_la, i_c2] += dp[0, 0] / lp.lag_s
    a[i_la, i_la] -= 1.0 / lp.lag_s
    a[i_w, i_w] = lp.k0 * lp.a0
    a[i_w, i_lb] += lp.k0
    a[i_w, i_la if actuator else i_c2] -= lp.k0
    b[i_w] = lp.k0
    c3 = np.zeros(n)
    c3[i_w] = 1.0
    c2 = np.zeros(n)
    c2[i_lb] = -1.0
    return a, b, c3, c2


def _norms(lp, k_1_s, lam, actuator):
    """(||G3||_1, ||G2||_1): the free response from x0 = b (the impulse) by lsim, 0.1 ms to 2 s
    then 2 ms to e^-35 of the slowest mode, trapezoid rule."""
    a, b, c3, c2 = _closed_loop(lp, k_1_s, lam, actuator)
    ev = np.linalg.eigvals(a)
    t_end = max(4.0, 35.0 / np.min(-ev.real[np.abs(ev) > 1e-9]))
    sys = signal.StateSpace(a, np.zeros((a.shape[0], 1)), np.vstack([c3, c2]), np.zeros((2, 1)))
    t1 = np.linspace(0.0, 2.0, 20001)
    _, y1, x1 = signal.lsim(sys, np.zeros_like(t1), t1, X0=b)
    t2 = np.linspace(2.0, t_end, int(round((t_end - 2.0) / 2e-3)) + 1)
    _, y2, _ = signal.lsim(sys, np.zeros_like(t2), t2 - 2.0, X0=x1[-1])
    return tuple(float(np.trapezoid(np.abs(y1[:, j]), t1) + np.trapezoid(np.abs(y2[:, j]), t2))
                 for j in (0, 1))


@pytest.mark.parametrize("actuator", [False, True], ids=["no actuator", "actuator"])
def test_order2_norms_match_the_simulated_loop(loop, actuator):
    lp, _, _ = loop
    k = 40.0
    (g2n, g2d), (g3n, g3d) = C.g2_g3(lp, k, actuator=actuator, order=2)
    g3, g2 = _norms(lp, k, 1.0, actuator)
    assert C.l1_norm(g3n, g3d) == pytest.approx(g3, rel=2e-3)
    assert C.l1_norm(g2n, g2d) == pytest.approx(g2, rel=2e-3)
    # and it is not the first-order filter's
    (f2n, f2d), _ = C.g2_g3(lp, k, actuator=actuator)
    assert abs(C.l1_norm(f2n, f2d) / g2 - 1.0) > 0.01


def test_order2_eq28_poles_are_the_closed_loops(loop):
    lp, _, _ = loop
    k, a2, lam = 40.0, 0.5, 0.1
    for a1 in (-0.01, 0.01):
        a, b, c3, c2 = _closed_loop(lp, k, lam, True)
        ev = np.linalg.eigvals(a + np.outer(b, a1 * c3 - a2 * c2))
        # the rate integrator's state without k_i: a mode at 0 that w never reaches
        want = np.max(ev.real[np.abs(ev) > 1e-9])
        got = C.eq28_max_real(lp, k, a1, a2, lam, actuator=True, order=2)
        assert got == pytest.approx(want, rel=1e-5, abs=1e-6)


def test_certify_reads_the_laws_filter_order(loop):
    _, law, v = loop
    c2 = C.certify(law, v)
    c1 = C.certify(dataclasses.replace(law, filter_order=1), v)
    assert c2.filter_order == 2 and c2.as_dict()["filter_order"] == 2
    assert "filter_order" not in c1.as_dict()
    assert c2.small_gain_actuator != pytest.approx(c1.small_gain_actuator, rel=1e-3)
    assert c2.eq28_holds
    with pytest.raises(ValueError, match="filter order 3"):
        C.c_filter(40.0, 1.0, 3)
