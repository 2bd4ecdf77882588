"""The L1 certificate for any baseline (mavaug/analysis/certificate.py), against independent sums.

Before the fix a baseline without a rate integrator (rate_i = 0) gave ``inf`` on every L1-norm
line and a pole at exactly 0 in Eq. 28: R_PID was written over s^2 whatever its gains, and with
k_i = 0 that s^2 shares a factor s with the numerator, a pole at the origin that no loop moves.
The numbers are checked here by means that share none of the certificate's algebra:

- **analytic**: a rate-P baseline, no actuator, C(s) alone: G3 = K0 s / ((s + a)(s + K)),
  a = K0 (k_p - A0), whose impulse response changes sign once; its L1 norm in closed form;
- **simulated**: the closed loop assembled block by block as a state-space model (plant, attitude
  integrator, rate integrator even when k_i = 0, D filter, the actuator's lag and a Pade delay
  from scipy.interpolate.pade on u_b and on u_a, the filter C(s)), its impulse response by
  scipy.signal.lsim over 2 s on a 0.1 ms grid and then on a 2 ms one to e^-35 of the slowest
  mode (200 s for the rate integrator's 0.175 1/s, 11 s without it), integral of |h| by the
  trapezoid rule. Tolerance: 0.2 % relative on each norm.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from click.testing import CliRunner

from mavaug.analysis import certificate
from mavaug.config import law_for, load_scenario
from support.certificate_loop import closed_loop, simulated_norms

pytestmark = pytest.mark.unit

REL = 2e-3


@pytest.fixture(scope="module")
def paper():
    sc = load_scenario("paper-load")
    return law_for("l1", sc).law, sc.nominal


def _no_rate_i(vehicle):
    b = dataclasses.replace(vehicle.baseline, rate_i_nm_rad=(0.0, 0.0, 0.0))
    return dataclasses.replace(vehicle, baseline=b)


def test_rate_p_baseline_matches_the_closed_form():
    """k_i = k_att = k_d = 0, no lag or delay: G3 = K0 s / ((s + a)(s + K)), a = K0 (k_p - A0).
    Its integral is 0 (G3(0) = 0) and h changes sign once, at t* = ln(K / a) / (K - a), so
    ||G3||_1 = 2 K0 (e^{-a t*} - e^{-K t*}) / (K - a); G2 = k_p G3."""
    lp = certificate.Loop(k0=10.0, a0=-0.02, lag_s=0.0, delay_s=0.0, kp=0.5, ki=0.0, katt=0.0,
                          kd=0.0,
                          tf_s=0.005)
    for k in (20.0, 2.0):      # the filter faster, then slower, than the loop (a = 5.2 1/s)
        a = lp.k0 * (lp.kp - lp.a0)
        ts = math.log(k / a) / (k - a)
        want = 2.0 * lp.k0 * (math.exp(-a * ts) - math.exp(-k * ts)) / (k - a)
        (g2n, g2d), (g3n, g3d) = certificate.g2_g3(lp, k)
        assert certificate.l1_norm(g3n, g3d) == pytest.approx(want, rel=1e-4)
        assert certificate.l1_norm(g2n, g2d) == pytest.approx(lp.kp * want, rel=1e-4)
        assert certificate.small_gain(lp, k, 0.5, 0.5) == pytest.approx(0.5 * want * (1 + lp.kp),
                                                                        rel=1e-4)


@pytest.mark.parametrize("rate_i", [False, True], ids=["rate_i=0", "rate_i=default"])
def test_certificate_matches_the_simulated_closed_loop(paper, rate_i):
    law, vehicle = paper
    v = vehicle if rate_i else _no_rate_i(vehicle)
    lp = certificate.loop_for(law, v)
    assert (lp.ki > 0.0) is rate_i
    for k, lam, act in ((20.0, 1.0, True), (20.0, 0.1, True), (20.0, 1.0, False)):
        g3_sim, g2_sim = simulated_norms(lp, k, lam, act)
        (g2n, g2d), (g3n, g3d) = certificate.g2_g3(lp, k, lam, act)
        assert math.isfinite(certificate.l1_norm(g3n, g3d))
        assert certificate.l1_norm(g3n, g3d) == pytest.approx(g3_sim, rel=REL), (k, lam, act)
        assert certificate.l1_norm(g2n, g2d) == pytest.approx(g2_sim, rel=REL), (k, lam, act)
        assert certificate.small_gain(lp, k, 0.5, 0.5, lam, act) == pytest.approx(
            0.5 * (g3_sim + g2_sim), rel=REL)


@pytest.mark.parametrize("rate_i", [False, True], ids=["rate_i=0", "rate_i=default"])
def test_eq28_poles_are_the_assembled_loops(paper, rate_i):
    """G_d's poles are the eigenvalues of the block loop closed with the uncertainty
    (u_a's path carries alpha1 omega - alpha2 G R_PID omega back into w), apart from the
    rate integrator's 0 when k_i = 0, a state the output never sees (the D filter's -1 / t_f
    with k_d = 0 is in both). Without the fix the certificate had a pole at exactly 0 here."""
    law, vehicle = paper
    v = vehicle if rate_i else _no_rate_i(vehicle)
    lp = certificate.loop_for(law, v)
    for a1, a2, lam in ((0.5, 0.5, 0.1), (-0.5, 0.5, 1.0), (0.5, -0.5, 2.0)):
        a, b, c3, c2 = closed_loop(lp, 20.0, lam, True)
        # w = -(alpha2 G2 - alpha1 G3) feedback: G_d = (1 + alpha2 G2 - alpha1 G3)^-1
        ev = np.linalg.eigvals(a - np.outer(b, a2 * c2 - a1 * c3))
        got = certificate.eq28_poles(lp, 20.0, a1, a2, lam, actuator=True)
        keep = [e for e in ev if abs(e) > 1e-9]
        assert len(keep) == len(got) == len(ev) - (0 if rate_i else 1)
        for g in got:
            assert np.min(np.abs(np.array(keep) - g)) < 1e-6 * max(1.0, abs(g))
        assert max(g.real for g in got) < -0.1
    c = certificate.certify(law, v)
    assert c.eq28_holds and c.eq28_max_real_1_s < -0.1


def test_cancel_origin_and_the_l1_norm_of_a_cancelled_integrator():
    n, d = certificate.cancel_origin([1.0, 0.0, 0.0], [1.0, 3.0, 2.0, 0.0])
    np.testing.assert_array_equal(n, [1.0, 0.0])
    np.testing.assert_array_equal(d, [1.0, 3.0, 2.0])
    n, d = certificate.cancel_origin([0.0, 2.0], [1.0, 1.0])
    np.testing.assert_array_equal(n, [2.0])
    np.testing.assert_array_equal(d, [1.0, 1.0])
    # s / (s (s + 1)) is 1 / (s + 1); a bare integrator still has no L1 norm
    assert certificate.l1_norm([1.0, 0.0], [1.0, 1.0, 0.0]) == pytest.approx(1.0, rel=1e-4)
    assert certificate.l1_norm([1.0], [1.0, 0.0]) == math.inf
    # 0 / s: the zero system's norm is 0, not a division by nothing
    assert certificate.l1_norm([0.0], [1.0, 0.0]) == 0.0


def test_no_attitude_loop_and_no_integrator_is_finite(paper):
    """A rate-only baseline (k_att = 0, k_i = 0) has no integrator at all: R_PID's s^2 cancels
    whole. With a rate integrator and no attitude loop, one s cancels."""
    law, vehicle = paper
    base = certificate.loop_for(law, vehicle)
    for ki in (0.0, 1.0):
        lp = dataclasses.replace(base, katt=0.0, ki=ki)
        g3_sim, g2_sim = simulated_norms(lp, 20.0, 1.0, True)
        assert certificate.small_gain(lp, 20.0, 0.5, 0.5, actuator=True) == pytest.approx(
            0.5 * (g3_sim + g2_sim), rel=REL)


def test_certify_command_without_rate_integrator(tmp_path):
    """`mavaug certify` on paper-load with a vehicle whose rate_i = 0: finite numbers."""
    from mavaug.cli import main
    from mavaug.config import CONFIG_DIR

    text = (CONFIG_DIR / "vehicle.toml").read_text()
    lines = [("rate_i_nm_rad = [0.0, 0.0, 0.0]" if ln.startswith("rate_i_nm_rad") else ln)
             for ln in text.splitlines()]
    (tmp_path / "vehicle.toml").write_text("\n".join(lines) + "\n")
    for name in ("paper-load.toml", "l1.toml", "mrac.toml"):
        (tmp_path / name).write_text((CONFIG_DIR / name).read_text())
    r = CliRunner().invoke(main, ["certify", str(tmp_path / "paper-load.toml"), "--json"])
    import json

    out = json.loads(r.stdout)
    assert r.exit_code == (0 if out["small_gain_holds"] and out["eq28_holds"] else 1), r.output
    sc = load_scenario(str(tmp_path / "paper-load.toml"))
    assert sc.nominal.baseline.rate_i_nm_rad[1] == 0.0
    for key in ("small_gain", "small_gain_actuator", "small_gain_actuator_lam_lo"):
        assert math.isfinite(out[key]) and 0.5 < out[key] < 2.0
    assert out["eq28_holds"] is True and out["eq28_max_real_1_s"] < -0.1


def test_baseline_kinds_reach_the_loop(paper):
    """``pd`` flies no integrator whatever its rate_i (the certificate of pid with rate_i = 0);
    ``geometric`` is R_PID = k_Omega + k_R / s (kp = k_Omega, ki = k_R, katt = 0), checked
    against the block loop, whose rate integrator z = -theta then carries k_R theta."""
    law, vehicle = paper
    pd = dataclasses.replace(vehicle, baseline=dataclasses.replace(vehicle.baseline, kind="pd"))
    assert pd.baseline.rate_i_nm_rad[1] > 0.0
    assert certificate.certify(law, pd).as_dict() == certificate.certify(law,
                                                                         _no_rate_i(vehicle)).as_dict()
    # the cascade's rigid-body poles: k_R = rate_p attitude_p, k_Omega = rate_p
    geo = dataclasses.replace(vehicle, mode="attitude", baseline=dataclasses.replace(
        vehicle.baseline, kind="geometric", geometric_kr_nm_rad=(17.1, 17.1, 2.0),
        geometric_komega_nm_s_rad=(5.7, 5.7, 1.0)))
    lp = certificate.loop_for(law, geo)
    assert (lp.kp, lp.ki, lp.katt, lp.kd) == (5.7, 17.1, 0.0, 0.0)
    g3_sim, g2_sim = simulated_norms(lp, 20.0, 1.0, True)
    assert certificate.small_gain(lp, 20.0, 0.5, 0.5, actuator=True) == pytest.approx(
        0.5 * (g3_sim + g2_sim), rel=REL)
    c = certificate.certify(law, geo)
    assert math.isfinite(c.small_gain_actuator) and c.eq28_holds
