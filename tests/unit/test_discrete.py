"""The discrete adaptation check (mavaug/analysis/discrete.py), against closed forms and against
the laws' own step in closed loop.

- L1's 2 x 2 loop: its limit is the closed form omega^2 = 2 (1 + phi) / (dt psi), and below it
  the spectral radius never falls under sqrt(phi);
- the MRAC's loop through the actuator: its limit is the continuous loop's, found independently
  from the phase crossover of lam omega^2 e^{-s t_d} / (s (s - a) (tau s + 1)) (the hold and the
  Euler step's half ticks cancel);
- simulation: L1Law and MracObserverLaw (their step, as flown) with an in-test plant: a rigid
  axis K0 (A0 omega + g + d), its actuator the law's own model (lag by an exact 0.2 ms
  discretisation, delay a FIFO of those steps), a rate P baseline, a constant disturbance d.
  With one estimate adapted at a fraction f of its predicted limit, the estimate converges for
  f < 1 and runs to its bound for f > 1; the measured growth per tick (L1) or per second (MRAC)
  is the predicted spectral radius's, at 500 Hz and 250 Hz.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

from mavaug.analysis import discrete
from mavaug.config import law_for, load_vehicle
from mavaug.laws import ESTIMATES, GAINS, L1Law, LawInput, MracObserverLaw, make_law
from mavaug.laws.mrac_observer import MracAdaptation, MracSettings

pytestmark = pytest.mark.unit

PITCH = 1
H_S = 0.0002            # the in-test plant's step


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle("vehicle.toml")


def params(kind, vehicle, hz, settings=None):
    """The law's parameters on ``vehicle`` at ``hz``: the shipped file's, or ``settings``."""
    s = law_for(kind).law if settings is None else settings
    return make_law(s, dataclasses.replace(vehicle, control_rate_hz=hz)).p


#: the test-bed's earlier MRAC (L = -20 1/s, Gamma 30 / 30 / 0 / 450 at 500 Hz): a law whose gains
#: together sit at their discrete limit, where the check is validated against the law's step
EARLIER_MRAC = MracSettings(
    l_gain_x_act=-0.36, adaptation_x_act=MracAdaptation(
        theta_omega=0.155110947198, theta_ub=0.310221894396, theta_f=0.0,
        theta_sigma=0.600742115311))


def only(p, names, name, gamma, wide=1e3, lam_bounds=(0.01, 100.0)):
    """``p`` with only ``name`` adapted, at ``gamma`` (every axis), its bound +-``wide`` (lam:
    ``lam_bounds``), u_a unclamped: the projection stays out of the linear loop."""
    j = names.index(name)
    g = [(0.0,) * 3] * len(names)
    g[j] = (gamma,) * 3
    lo, hi = list(p.lo), list(p.hi)
    lo[j], hi[j] = ((lam_bounds[0],) * 3, (lam_bounds[1],) * 3) if name == "lam" else \
        ((-wide,) * 3, (wide,) * 3)
    return dataclasses.replace(p, gamma=tuple(g), lo=tuple(lo), hi=tuple(hi),
                               u_limit_nm=(1e9,) * 3)


def fly(law, p, dt_s, n_ticks, d_nm, kp=0.5, w_ref=0.0):
    """The in-test plant on the pitch axis (module docstring), the baseline u_b = kp (w_ref -
    omega) from omega = w_ref; the law's estimates per tick."""
    k0, a0, lag, delay = p.k0[PITCH], p.a0[PITCH], p.actuator_lag_s, p.actuator_delay_s
    m = np.zeros((4, 4))
    m[:2, :2] = [[k0 * a0, k0], [0.0, -1.0 / lag]]
    m[:2, 2] = [0.0, 1.0 / lag]
    m[:2, 3] = [k0 * d_nm, 0.0]
    e = expm(m * H_S)
    (p00, p01), (p10, p11) = e[:2, :2]
    gu0, gu1 = e[:2, 2]
    gd0, gd1 = e[:2, 3]
    n_sub = int(round(dt_s / H_S))
    fifo = [0.0] * int(round(delay / H_S))
    w, g, ua = w_ref, 0.0, 0.0
    out = []
    for _ in range(n_ticks):
        ub = kp * (w_ref - w)
        ua = law.step(LawInput((0.0, w, 0.0), (0.0, ub, 0.0), (0.0, ua, 0.0)), dt_s).u_a_nm[1]
        for _ in range(n_sub):
            fifo.append(ub + ua)
            u = fifo.pop(0)
            w, g = p00 * w + p01 * g + gu0 * u + gd0, p10 * w + p11 * g + gu1 * u + gd1
        out.append(law.estimates())
    return out


def test_l1_limit_is_the_closed_form():
    for a in (-5.0, -50.2, -300.0):
        for dt in (0.001, 0.002, 0.004, 0.01):
            w2 = discrete.limit_omega2(a, dt)
            assert w2 == pytest.approx(discrete.l1_limit_omega2(a, dt), rel=1e-8)
            phi = math.exp(a * dt)
            # below the limit: either two real roots (one above sqrt phi) or |z| = sqrt(phi)
            for f in (0.01, 0.3, 0.6, 0.9):
                rho = discrete.spectral_radius(discrete.loop_matrix(a, dt, f * w2))
                assert math.sqrt(phi) - 1e-12 <= rho < 1.0
            assert discrete.spectral_radius(discrete.loop_matrix(a, dt, 1.001 * w2)) > 1.0
    # the test-bed at 500 Hz: a = K0 A0 + L = -50.2 1/s, 1000.4 rad/s
    assert math.sqrt(discrete.l1_limit_omega2(-50.2, 0.002)) == pytest.approx(1000.42, abs=0.01)


@pytest.mark.parametrize("delay_s", [0.0, 0.002, 0.006])
def test_mrac_limit_is_the_continuous_loops(delay_s):
    """The phase crossover of lam w^2 e^{-s t_d} / (s (s - a)(tau s + 1)): -180 deg at w_c,
    and the gain there is 1 at w^2 = w_c |w_c - a| |tau w_c + 1| (moduli)."""
    a, tau = -20.2, 0.015

    def phase(w):
        return (-math.pi / 2 - math.atan(w / abs(a)) - math.atan(w * tau) - w * delay_s
                + math.pi)

    wc = brentq(phase, 1e-3, 1e4)
    want = wc * math.hypot(wc, a) * math.hypot(1.0, wc * tau)
    for dt in (0.001, 0.002, 0.004):
        got = discrete.limit_omega2(a, dt, tau, delay_s, through_actuator=True)
        assert got == pytest.approx(want, rel=2e-4)
    if delay_s == 0.0:   # Routh: |a| (1 + |a| tau) / tau
        assert want == pytest.approx(abs(a) * (1 + abs(a) * tau) / tau, rel=1e-9)


def test_loop_matrix_shapes_and_fractional_delay():
    # the delay line: u_{k-1} .. u_{k-n-2} for t_d = (n + f) dt
    assert discrete.loop_matrix(-20.0, 0.002, 100.0, 0.015, 0.002, True).shape == (5, 5)
    assert discrete.loop_matrix(-20.0, 0.004, 100.0, 0.015, 0.002, True).shape == (4, 4)
    assert discrete.loop_matrix(-20.0, 0.002, 100.0, 0.0, 0.0, True).shape == (3, 3)
    # a fractional delay lies between the whole ones, on the limit
    lims = [discrete.limit_omega2(-20.0, 0.002, 0.015, d, True) for d in (0.002, 0.003, 0.004)]
    assert lims[0] > lims[1] > lims[2]
    # no actuator, no delay: the MRAC form is the L1 form (e, u, and an unused u_{k-2})
    w2 = 5e4
    m1 = discrete.loop_matrix(-50.0, 0.002, w2)
    m2 = discrete.loop_matrix(-50.0, 0.002, w2, 0.0, 0.0, True)
    np.testing.assert_allclose(m2[:2, :2], m1, rtol=1e-12, atol=1e-15)
    assert discrete.spectral_radius(m2) == pytest.approx(discrete.spectral_radius(m1), rel=1e-12)


@pytest.mark.parametrize("hz", [500.0, 250.0])
def test_l1_law_converges_below_its_limit_and_diverges_above(vehicle, hz):
    dt = 1.0 / hz
    # the paper's C(s): the check's loop is the estimate's and e's alone, u_a a slow filter's
    # output; a lead C(s)'s u_a answers within the tick (past the limit sigma then grows
    # slower than the check's rate: docs/PARETO.md)
    p0 = dataclasses.replace(params("l1", vehicle, hz), tau_f_s=0.0, tau_lead_s=0.0)
    lim = discrete.adaptation_stability(p0, dt, axes=(PITCH,)).estimate("sigma", PITCH).gamma_limit
    d = 0.5
    below = only(p0, ESTIMATES, "sigma", 0.95 * lim)
    est = fly(L1Law(below), below, dt, int(1.0 / dt), d)
    sig = np.array([x["sigma"][PITCH] for x in est])
    assert abs(sig[-1] - d) < 1e-4 and np.max(np.abs(sig)) < 10 * d
    for f in (1.01, 1.05):
        above = only(p0, ESTIMATES, "sigma", f * lim, wide=1e6)
        rho = discrete.adaptation_stability(above, dt, axes=(PITCH,)).estimate(
            "sigma", PITCH).spectral_radius
        err = np.abs(np.array([x["sigma"][PITCH] for x in fly(L1Law(above), above, dt, 200,
                                                                     d)]) - d)
        n = int(np.argmax(err > 1e4))
        assert n > 5                         # it reached 1e4 (from 0.5) within 200 ticks
        k = np.arange(n // 3, n)
        per_tick = math.exp(np.polyfit(k, np.log(err[n // 3:n]), 1)[0])
        assert per_tick == pytest.approx(rho, rel=0.03)


@pytest.mark.parametrize("hz", [500.0, 250.0])
def test_mrac_law_grows_at_the_predicted_rate(vehicle, hz):
    """theta_sigma at 0.9 and 1.1 of its limit: the envelope of e decays / grows at
    ln(rho) / dt (1/s), within 10 % (the loop is slow near its limit: 4 s of flight)."""
    dt = 1.0 / hz
    p0 = params("mrac", vehicle, hz, EARLIER_MRAC)
    lim = discrete.adaptation_stability(p0, dt, axes=(PITCH,)).estimate(
        "theta_sigma", PITCH).gamma_limit
    for f in (0.9, 1.1):
        p = only(p0, GAINS, "theta_sigma", f * lim)
        rho = discrete.adaptation_stability(p, dt, axes=(PITCH,)).estimate(
            "theta_sigma", PITCH).spectral_radius
        assert bool(rho < 1.0) is (f < 1.0)
        e = np.abs([x["e"][PITCH] for x in fly(MracObserverLaw(p), p, dt, int(4.0 / dt), 0.5)])
        w = len(e) // 6
        peaks = [np.max(e[i * w:(i + 1) * w]) for i in range(1, 6)]
        t = [(i + 0.5) * w * dt for i in range(1, 6)]
        rate = np.polyfit(t, np.log(peaks), 1)[0]
        want = math.log(rho) / dt
        assert bool(rate > 0.0) is (f > 1.0)
        assert rate == pytest.approx(want, rel=0.1)


def test_l1_estimates_together_share_one_limit(vehicle):
    """sigma and alpha1 adapted together, the vehicle turning at omega ~ 1 rad/s (alpha1's
    regressor; the rate P baseline holds it at w_ref kp / (kp - A0), passed as x_ref): each
    alone well inside its limit, the pair scaled to 0.95 of the combined limit settles, to
    1.05 runs to a bound."""
    hz = 500.0
    dt = 1.0 / hz
    kp, w_ref = 5.0, 1.0
    p0 = params("l1", vehicle, hz)
    w_trim = w_ref * kp / (kp - p0.a0[PITCH])
    x_ref = (w_trim, 1.0, 1.0, 1.0, 1.0)
    j_s, j_1 = ESTIMATES.index("sigma"), ESTIMATES.index("alpha1")
    base = only(p0, ESTIMATES, "alpha1", 1.0)
    lo, hi, g = list(base.lo), list(base.hi), list(base.gamma)
    lo[j_s], hi[j_s], g[j_s] = (-1e3,) * 3, (1e3,) * 3, (1.0,) * 3
    base = dataclasses.replace(base, lo=tuple(lo), hi=tuple(hi), gamma=tuple(g))
    ws, w1 = 300.0, 200.0           # bandwidths, rad/s: sigma, alpha1
    chk0 = discrete.adaptation_stability(base, dt, x_ref=x_ref, axes=(PITCH,))
    per_s = ws ** 2 / chk0.estimate("sigma", PITCH).bandwidth_rad_s ** 2
    per_1 = w1 ** 2 / chk0.estimate("alpha1", PITCH).bandwidth_rad_s ** 2

    def with_scale(scale):
        gg = [(0.0,) * 3] * 5
        gg[j_s], gg[j_1] = (scale * per_s,) * 3, (scale * per_1,) * 3
        return dataclasses.replace(base, gamma=tuple(gg))

    chk = discrete.adaptation_stability(with_scale(1.0), dt, x_ref=x_ref, axes=(PITCH,))
    ax = chk.axes[0]
    assert ax.names == ("alpha1", "sigma")
    assert ax.bandwidth_rad_s == pytest.approx(math.hypot(ws, w1), rel=1e-9)
    assert ax.scale_limit == pytest.approx(ax.bandwidth_limit_rad_s ** 2 / (ws ** 2 + w1 ** 2),
                                           rel=1e-12)
    assert 1.8 < ax.scale_limit < 8.0
    for f, grows in ((0.95, False), (1.05, True)):
        p = with_scale(f * ax.scale_limit)
        rho = discrete.adaptation_stability(p, dt, x_ref=x_ref,
                                            axes=(PITCH,)).axes[0].spectral_radius
        # each alone is stable at these gains; together they are stable iff f < 1
        assert all(e.stable for e in discrete.adaptation_stability(p, dt, x_ref=x_ref,
                                                                   axes=(PITCH,)).estimates)
        assert bool(rho > 1.0) is grows
        est = fly(L1Law(p), p, dt, int(1.0 / dt), 0.5, kp=kp, w_ref=w_ref)
        sig = np.array([x["sigma"][PITCH] for x in est])
        a1 = np.array([x["alpha1"][PITCH] for x in est])
        if grows:
            assert np.max(np.abs(sig)) >= 1e3
        else:
            # the pair settles on sigma + alpha1 omega = d (the direction the regressors
            # cannot tell apart is neutral, z = 1)
            assert abs(sig[-1] + a1[-1] * w_trim - 0.5) < 1e-4
            assert np.ptp(sig[-50:]) < 1e-6 and np.max(np.abs(sig)) < 1e3


def test_the_shipped_laws_on_the_test_bed(vehicle):
    """configs/l1.toml and configs/mrac.toml pass at 500 and 250 Hz, with a factor of more than
    4 on Gamma to spare on every axis; the test-bed's earlier MRAC had theta_sigma within the
    gain margin of its limit, and its gains together at the limit itself (scale < 1.1)."""
    for hz in (500.0, 250.0):
        c = discrete.adaptation_stability(params("l1", vehicle, hz), 1.0 / hz)
        assert c.ok and c.messages() == []
        assert {e.name for e in c.estimates} == {"alpha1", "alpha2", "lam", "sigma"}
        shipped = discrete.adaptation_stability(params("mrac", vehicle, hz), 1.0 / hz)
        assert shipped.ok and shipped.messages() == []
        assert all(a.scale_limit > 4.0 for a in shipped.axes)
        m = discrete.adaptation_stability(params("mrac", vehicle, hz, EARLIER_MRAC), 1.0 / hz)
        ts = m.estimate("theta_sigma", PITCH)
        assert ts.stable and not ts.ok and 1.0 < ts.gamma_limit / ts.gamma < 2.0
        assert 1.0 < m.axes[PITCH].scale_limit < 1.1
        msgs = m.messages()
        assert any(s.startswith(discrete.adaptation_key("mrac") + ".theta_sigma = ")
                   and "on pitch" in s and "passes" in s for s in msgs)


def test_messages_name_the_key_the_value_and_what_passes(vehicle):
    p0 = params("l1", vehicle, 500.0)
    lim = discrete.adaptation_stability(p0, 0.002).estimate("sigma", 0).gamma_limit
    p = only(p0, ESTIMATES, "sigma", 5.0 * lim)
    c = discrete.adaptation_stability(p, 0.002, axes=(0,))
    e = c.estimate("sigma", 0)
    assert not e.stable and e.spectral_radius > 1.0 and not c.ok
    (line,) = c.messages(key="law.adaptation_rad_s")
    assert line.startswith(f"law.adaptation_rad_s.sigma = {e.bandwidth_rad_s:.4g} rad/s")
    assert "unstable at dt = 2 ms on roll" in line
    assert f"at most {e.bandwidth_max_rad_s:.4g} rad/s" in line
    assert e.bandwidth_max_rad_s == pytest.approx(e.bandwidth_limit_rad_s / math.sqrt(2.0))
    assert e.gamma_max == pytest.approx(e.gamma_limit / 2.0)
    tick = c.messages(key="law.adaptation_x_tick")[0]
    assert f"= {e.bandwidth_rad_s * 0.002:.4g} (omega dt)" in tick
    act = c.messages(key="law.adaptation_x_act")[0]
    assert f"{e.bandwidth_rad_s * c.actuator_time_s:.4g} (omega tau_act)" in act
    d = c.as_dict()
    assert d["ok"] is False and d["estimates"][0]["axis"] == "roll"
    assert d["messages"] == c.messages()
    with pytest.raises(KeyError, match="alpha3 on roll"):
        c.estimate("alpha3", 0)


def test_gamma_float_or_per_axis_and_bad_input(vehicle):
    assert discrete._per_axis(3.0, 2) == 3.0 and discrete._per_axis((1.0, 2.0, 3.0), 2) == 3.0
    p = params("l1", vehicle, 500.0)
    # a gain margin of 1 passes up to the limit itself
    c1 = discrete.adaptation_stability(p, 0.002, gain_margin=1.0, axes=(1,))
    assert c1.estimate("sigma", 1).gamma_max == c1.estimate("sigma", 1).gamma_limit
    with pytest.raises(TypeError, match="L1Params or an MracParams"):
        discrete.adaptation_stability(object(), 0.002)
    with pytest.raises(ValueError, match="dt_s = 0.0"):
        discrete.adaptation_stability(p, 0.0)
    with pytest.raises(ValueError, match="gain_margin = 0.5"):
        discrete.adaptation_stability(p, 0.002, gain_margin=0.5)
    assert discrete.adaptation_key("l1").startswith("law.adaptation")
    assert discrete.adaptation_key("no-such-law") == "law.adaptation"


def test_expm_matches_scipy():
    rng = np.random.default_rng(3)
    for scale in (1e-3, 0.5, 30.0):
        m = rng.normal(size=(4, 4)) * scale
        np.testing.assert_allclose(discrete.expm(m), expm(m), rtol=1e-10, atol=1e-12)


def test_messages_of_the_estimates_together_and_in_file_units(vehicle):
    """The earlier MRAC checked at 4 ms though converted at 2 ms: theta_sigma's line gives the
    file's value (omega tau_act at the nominal tick), and the axis line, the three gains
    together near their common limit, the factor that would pass."""
    p = params("mrac", vehicle, 500.0, EARLIER_MRAC)
    c = discrete.adaptation_stability(p, 0.004, nominal_dt_s=0.002, axes=(PITCH,))
    assert c.actuator_time_s == pytest.approx(p.actuator_lag_s + p.actuator_delay_s + 0.001)
    ts = c.estimate("theta_sigma", PITCH)
    lines = c.messages(key="law.adaptation_x_act")
    assert len(lines) == 2
    assert lines[0].startswith(f"law.adaptation_x_act.theta_sigma = "
                               f"{ts.bandwidth_rad_s * c.actuator_time_s:.4g} (omega tau_act)")
    ax = c.axes[0]
    assert lines[1].startswith("law.adaptation_x_act.{theta_omega, theta_ub, theta_sigma} "
                               "together on pitch")
    assert f"at most {math.sqrt(ax.scale_limit / 2.0):.3g}" in lines[1]
