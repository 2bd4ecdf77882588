"""The paper's direct MRAC with an observer (mavaug/laws/mrac_observer.py): each gain pinned by a
case where its uncertainty alone is present, on the exact plant of tests/support/pinned.py (no
actuator model: the law's G(s) is the one-step hold the plant applies).

Matched form (module docstring): d omega/dt = K0 (A0 omega + u_b) + K0 lambda (u_a + theta^T Phi)
with theta = (alpha1, alpha2, alpha3, sigma) / lambda and, from Eqs. 12-15 with Lambda = lambda,
alpha1 = (lambda - 1) A0 + lambda A_delta, alpha2 = lambda - 1, sigma = lambda d. So the true
gains are theta_omega = (lambda - 1) A0 / lambda + A_delta, theta_ub = (lambda - 1) / lambda and
theta_sigma = d.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mavaug.config import law_for, load_scenario
from mavaug.laws import GAINS, LawInput, MracObserverLaw, MracParams, make_law
from support.pinned import A0, I0, Plant, run

pytestmark = pytest.mark.unit


def law(gamma, l_gain_1_s=-20.0):
    """The law on the nominal model I0, A0 with the bounds of configs/mrac.toml."""
    a3 = (I0[1] - I0[2], I0[2] - I0[0], I0[0] - I0[1])       # -H0
    z = (0.0, 0.0, 0.0)
    lo = ((-0.5,) * 3, (-0.5,) * 3, tuple(a - 0.1 for a in a3), (-3.0,) * 3)
    hi = ((0.5,) * 3, (0.5,) * 3, tuple(a + 0.1 for a in a3), (3.0,) * 3)
    return MracObserverLaw(MracParams(
        k0=tuple(1.0 / i for i in I0), a0=A0, l_gain_1_s=l_gain_1_s, eps=0.9, gamma=gamma,
        lo=lo, hi=hi, init=(z, z, a3, z), actuator_lag_s=0.0, actuator_delay_s=0.0,
        u_limit_nm=(5.0, 5.0, 5.0)))


def test_theta_sigma_reaches_a_constant_torque_and_u_a_cancels_it():
    """d = 0.3 N m on pitch from 1 s, the plant otherwise nominal (lambda = 1): theta_sigma -> d
    = 0.3 N m and u_a -> -0.3 N m. The theta_sigma loop is s^2 + |a| s + Gamma PB K0 with
    a = K0 A0 + L = -20.2 1/s, PB = K0 / (2 |a|) = 0.2475: omega_n = sqrt(450 * 0.2475 * 10) =
    33 rad/s, zeta = 0.3, so it settles within 2 % in about 4 / (zeta omega_n) = 0.4 s; the
    test allows 1 s."""
    h = run(law((0.0, 0.0, 0.0, 450.0)), Plant(d_nm=(0.0, 0.3, 0.0), d_on_s=1.0), 3.0)
    settle = h.settle_s("theta_sigma", 1, 0.3, 0.006) - 1.0
    print(f"theta_sigma within 2 % of 0.3 N m {settle:.3f} s after the step")
    assert settle < 1.0
    late = h.t_s > 2.5
    assert np.mean(h.u_a_nm[late, 1]) == pytest.approx(-0.3, rel=0.01)
    assert np.abs(h.est["e"][late, 1]).max() < 1e-3
    assert np.abs(h.est["theta_ub"]).max() == 0.0           # Gamma = 0: untouched


def test_theta_ub_reaches_an_input_gain_error():
    """Both torques act with gain lambda = 0.8 (b_b = b_a = 0.8): theta_ub -> (lambda - 1) /
    lambda = -0.25. Within 0.01 of it in under 8 s of the sum-of-sines reference."""
    h = run(law((0.0, 300.0, 0.0, 0.0)), Plant(b_b=(1.0, 0.8, 1.0), b_a=(1.0, 0.8, 1.0)), 10.0)
    settle = h.settle_s("theta_ub", 1, -0.25, 0.01)
    print(f"theta_ub within 0.01 of -0.25 after {settle:.2f} s")
    assert settle < 8.0
    assert h.est["theta_ub"][-1, 1] == pytest.approx(-0.25, abs=0.005)


def test_theta_omega_reaches_a_damping_offset():
    """The true damping is A0 - 0.2 N m s/rad (lambda = 1): theta_omega -> A_delta = -0.2.
    Within 0.01 of it in under 2 s."""
    h = run(law((300.0, 0.0, 0.0, 0.0)), Plant(damping_nm_s_rad=(-0.02, -0.22, -0.02)), 3.0)
    settle = h.settle_s("theta_omega", 1, -0.2, 0.01)
    print(f"theta_omega within 0.01 of -0.2 after {settle:.2f} s")
    assert settle < 2.0
    assert h.est["theta_omega"][-1, 1] == pytest.approx(-0.2, abs=0.005)


def test_hedge_lets_the_gains_learn_while_disengaged_without_winding_up():
    """The augmenter applies nothing (u_a applied = 0 every step) on a plant with d = 0.3 N m:
    the observer is told the command that did not act (g_h = G (0 - u_a)), so it follows the
    plant, e -> 0 and theta_sigma settles on d = 0.3 N m instead of running to its 3 N m bound.
    The plant here is I w' = A0 w + u_b + d with u_b = -0.5 w, integrated exactly per step."""
    m = law((0.0, 0.0, 0.0, 450.0))
    dt, w = 0.001, 0.0
    a = A0[1] / I0[1] - 0.5 / I0[1]
    for _ in range(3000):
        ub = -0.5 * w
        m.step(LawInput((0.0, w, 0.0), (0.0, ub, 0.0), (0.0, 0.0, 0.0)), dt)
        w = w * math.exp(a * dt) + (math.exp(a * dt) - 1.0) / a * 0.3 / I0[1]
    est = m.estimates()
    assert est["theta_sigma"][1] == pytest.approx(0.3, rel=0.01)
    assert abs(est["e"][1]) < 1e-3


def test_registered_as_mrac_with_its_own_file_and_the_nominal_model():
    """configs/mrac.toml is the direct law: L = l_gain_x_act / tau_act = -1.8 / 18 ms = -100 1/s
    on the test-bed (faster than L1's -50: the damping its faster adaptation needs; its sup e,
    0.10 rad/s, stays above L1's as in the paper), K0 = 1 / I0, the gains in GAINS order start
    at 0 but theta_f at -H0, and every estimate
    stays in its bound."""
    sc = load_scenario("paper-load")
    lf = law_for("mrac", sc)
    m = make_law(lf.law, sc.vehicle)
    assert type(m) is MracObserverLaw and m.kind == "mrac"
    p = m.p
    assert p.l_gain_1_s == pytest.approx(-100.0, rel=1e-14)     # l_gain_x_act / tau_act
    assert p.l_gain_1_s < law_for("l1", sc).law.l_gain_1_s
    assert p.k0 == pytest.approx((10.0, 10.0, 1.0 / 0.18))
    est = m.estimates()
    assert tuple(est) == GAINS + ("omega_hat", "e")
    assert est["theta_f"] == pytest.approx((-0.08, 0.08, 0.0))
    assert est["theta_omega"] == est["theta_ub"] == est["theta_sigma"] == (0.0, 0.0, 0.0)


# --------------------------------------------------------------------------------------------
# under the augmenter, on the SITL plant with the paper's load


def _fly(plant, aug, seconds):
    out = []
    for _ in range(int(round(seconds / plant.dt_s))):
        tel = plant.sense()
        u = aug.step(tel.time_s, tel.omega_rad_s, tel.u_b_nm)
        plant.advance(u)
        out.append(u)
    return np.array(out)


def _max_step_frac(seq, start, vehicle):
    d = np.abs(np.diff(np.vstack([np.asarray(start)[None, :], seq]), axis=0))
    return float((d / np.array(vehicle.torque_limit_nm)).max())


def test_augmenter_ramps_and_fault_latch_with_the_direct_law():
    """0.5 kg on arm 3 from the start, zero reference. Disengaged for 3 s: nothing applied,
    yet the hedge lets the gains learn without winding up: the observer follows the vehicle
    (|e| < 0.02 rad/s) and the law's command (theta_sigma and theta_ub u_b share it) is within
    5 % of the -1.373 N m that cancels the load. Engage and disengage ramps move u_a
    by at most 1 % of the torque limit a tick (the augmenter's guarantee). A poisoned observer
    resets the law, latches a fault and fades u_a to exactly 0; engaged again, the reset law
    learns the load afresh: u_a within 5 % of -1.373 N m 3 s later."""
    from mavaug.augmenter import Augmenter
    from sitl_plant.sim import Plant as SitlPlant
    sc = load_scenario("paper-load")
    v = sc.vehicle
    plant = SitlPlant(v, None, rng=np.random.default_rng(0))
    plant.set_load(3, 0.5)
    lf = law_for("mrac", sc)
    aug = Augmenter(lf, v, engaged=False)
    off = _fly(plant, aug, 3.0)
    assert np.all(off == 0.0)
    assert abs(aug.estimates()["e"][1]) < 0.02
    assert aug.law.state.u_cmd[1] == pytest.approx(-1.373, rel=0.05)
    aug.engage()
    on = _fly(plant, aug, 1.0)
    assert _max_step_frac(on[:250], off[-1], v) <= 0.01 + 1e-9        # the 0.5 s ramp
    assert on[-1, 1] == pytest.approx(-1.373, rel=0.05)
    aug.disengage()
    out = _fly(plant, aug, 0.7)
    assert _max_step_frac(out, on[-1], v) <= 0.01 + 1e-9
    assert np.all(out[300:] == 0.0)
    aug.engage()
    _fly(plant, aug, 1.0)
    aug.law.state.omega_hat[1] = float("nan")
    fade = _fly(plant, aug, 0.7)
    assert aug.status().fault_latched and aug.status().law_resets == 1
    assert np.all(np.isfinite(fade)) and np.all(fade[300:] == 0.0)
    aug.engage()
    back = _fly(plant, aug, 3.0)
    assert _max_step_frac(back[:250], fade[-1], v) <= 0.01 + 1e-9
    assert back[-1, 1] == pytest.approx(-1.373, rel=0.05)


@pytest.mark.parametrize("offset, lo_w, hi_w", [(-0.2, -0.1, 0.5), (0.2, -0.5, 0.1)])
def test_theta_omega_stops_at_its_own_bound(offset, lo_w, hi_w):
    """theta_omega is projected onto its own bound, not theta_ub's: with a damping offset of
    -0.2 (+0.2) N m s/rad it would settle on the offset, but its lower (upper) bound is 0.1 away
    from 0, tighter than theta_ub's [-0.5, 0.5] on that side, so it stays within its bound and
    ends on it."""
    m = law((300.0, 0.0, 0.0, 0.0))
    p = m.p
    lo, hi = list(p.lo), list(p.hi)
    lo[0], hi[0] = (lo_w,) * 3, (hi_w,) * 3
    m = MracObserverLaw(dataclasses.replace(p, lo=tuple(lo), hi=tuple(hi)))
    h = run(m, Plant(damping_nm_s_rad=(-0.02, -0.02 + offset, -0.02)), 3.0)
    tw = h.est["theta_omega"][:, 1]
    assert lo_w <= tw.min() and tw.max() <= hi_w
    edge = lo_w if offset < 0 else hi_w
    assert tw[-1] == pytest.approx(edge, abs=0.02)


def test_a_fresh_law_reports_its_start_values_and_no_error():
    """Before the first step (and after reset) the estimates are the start values of the
    bounds' table, the observer state and its error e are 0 on every axis."""
    m = law((300.0, 300.0, 0.0, 450.0))
    for _ in range(2):
        est = m.estimates()
        assert est["e"] == (0.0, 0.0, 0.0) and est["omega_hat"] == (0.0, 0.0, 0.0)
        for name, start in zip(GAINS, m.p.init):
            assert est[name] == tuple(start), name
        run(m, Plant(d_nm=(0.0, 0.3, 0.0), d_on_s=0.0), 0.2)
        assert m.estimates()["e"] != (0.0, 0.0, 0.0)
        m.reset()
