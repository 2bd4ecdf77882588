"""Each adaptive law of mavaug/laws/l1.py pinned by a closed loop of its own, and the filter C(s).

The plant is exact (tests/support/pinned.py: Euler's equations, I omega' = ... with the true
damping, input gains, inertia and a constant torque); the law is given the nominal model I0, A0.
Each case puts one uncertainty into the true vehicle, derives by hand the value the estimate must
reach (the law's parametrisation, Eq. 16 of the paper:
omega' = K0 [A0 omega + g_b] + K0 (alpha1 omega + alpha2 g_b + lam u_a + sigma + alpha3 f)),
and asserts the value and the time the estimate takes to stay within a band of it, with the time
measured on this deterministic simulation and bounded with a margin of about 1.5x.

A case adapts the estimates that its uncertainty needs. sigma is held off (Gamma_5 = 0) in the
alpha / lambda cases: a fast sigma (Gamma_5 = 2e5, as configured) is a lumped estimator that
absorbs alpha1 omega or alpha2 g_b as a time-varying torque, and alpha1 would never see them.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal
from support import pinned

from mavaug.laws import Law

pytestmark = pytest.mark.unit

PITCH = 1
ALPHAS = (2000.0, 2000.0, 0.0, 2000.0, 0.0)      # Gamma: alpha1, alpha2, lambda adapt


def test_pinned_law_is_a_law():
    assert isinstance(pinned.l1(), Law)


def test_alpha1_reaches_a_damping_offset():
    """alpha1: the true damping is A = A0 + dA, dA = -0.1 N m s/rad, everything else nominal.

    I0 omega' = A omega + u = A0 omega + u + dA omega, so K0 alpha1 omega = K0 dA omega:
    alpha1 = dA = -0.1 N m s/rad, alpha2 = 0, lambda = 1. Measured here: within 0.01 from
    1.6 s on; asserted by 2.5 s, and alpha2, lambda within 0.02 of 0 and 1 at the end.
    """
    h = pinned.run(pinned.l1(gamma=ALPHAS), pinned.Plant(damping_nm_s_rad=(-0.02, -0.12, -0.02)),
                   6.0)
    assert h.settle_s("alpha1", PITCH, -0.1, 0.01) < 2.5
    assert abs(h.est["alpha1"][-1, PITCH] + 0.1) < 0.005
    assert abs(h.est["alpha2"][-1, PITCH]) < 0.02
    assert abs(h.est["lam"][-1, PITCH] - 1.0) < 0.02
    # the axes without motion learn nothing
    assert np.all(h.est["alpha1"][:, 0] == 0.0)


def test_alpha2_and_lambda_reach_an_input_gain_error():
    """alpha2 and lambda: the motors give b = 0.7 of every commanded torque (u_b and u_a).

    I0 omega' = A0 omega + b (u_b + u_a) = A0 omega + u_b + (b - 1) u_b + b u_a, so
    alpha2 = b - 1 = -0.3 and lambda = b = 0.7 (Eqs. 13 and 16 with Lambda = b), alpha1 = 0.
    A probe of 0.3 sin(11 t) + 0.2 sin(2.3 t) N m on the applied u_a makes g_a differ from
    g_b (tests/support/pinned.py). Measured: lambda within 0.02 of 0.7 from 2.4 s, alpha2
    within 0.02 of -0.3 from 3.8 s; asserted by 3.5 s and 5.5 s.
    """
    plant = pinned.Plant(b_b=(1.0, 0.7, 1.0), b_a=(1.0, 0.7, 1.0),
                         probe=((), ((0.3, 11.0), (0.2, 2.3)), ()))
    h = pinned.run(pinned.l1(gamma=ALPHAS), plant, 8.0)
    assert h.settle_s("lam", PITCH, 0.7, 0.02) < 3.5
    assert h.settle_s("alpha2", PITCH, -0.3, 0.02) < 5.5
    assert abs(h.est["alpha1"][-1, PITCH]) < 0.02


def test_alpha3_reaches_an_inertia_asymmetry():
    """alpha3 (Gamma_3 > 0): the true I_zz is 0.22 kg m^2 against the nominal 0.18.

    Euler: I_xx p' = (I_yy - I_zz) q r + ..., I_yy q' = (I_zz - I_xx) p r + ..., and the law
    carries alpha3 f with f = (q r, p r, p q), so alpha3_x = I_yy - I_zz = -0.12 (nominal
    -0.08) and alpha3_y = I_zz - I_xx = +0.12 (nominal +0.08) kg m^2. Roll and pitch see only
    this (their K0 and A0 are exact); yaw's own K0 is wrong, so it is not checked. Only alpha3
    adapts (Gamma_3 = 1e4). Measured: within 0.005 from 0.71 s (roll) and 0.80 s (pitch);
    asserted by 1.2 s.
    """
    ref = (((0.5, 1.1), (0.3, 4.3)), ((0.6, 1.3), (0.3, 5.1)), ((0.5, 0.9), (0.3, 3.3)))
    law = pinned.l1(gamma=(0.0, 0.0, 1e4, 0.0, 0.0))
    assert law.estimates()["alpha3"][0] == pytest.approx(-0.08)
    h = pinned.run(law, pinned.Plant(inertia_kg_m2=(0.1, 0.1, 0.22), ref=ref), 4.0)
    assert h.settle_s("alpha3", 0, -0.12, 0.005) < 1.2
    assert h.settle_s("alpha3", 1, 0.12, 0.005) < 1.2


def test_sigma_reaches_a_constant_torque_and_u_a_cancels_it():
    """sigma: a constant torque d = 0.5 N m on pitch from t = 1 s, the vehicle otherwise nominal.

    I0 omega' = A0 omega + u + d, so sigma = Lambda d = d = 0.5 N m (Eq. 15, Lambda = 1), and in
    steady state u_a = -sigma / lambda = -0.5 N m. All five gains as configured (alpha3 off).
    Measured: sigma within 0.01 of 0.5 from 0.15 s after the step; asserted by 0.25 s.
    """
    h = pinned.run(pinned.l1(), pinned.Plant(d_nm=(0.0, 0.5, 0.0), d_on_s=1.0), 4.0)
    before = h.t_s < 1.0
    assert np.max(np.abs(h.est["sigma"][before, PITCH])) < 0.01
    assert h.settle_s("sigma", PITCH, 0.5, 0.01) - 1.0 < 0.25
    late = h.t_s > 3.0
    assert np.mean(h.u_a_nm[late, PITCH]) == pytest.approx(-0.5, abs=0.01)


@pytest.mark.parametrize("k_1_s, lam", [(20.0, 1.0), (10.0, 0.5), (40.0, 0.7)])
def test_filter_time_constant_is_one_over_k_lambda(k_1_s, lam):
    """C(s): after a step d = 0.5 N m, u_a goes to -d / lambda with time constant 1 / (K lambda).

    u_a' = -K (lambda u_a + sigma) (Eq. 32 with alpha = 0), so with sigma = d,
    u_a(t) = -(d / lambda) (1 - exp(-K lambda t)). The true u_a gain is lambda (b_a = lambda),
    lambda is held at its true value (Gamma_4 = 0), sigma adapts (it settles in ~10-25 ms).
    Asserted: the 63 % time and the log-slope time constant over [tau, 4 tau] within 5 % of
    tau = 1 / (K lambda), and the final value.
    """
    tau = 1.0 / (k_1_s * lam)
    d = 0.5
    plant = pinned.Plant(b_a=(1.0, lam, 1.0), d_nm=(0.0, d, 0.0), d_on_s=1.0, ref=((), (), ()))
    law = pinned.l1(gamma=(0.0, 0.0, 0.0, 0.0, 2e5), k_filter_1_s=k_1_s, lam0=lam)
    h = pinned.run(law, plant, 1.0 + 6.0 * tau)
    t = h.t_s - 1.0
    ua = h.u_a_nm[:, PITCH]
    fin = -d / lam
    k63 = np.flatnonzero((t > 0.0) & (np.abs(ua) >= 0.632 * abs(fin)))[0]
    assert t[k63] == pytest.approx(tau, rel=0.05)
    w = (t > tau) & (t < 4.0 * tau)
    slope = np.polyfit(t[w], np.log(np.abs(ua[w] - fin)), 1)[0]
    assert -1.0 / slope == pytest.approx(tau, rel=0.05)
    assert ua[-1] == pytest.approx(fin, rel=0.01)


def test_l1_is_the_direct_law_through_c_of_s():
    """L1 and the direct (MRAC) form differ exactly as C(s) = K lambda / (s + K lambda) says.

    Driven open loop by the same inputs (u_a applied 0), both laws have the same estimates, and
    the direct form's u_a is u* = -(alpha1 omega + alpha2 g_b + sigma) / lambda. L1's u_a must be
    u* through C(s), discretised with the input held over each step (zero-order hold of the
    step's u*): scipy.signal.cont2discrete + lfilter, to 1e-9. lambda is held at 0.6 (Gamma_4 = 0)
    so C(s) is time-invariant.
    """
    k_1_s, lam = 20.0, 0.6
    kw = dict(gamma=(2000.0, 2000.0, 0.0, 0.0, 2e4), k_filter_1_s=k_1_s, lam0=lam)
    l1 = pinned.open_loop(pinned.l1(**kw), 3.0)
    direct = pinned.open_loop(pinned.l1(direct=True, **kw), 3.0)
    for name in ("alpha1", "alpha2", "sigma"):
        np.testing.assert_array_equal(l1.est[name], direct.est[name])
    u_star = direct.u_a_nm[:, PITCH]
    assert np.ptp(u_star) > 0.1
    num, den, _ = signal.cont2discrete(([k_1_s * lam], [1.0, k_1_s * lam]), pinned.DT_S, "zoh")
    num = np.squeeze(num)
    assert num[0] == 0.0 and den[1] == pytest.approx(-np.exp(-k_1_s * lam * pinned.DT_S), rel=1e-12)
    # ZOH: y_k = a y_(k-1) + (1 - a) u_(k-1); the law holds the step's own u*, so u* leads by
    # one step: y_k = a y_(k-1) + (1 - a) u*_k, from y = 0 before the first step
    y = signal.lfilter([num[1]], den, u_star)
    y_l1 = l1.u_a_nm[:, PITCH]
    np.testing.assert_allclose(y_l1, y, rtol=0, atol=1e-9)
    # the filter matters: L1 and direct differ by far more than the tolerance
    assert np.max(np.abs(y_l1 - u_star)) > 0.02
