"""Behaviour the mutation run (docs/TESTING.md) found unpinned: each test names the survivor it
kills (mutmut's mutant of that function), so a rerun shows it killed.

mavaug/laws: the registry files the factory it is given and says why it refuses one; state_ok
holds exactly at the limit on every axis; G(s)'s fractional delay, its cap and its lag; the L1
law's actuator model starting at rest on the first u_b. mavaug/metrics: the indicators'
default window and their error message, sup |x| from after_s on inclusive, and the energy's
last rectangle.
mavaug/augmenter: the counters and flags a status reports after engage, disengage, reset and a
non-finite sample.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mavaug import metrics
from mavaug.augmenter import Augmenter
from mavaug.config import law_for, load_scenario
from mavaug.laws import L1Law, LawInput, l1_params, registry
from mavaug.laws.actuator import HISTORY, ActuatorModel

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def vehicle():
    return load_scenario("paper-load").vehicle


# -- mavaug/laws ------------------------------------------------------------------------------

def test_register_files_the_factory_and_names_a_bad_one(vehicle):
    """register: _FACTORIES[name] = factory (not None); the TypeError names law and factory."""
    made = []

    def factory(law_config, veh):
        made.append(law_config.kind)
        return L1Law.from_config(law_config, veh)

    registry.register("pinned-probe", factory)
    try:
        assert registry.factory("pinned-probe") is factory
        lf = law_for("l1")
        law = registry.make_law(dataclasses.replace(lf.law, kind="pinned-probe"), vehicle)
        assert made == ["pinned-probe"] and law.kind == "l1"
    finally:
        registry.unregister("pinned-probe")
    with pytest.raises(TypeError, match=r"law 'pinned-probe2': the factory 3 is not callable"):
        registry.register("pinned-probe2", 3)
    assert "pinned-probe2" not in registry.names()
    # a factory that returns something that is not a law: make_law says what it lacks
    registry.register("pinned-probe3", lambda law_config, veh: object())
    try:
        with pytest.raises(TypeError, match=r"law 'pinned-probe3': the factory returned <object "
                           r"object at \w+>, which lacks kind, reset, step, estimates or "
                           r"state_ok$"):
            registry.make_law(dataclasses.replace(law_for("l1").law, kind="pinned-probe3"),
                              vehicle)
    finally:
        registry.unregister("pinned-probe3")


@pytest.mark.parametrize("kind", ["l1", "mrac"])
def test_state_ok_holds_exactly_at_the_limit_on_every_axis(vehicle, kind):
    """state_ok: -limit <= omega_hat_i <= limit, both ends included, each axis (the L1
    predictor's state and the observer MRAC's)."""
    law = registry.make_law(law_for(kind).law, vehicle)
    lim = 7.0
    for i in range(3):
        for v, ok in ((lim, True), (-lim, True), (math.nextafter(lim, 9.0), False),
                      (math.nextafter(-lim, -9.0), False)):
            law.state.omega_hat = [0.0, 0.0, 0.0]
            law.state.omega_hat[i] = v
            assert law.state_ok(lim) is ok, (i, v)


def test_actuator_fractional_delay_interpolates_and_a_long_delay_is_capped():
    """G(s) with lag 0: a delay of 1.5 steps gives u_(k-1) + 0.5 (u_(k-2) - u_(k-1)) (the input
    of step k is u_(k-1)); a delay of 40 steps is capped at HISTORY - 2 = 30 steps."""
    u = [float(k * k % 17) for k in range(80)]
    m = ActuatorModel(0.0, 0.0015, n=1)
    out = [m.step([x], 0.001)[0] for x in u]
    for k in range(3, 80):
        assert out[k] == pytest.approx(u[k - 1] + 0.5 * (u[k - 2] - u[k - 1]), abs=1e-12)
    m = ActuatorModel(0.0, 0.040, n=1)
    out = [m.step([x], 0.001)[0] for x in u]
    cap = HISTORY - 2
    assert cap == 30
    for k in range(cap, 80):
        assert out[k] == u[k - cap]


def test_actuator_lag_is_the_exact_zoh_step():
    lag, dt = 0.015, 0.002
    phi = math.exp(-dt / lag)
    m = ActuatorModel(lag, 0.0, n=2)
    x = [0.0, 0.0]
    for k in range(50):
        u = [1.0, -0.5 * k]
        x = [phi * x[i] + (1.0 - phi) * u[i] for i in range(2)]
        assert m.step(u, dt) == pytest.approx(x, abs=1e-12)


def test_l1_starts_its_actuator_model_at_rest_on_the_first_u_b(vehicle):
    """The first sample: G(s) sits in steady state on that u_b, axis by axis, and u_a's at 0."""
    law = L1Law(l1_params(law_for("l1").law, vehicle))
    ub = (0.3, -0.2, 0.1)
    law.step(LawInput((0.0, 0.0, 0.0), ub, (0.0, 0.0, 0.0)), 0.002)
    assert law.state.g_b == pytest.approx(list(ub), abs=1e-12)
    assert law.state.g_a == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


# -- mavaug/metrics ---------------------------------------------------------------------------

def test_indicators_default_window_is_3_s_and_the_message_names_it():
    t = np.arange(0.0, 10.0, 0.01)
    err = np.where((t > 3.5) & (t < 3.6), 1.0, 0.0) + np.where(t > 6.5, 2.0, 0.0)
    row = metrics.indicators(t, np.radians(err), np.zeros_like(t), 3.0)
    # the 2 deg after 6.5 s lies outside [3, 6]: only the pulse at 3.5 s counts
    assert row.max_error_deg == pytest.approx(1.0)
    assert row.reaction_s == pytest.approx(0.51, abs=0.011)
    with pytest.raises(ValueError, match=r"indicator window \[20.0, 23.0\] s holds no samples"):
        metrics.indicators(t, t, t, 20.0)


def test_sup_abs_includes_after_s_and_energy_has_a_last_rectangle():
    t = np.array([0.0, 1.0, 2.0])
    assert metrics.sup_abs(t, np.array([9.0, 5.0, 1.0]), 1.0) == 5.0
    # ||M||_2 with rectangles of dt = 1 s, the last one too: sqrt(1 + 4 + 9)
    assert metrics.energy(t, np.array([1.0, 2.0, 3.0])) == pytest.approx(math.sqrt(14.0))
    two = np.array([0.0, 0.5])
    assert metrics.energy(two, np.array([2.0, 2.0])) == pytest.approx(math.sqrt(4.0))
    assert metrics.energy(np.array([3.0]), np.array([2.0])) == 0.0


# -- mavaug/augmenter -------------------------------------------------------------------------

def _aug(vehicle):
    return Augmenter(law_for("l1"), vehicle, engaged=True)


def test_status_counters_and_flags(vehicle):
    aug = _aug(vehicle)
    w, ub = (0.0, 0.1, 0.0), (0.0, 0.2, 0.0)
    aug.step(0.0, w, ub)
    aug.step(0.002, w, ub)
    st = aug.status()
    assert st.law == "l1" and st.u_a_nm == aug.u_a_nm and st.samples == 2
    aug.reset()
    aug.reset()
    assert aug.status().law_resets == 2
    aug.step(0.004, (math.nan, 0.0, 0.0), ub)
    aug.step(0.006, (math.inf, 0.0, 0.0), ub)
    assert aug.status().rejected_nonfinite == 2
    aug.disengage()
    assert aug.status().engaged is False and aug.transition is True
    aug._fault("probe")
    assert aug.status().fault_latched is True
    aug.engage()
    st = aug.status()
    assert st.engaged is True and st.fault_latched is False and st.fault_reason == ""
    assert aug.transition is True


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_each_adaptive_law_steps_as_its_own_projection(side):
    """The fast path of each estimate's update (inside the inner set: Proj = identity) must give
    what proj_step gives, with five different, asymmetric bounds, estimates placed in the
    projection band near one end and updates of either sign: every estimate j moves by
    proj_step(theta_j, Gamma_j x_j (-e PB), dt, lo_j, hi_j, eps), x = omega, g_b, f, g_a, 1."""
    from support import pinned

    from mavaug.laws.projection import proj_step

    base = pinned.params(gamma=(300.0, 400.0, 500.0, 600.0, 700.0))
    a3 = base.init[2]
    lo = ((-0.3,) * 3, (-0.6,) * 3, tuple(a - 0.05 for a in a3), (0.2,) * 3, (-1.0,) * 3)
    hi = ((0.7,) * 3, (0.2,) * 3, tuple(a + 0.15 for a in a3), (1.9,) * 3, (2.5,) * 3)
    p = dataclasses.replace(base, lo=lo, hi=hi)
    law = L1Law(p)
    dt = 0.002
    law.step(LawInput((0.3, -0.2, 0.4), (0.1, 0.2, -0.1), (0.0, 0.0, 0.0)), dt)
    # put each estimate 3 % of its width inside the end chosen by side (the projection band)
    for j in range(5):
        for i in range(3):
            end = hi[j][i] if side > 0 else lo[j][i]
            law.state.theta[j][i] = end - side * 0.03 * (hi[j][i] - lo[j][i])
    # and a few inside the inner set, where the update is the plain Euler step
    law.state.theta[0][2] = 0.5 * (lo[0][2] + hi[0][2])
    law.state.theta[4][2] = 0.5 * (lo[4][2] + hi[4][2])
    before = [list(v) for v in law.state.theta]
    w = (1.1, -0.9, 0.8)
    law.step(LawInput(w, (0.4, -0.3, 0.2), (0.05, -0.1, 0.02)), dt)
    s = law.state
    f = (w[1] * w[2], w[0] * w[2], w[0] * w[1])
    moved = 0
    for i in range(3):
        g = -s.e[i] * p.pb[i]
        x = (w[i], s.g_b[i], f[i], s.g_a[i], 1.0)
        for j in range(5):
            want = proj_step(before[j][i], p.gamma[j][i] * x[j] * g, dt, lo[j][i], hi[j][i],
                             p.eps)
            assert s.theta[j][i] == pytest.approx(want, rel=1e-12, abs=1e-15), (j, i)
            moved += want != before[j][i]
    assert moved >= 12


def test_control_law_cancels_the_estimates_and_is_clamped():
    """Eq. 32, direct form: u_a = -(alpha1 omega + alpha2 g_b + sigma + alpha3 f) / lambda with
    the estimates held (Gamma = 0), every term present; then clamped to +-u_limit both ways."""
    from support import pinned

    p = dataclasses.replace(pinned.params(gamma=(0.0,) * 5, direct=True), u_limit_nm=(50.0,) * 3)
    law = L1Law(p)
    th = law.state.theta
    vals = (0.2, -0.3, None, 0.7, 0.4)
    for j, v in enumerate(vals):
        if v is not None:
            th[j][:] = [v, -v, 0.5 * v]
    th[2][:] = [x + 0.05 for x in th[2]]
    w, ub = (0.5, -1.2, 0.8), (0.3, 0.6, -0.4)
    law.step(LawInput(w, ub, (0.0, 0.0, 0.0)), 0.002)
    out = law.step(LawInput(w, ub, (0.0, 0.0, 0.0)), 0.002).u_a_nm
    f = (w[1] * w[2], w[0] * w[2], w[0] * w[1])
    gb = law.state.g_b
    for i in range(3):
        a1, a2, a3, lam, sig = (th[j][i] for j in range(5))
        want = -(a1 * w[i] + a2 * gb[i] + sig + a3 * f[i]) / lam
        assert out[i] == pytest.approx(want, rel=1e-12)
    for sign in (1.0, -1.0):
        q = dataclasses.replace(p, u_limit_nm=(0.01, 0.02, 0.03))
        law = L1Law(q)
        law.state.theta[4][:] = [-sign * 2.0] * 3        # sigma: u* = +-2 / lambda
        law.step(LawInput((0.0,) * 3, (0.0,) * 3, (0.0,) * 3), 0.002)
        out = law.step(LawInput((0.0,) * 3, (0.0,) * 3, (0.0,) * 3), 0.002).u_a_nm
        assert out == (sign * 0.01, sign * 0.02, sign * 0.03)


@pytest.mark.parametrize("direct", [False, True])
def test_an_overflowing_finite_input_gives_the_safe_u_a(direct):
    """u* is NaN when a finite but absurd input overflows: rates of 1e200 rad/s make the
    coupling f = (w_y w_z, w_x w_z, w_x w_y) infinite, so alpha3 f is -+inf on roll and pitch
    and 0 inf = NaN on yaw (alpha3_z starts at 0). The NaN guard then gives the safe value
    u_a = 0 on that axis (and C(s) turns the infinite u* of the other axes into NaN too:
    inf + (u_prev - inf) e); the direct form clamps the infinite ones to the limit."""
    from support import pinned

    law = L1Law(pinned.params(gamma=(0.0,) * 5, direct=direct))
    lim = law.p.u_limit_nm
    big = (1e200, 1e200, 1e200)
    for _ in range(2):
        out = law.step(LawInput(big, (0.0,) * 3, (0.0,) * 3), 0.002).u_a_nm
        assert all(math.isfinite(x) for x in out)
        assert out == ((lim[0], -lim[1], 0.0) if direct else (0.0, 0.0, 0.0))


def test_l1_params_bounds_are_the_configured_spans_and_alpha3s_is_centred_on_minus_h0():
    """l1_params: alpha2 and lambda are bounded by the law file's pairs as they are, alpha1 by
    its pair times I0 per axis and sigma by its pair times the torque limit; alpha3's pair is a
    fraction of I0 about its nominal value -H0 = (I_y - I_z, I_z - I_x, I_x - I_y), where it
    starts (an asymmetric inertia makes all three components differ)."""
    inertia = (0.05, 0.1, 0.18)
    veh = dataclasses.replace(load_scenario("paper-load").vehicle, inertia_kg_m2=inertia,
                              torque_limit_nm=(1.0, 2.0, 0.3))
    lf = law_for("l1")
    p = l1_params(lf.law, veh)
    b = lf.law.bounds
    a3 = (0.1 - 0.18, 0.18 - 0.05, 0.05 - 0.1)
    for j, pair in ((1, b.alpha2), (3, b.lam)):
        assert p.lo[j] == (pair[0],) * 3 and p.hi[j] == (pair[1],) * 3, j
    for j, pair, scale in ((0, b.alpha1_1_s, inertia), (4, b.sigma_frac, (1.0, 2.0, 0.3))):
        assert p.lo[j] == pytest.approx(tuple(pair[0] * s for s in scale), rel=1e-15), j
        assert p.hi[j] == pytest.approx(tuple(pair[1] * s for s in scale), rel=1e-15), j
    assert p.lo[2] == pytest.approx(tuple(a + b.alpha3_frac[0] * i for a, i in zip(a3, inertia)),
                                    abs=1e-15)
    assert p.hi[2] == pytest.approx(tuple(a + b.alpha3_frac[1] * i for a, i in zip(a3, inertia)),
                                    abs=1e-15)
    assert p.init[2] == pytest.approx(a3, abs=1e-15)
    assert p.init[3] == (1.0,) * 3 and p.init[0] == p.init[1] == p.init[4] == (0.0,) * 3


def test_an_overflowing_finite_input_gives_the_observer_mracs_safe_u_a(vehicle):
    """The observer MRAC's u_a = -(theta_omega w + theta_ub u_b + theta_f f + theta_sigma): with
    rates of 1e200 rad/s theta_f f is -+inf on roll and pitch (clamped to the limit) and
    0 inf = NaN on yaw, where the NaN guard gives the safe value 0."""
    law = registry.make_law(law_for("mrac").law, vehicle)
    lim = law.p.u_limit_nm
    for _ in range(2):
        out = law.step(LawInput((1e200,) * 3, (0.0,) * 3, (0.0,) * 3), 0.002).u_a_nm
        assert out == (lim[0], -lim[1], 0.0)
