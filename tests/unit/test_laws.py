"""The law core (mavaug/laws): L1 (Eqs. 29-37), the paper's direct MRAC with an observer
("mrac"; its gains are pinned in tests/unit/test_mrac_observer.py), L1's predictor with the
direct control law (L1Params.direct) and off.

(a) any finite input gives a finite u_a within the torque limit and keeps every estimate inside
    its projection bound (Hypothesis);
(b) with no uncertainty u_a stays near zero and the baseline response is unchanged (the paper's
    "adaptation only when necessary"), on the real plant and on an exact nominal plant;
(c) sigma (MRAC: theta_sigma) converges to the load torque of paper-load and u_a cancels it;
(d) the discretisation comes from the real dt: 250 / 500 / 1000 Hz give the same indicators;
(e) the f(omega) term: the predictor carries alpha3 f with alpha3 at its nominal -H0;
(f) pitch-only is a special case of the three-axis law;
(g) the registry builds each law by name (MRAC is its own class).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavaug import engine, metrics
from mavaug.config import CONFIG_DIR, law_for, load_law, load_scenario
from mavaug.laws.settings import bandwidth_from_gamma
from mavaug.laws import (
    ESTIMATES,
    GAINS,
    L1Law,
    Law,
    LawInput,
    MracObserverLaw,
    OffLaw,
    l1_params,
    law_names,
    make_law,
)

pytestmark = pytest.mark.unit

ADAPTIVE = ("l1", "mrac")
#: the estimate of the lumped constant torque: L1's sigma, the direct MRAC's theta_sigma (with
#: lambda = 1 in the plant's model sigma / lambda = d, the load torque)
SIGMA = {"l1": "sigma", "mrac": "theta_sigma"}
#: the estimate that carries the gyroscopic term f (starting at -H0)
ALPHA3 = {"l1": "alpha3", "mrac": "theta_f"}
G = 9.80665


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("paper-load")


def _law_file(kind, alpha3_gamma=None):
    """The shipped law file of ``kind``; with ``alpha3_gamma``, the gyroscopic estimate (L1's
    alpha3, the MRAC's theta_f) adapting with that Gamma on the test-bed's pitch axis (500 Hz,
    K0 = 10, tau_act = 18 ms)."""
    lf = law_for(kind)
    if alpha3_gamma is not None:
        law = lf.law
        if kind == "l1":
            table, name, scale, l_gain = "adaptation_x_tick", "alpha3", 0.002, law.l_gain_1_s
        else:
            table, name, scale, l_gain = "adaptation_x_act", "theta_f", 0.018, \
                law.l_gain_x_act / 0.018
        bw = bandwidth_from_gamma(alpha3_gamma, 10.0, 10.0 * -0.02 + l_gain, 1.0) * scale
        law = dataclasses.replace(law, **{table: dataclasses.replace(
            getattr(law, table), **{name: bw})})
        lf = dataclasses.replace(lf, law=law)
    return lf


# law configurations exercised by the invariants: both simulation laws, the experiment's L1
# (Gamma = 1e5, narrow bounds) and an L1 with alpha3 adapting
LAW_CASES = {
    "l1": lambda: law_for("l1"),
    "mrac": lambda: law_for("mrac"),
    "l1-experiment": lambda: load_law(CONFIG_DIR / "l1-experiment.toml"),
    "l1-alpha3": lambda: _law_file("l1", alpha3_gamma=50.0),
    "mrac-alpha3": lambda: _law_file("mrac", alpha3_gamma=50.0),
}


def _attitude_vehicle(vehicle):
    return dataclasses.replace(vehicle, mode="attitude", inertia_kg_m2=(0.08, 0.1, 0.15))


# --------------------------------------------------------------------------------------------
# (a) finite in, finite and bounded out


def vec3(lim):
    x = st.floats(min_value=-lim, max_value=lim, allow_nan=False, allow_infinity=False)
    return st.tuples(x, x, x)


law_input = st.builds(LawInput, omega_rad_s=vec3(1e3), u_b_nm=vec3(1e3),
                      u_a_applied_nm=vec3(1e3))
huge_input = st.builds(LawInput, omega_rad_s=vec3(1e150), u_b_nm=vec3(1e300),
                       u_a_applied_nm=vec3(1e300))
dt_st = st.floats(min_value=1e-4, max_value=0.02)


def _check_step_sequence(law, vehicle, steps):
    law.reset()
    lim = vehicle.torque_limit_nm
    p = law.p
    for inp, dt in steps:
        out = law.step(inp, dt)
        for i in range(3):
            u = out.u_a_nm[i]
            assert math.isfinite(u), (inp, dt, out)
            assert abs(u) <= lim[i]
        est = law.estimates()
        # the bounded estimates, in the order of the params' lo / hi
        names = GAINS if isinstance(law, MracObserverLaw) else ESTIMATES
        for j, name in enumerate(names):
            for i in range(3):
                v = est[name][i]
                assert p.lo[j][i] <= v <= p.hi[j][i], (name, i, v, inp, dt)


@pytest.mark.parametrize("case", sorted(LAW_CASES))
@settings(max_examples=40, deadline=None)
@given(steps=st.lists(st.tuples(law_input, dt_st), min_size=1, max_size=60))
def test_any_finite_input_gives_bounded_finite_output(case, steps):
    vehicle = _attitude_vehicle(load_scenario("paper-load").vehicle)
    law = make_law(LAW_CASES[case]().law, vehicle)
    _check_step_sequence(law, vehicle, steps)


@pytest.mark.parametrize("kind", ADAPTIVE)
@settings(max_examples=25, deadline=None)
@given(steps=st.lists(st.tuples(huge_input, dt_st), min_size=1, max_size=30))
def test_extreme_finite_input_never_leaks_non_finite_output(kind, steps):
    vehicle = _attitude_vehicle(load_scenario("paper-load").vehicle)
    law = make_law(_law_file(kind, alpha3_gamma=50.0).law, vehicle)
    _check_step_sequence(law, vehicle, steps)


@pytest.mark.parametrize("kind", ADAPTIVE)
@settings(max_examples=30, deadline=None)
@given(steps=st.lists(st.tuples(law_input, dt_st), min_size=1, max_size=40))
def test_step_is_pure_given_the_state(kind, steps):
    """Two instances fed the same inputs agree exactly: no hidden global state."""
    vehicle = load_scenario("paper-load").vehicle
    lf = law_for(kind)
    a, b = make_law(lf.law, vehicle), make_law(lf.law, vehicle)
    for inp, dt in steps:
        oa = a.step(inp, dt)
        ob = b.step(inp, dt)
        assert oa == ob
    assert a.estimates() == b.estimates()


@pytest.mark.parametrize("kind", ADAPTIVE)
@settings(max_examples=20, deadline=None)
@given(steps=st.lists(st.tuples(law_input, dt_st), min_size=1, max_size=40))
def test_reset_returns_the_law_to_a_fresh_instance(kind, steps):
    """After reset() a used law steps exactly like a new one: the reset is the whole state."""
    vehicle = load_scenario("paper-load").vehicle
    lf = law_for(kind)
    used, fresh = make_law(lf.law, vehicle), make_law(lf.law, vehicle)
    for inp, dt in steps:
        used.step(inp, dt)
    used.reset()
    assert used.estimates() == fresh.estimates()
    for inp, dt in steps:
        assert used.step(inp, dt) == fresh.step(inp, dt)
    assert used.estimates() == fresh.estimates()


def test_make_law_kinds(scenario):
    v = scenario.vehicle
    assert isinstance(make_law(law_for("off").law, v), OffLaw)
    l1 = make_law(law_for("l1").law, v)
    mrac = make_law(law_for("mrac").law, v)
    assert type(l1) is L1Law and l1.kind == "l1"
    assert type(mrac) is MracObserverLaw and mrac.kind == "mrac"
    for law in (l1, mrac, OffLaw()):
        assert isinstance(law, Law)


def test_off_law_never_augments():
    law = OffLaw()
    for _ in range(10):
        out = law.step(LawInput((1.0, -2.0, 3.0), (0.5, 0.5, 0.1), (0.1, 0.1, 0.1)), 0.002)
        assert out.u_a_nm == (0.0, 0.0, 0.0)
        assert law.state_ok(1.0)
    assert law.estimates() == {}
    law.reset()
    assert law.estimates() == {}


def test_initial_state_is_the_nominal_model(scenario):
    """The safe state: alpha1 = alpha2 = sigma = 0, lambda = 1, alpha3 = -H0 (Eq. 14)."""
    v = _attitude_vehicle(scenario.vehicle)
    law = make_law(law_for("l1").law, v)
    est = law.estimates()
    ixx, iyy, izz = v.inertia_kg_m2
    h0 = (izz - iyy, ixx - izz, iyy - ixx)
    assert est["alpha1"] == (0.0, 0.0, 0.0)
    assert est["alpha2"] == (0.0, 0.0, 0.0)
    assert est["sigma"] == (0.0, 0.0, 0.0)
    assert est["lam"] == (1.0, 1.0, 1.0)
    assert est["alpha3"] == pytest.approx(tuple(-h for h in h0))


# --------------------------------------------------------------------------------------------
# (b) no uncertainty: adaptation only when necessary


def _small_reference(scenario, amplitude_deg, duration_s=8.0):
    ref = dataclasses.replace(scenario.config.reference, amplitude_deg=amplitude_deg)
    cfg = dataclasses.replace(scenario.config, reference=ref, duration_s=duration_s)
    return dataclasses.replace(scenario, config=cfg)


@pytest.fixture(scope="module")
def nominal_runs(scenario):
    """paper-load without its load (the plant matching its nominal model), off / l1 / mrac."""
    return {k: engine.run(scenario, law_for(k, scenario), events=False)
            for k in ("off", "l1", "mrac")}


@pytest.fixture(scope="module")
def small_nominal_runs(scenario):
    """The same at 2 deg, where the baseline command stays far from the torque limit."""
    sc = _small_reference(scenario, 2.0)
    return {k: engine.run(sc, law_for(k, sc), events=False) for k in ("off", "l1", "mrac")}


def _edges(cfg):
    r = cfg.reference
    out, t = [], r.start_s
    while t < cfg.duration_s:
        out += [t, t + r.duty * r.period_s]
        t += r.period_s
    return out


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_no_uncertainty_keeps_u_a_near_zero_on_small_reference(kind, small_nominal_runs):
    """A plant that matches its nominal model, in its linear range: |u_a| < 2 % of the torque
    limit after start-up, and the attitude is the baseline's own to 0.05 deg."""
    off, r = small_nominal_runs["off"], small_nominal_runs[kind]
    assert np.abs(off.u_b_nm[:, 1]).max() < 0.5 * 2.0       # linear range: no saturation
    lim = np.array([2.0, 2.0, 0.3])
    after = r.t_s > 0.5
    peak = float(np.max(np.abs(r.u_a_nm[after]) / lim))
    assert peak < 0.02, f"max |u_a| = {100 * peak:.2f} % of the torque limit"
    dtheta = float(np.degrees(np.abs(r.theta_rad - off.theta_rad)).max())
    assert dtheta < 0.05, f"max |theta - theta_off| = {dtheta:.4f} deg"


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_no_uncertainty_leaves_paper_load_baseline_response_unchanged(kind, scenario,
                                                                      nominal_runs):
    """paper-load with events=False: the 30 deg edges saturate u_b (the plant's motors are not
    linear there), so u_a may move briefly at an edge; elsewhere it stays under 2 % of the limit,
    and the attitude stays within 0.25 deg of the baseline-alone response (the load itself costs
    ~4 deg)."""
    off, r = nominal_runs["off"], nominal_runs[kind]
    lim = np.array(scenario.vehicle.torque_limit_nm)
    quiet = r.t_s > 0.5
    for e in _edges(scenario.config):
        quiet &= ~((r.t_s >= e) & (r.t_s < e + 1.0))
    peak = float(np.max(np.abs(r.u_a_nm[quiet]) / lim))
    assert peak < 0.02, f"max |u_a| away from the edges = {100 * peak:.2f} % of the limit"
    dtheta = float(np.degrees(np.abs(r.theta_rad - off.theta_rad)).max())
    assert dtheta < 0.25, f"max |theta - theta_off| = {dtheta:.4f} deg"
    assert not r.fault_latched


def _nominal_plant_loop(kind, rate_hz, amp_deg=10.0, t_end_s=3.0, substeps=20):
    """The law on a plant that is exactly its nominal model: I w' = A0 w + G(s) u, with G the
    actuator lag and delay of the law's own model and u held over each control period (the
    zero-order hold). Returns max |u_a| after start-up, N m."""
    sc = load_scenario("paper-load")
    v = sc.vehicle
    lf = law_for(kind, sc)
    law = make_law(lf.law, v)
    inertia, damp = v.inertia_kg_m2[1], v.damping_nm_s_rad[1]
    tau, td = law.p.actuator_lag_s, law.p.actuator_delay_s      # the law's nominal G(s)
    b = v.baseline
    dt = 1.0 / rate_hz
    h = dt / substeps
    fifo = [0.0] * int(round(td / h))
    lag = 1.0 - math.exp(-h / tau)
    x = th = w = 0.0
    ua_applied = 0.0
    worst = 0.0
    for k in range(int(t_end_s * rate_hz)):
        t = k * dt
        ref = math.radians(amp_deg) if t >= 1.0 else 0.0
        ub = b.rate_p_nm_s_rad[1] * (b.attitude_p_1_s[1] * (ref - th) - w)
        ub = max(-2.0, min(2.0, ub))
        out = law.step(LawInput((0.0, w, 0.0), (0.0, ub, 0.0), (0.0, ua_applied, 0.0)), dt)
        ua = out.u_a_nm[1]
        if t > 0.5:
            worst = max(worst, abs(ua))
        u = ub + ua
        ua_applied = ua
        for _ in range(substeps):
            fifo.append(u)
            x += lag * (fifo.pop(0) - x)
            # exact step of I w' = A0 w + x with x held over h, then theta by the trapezoid
            a = damp / inertia
            w_new = w * math.exp(a * h) + (math.exp(a * h) - 1.0) / a * x / inertia
            th += 0.5 * h * (w + w_new)
            w = w_new
    return worst


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_law_adds_nothing_on_a_plant_that_matches_its_nominal_model(kind):
    """On an exact nominal plant the predictor must track without help, so u_a stays under
    1 % of the torque limit through a 10 deg step. A first-order (O(dt)) error in the
    predictor's discretisation shows here as a spurious sigma and u_a."""
    peak = _nominal_plant_loop(kind, 500.0)
    assert peak < 0.01 * 2.0, f"max |u_a| = {peak:.4f} N m on an exact nominal plant"


# --------------------------------------------------------------------------------------------
# (c) sigma converges to the load torque


@pytest.fixture(scope="module")
def load_runs(scenario):
    return {k: engine.run(scenario, law_for(k, scenario)) for k in ADAPTIVE}


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_sigma_converges_to_load_torque_and_u_a_cancels_it(kind, scenario, load_runs):
    ev = scenario.config.events[0]
    assert ev.kind == "load" and ev.arm == 3
    tau_load = ev.mass_kg * G * scenario.vehicle.arm_length_m       # ~1.37 N m, nose up
    assert tau_load == pytest.approx(1.37, abs=0.01)
    r = load_runs[kind]
    # theta_ref = 0 on [6, 11) s: 2 s after the load at 7 s the estimate has settled
    m = (r.t_s >= 9.0) & (r.t_s < 11.0)
    sigma = r.column(SIGMA[kind])[m]
    u_a = r.u_a_nm[m, 1]
    assert np.mean(sigma) == pytest.approx(tau_load, rel=0.05)
    assert np.ptp(sigma) < 0.02 * tau_load
    assert np.mean(u_a) == pytest.approx(-tau_load, rel=0.02)
    # before the load nothing to estimate
    before = (r.t_s >= 3.0) & (r.t_s < 6.0)
    assert np.abs(r.column(SIGMA[kind])[before]).max() < 0.05
    assert np.abs(r.u_a_nm[before, 1]).max() < 0.05


# --------------------------------------------------------------------------------------------
# (d) discretised from the real dt


@pytest.fixture(scope="module")
def rate_indicators(scenario):
    cfg = dataclasses.replace(scenario.config, duration_s=10.5)   # t0 = 7 s + the 3 s window
    sc = dataclasses.replace(scenario, config=cfg)
    out = {}
    for rate in (250.0, 500.0, 1000.0):
        v = dataclasses.replace(scenario.vehicle, control_rate_hz=rate, physics_rate_hz=4000.0)
        des = engine.run(sc, law_for("off", sc), events=False, vehicle=v, record=False)
        for kind in ADAPTIVE:
            r = engine.run(sc, law_for(kind, sc), vehicle=v, record=False)
            assert r.dt_s == pytest.approx(1.0 / rate)
            out[kind, rate] = metrics.indicators(r.t_s, r.theta_rad, des.theta_rad,
                                                 cfg.disturbance_t_s, cfg.window_s)
    return out


@pytest.mark.parametrize("kind", ADAPTIVE)
@pytest.mark.parametrize("rate", [250.0, 1000.0])
def test_indicators_do_not_depend_on_control_rate(kind, rate, rate_indicators):
    ref = rate_indicators[kind, 500.0]
    row = rate_indicators[kind, rate]
    assert row.reaction_s == pytest.approx(ref.reaction_s, abs=0.02)
    assert row.max_error_deg == pytest.approx(ref.max_error_deg, rel=0.15)
    assert row.avg_error_deg == pytest.approx(ref.avg_error_deg, rel=0.25, abs=0.02)


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_predictor_discretisation_converges_with_rate(kind):
    """The nominal-plant mismatch must shrink as dt shrinks (no hard-coded rate)."""
    e250 = _nominal_plant_loop(kind, 250.0, amp_deg=2.0, t_end_s=2.0)
    e1000 = _nominal_plant_loop(kind, 1000.0, amp_deg=2.0, t_end_s=2.0)
    assert e1000 < 0.5 * e250


# --------------------------------------------------------------------------------------------
# (e) the f(omega) term


def _tumble(law, inertia, damping, omega0, t_end_s=1.0, dt=0.002, sub=10):
    """A torque-free rigid body (Euler's equations, Eq. 4, with damping A0 w) tumbling with
    all three rates nonzero; the law watches it with u_b = u_a = 0. Returns (max |e|, last
    omega, last output); the law's state is left where the run ended."""
    ix, iy, iz = inertia
    ax, ay, az = damping

    def deriv(w):
        p, q, r = w
        return ((ax * p + (iy - iz) * q * r) / ix,
                (ay * q + (iz - ix) * p * r) / iy,
                (az * r + (ix - iy) * p * q) / iz)

    w = tuple(omega0)
    h = dt / sub
    worst = 0.0
    for k in range(int(t_end_s / dt)):
        out = law.step(LawInput(w, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), dt)
        if k > 0:
            worst = max(worst, max(abs(x) for x in law.estimates()["e"]))
        for _ in range(sub):           # RK4
            k1 = deriv(w)
            k2 = deriv(tuple(a + 0.5 * h * b for a, b in zip(w, k1)))
            k3 = deriv(tuple(a + 0.5 * h * b for a, b in zip(w, k2)))
            k4 = deriv(tuple(a + h * b for a, b in zip(w, k3)))
            w = tuple(a + h / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4)
                      for a, b1, b2, b3, b4 in zip(w, k1, k2, k3, k4))
    return worst, w, out


def _without_f_term(law):
    """The same law with the f term removed: alpha3 pinned to 0 (init 0, bound +-1e-12)."""
    p = law.p
    tiny = (1e-12, 1e-12, 1e-12)
    return L1Law(dataclasses.replace(
        p, init=(p.init[0], p.init[1], (0.0, 0.0, 0.0), p.init[3], p.init[4]),
        lo=(p.lo[0], p.lo[1], tuple(-t for t in tiny), p.lo[3], p.lo[4]),
        hi=(p.hi[0], p.hi[1], tiny, p.hi[3], p.hi[4])))


@pytest.mark.parametrize("kind", ["l1"])
def test_predictor_carries_gyroscopic_term_through_alpha3(kind, scenario):
    """A torque-free tumbling body: the predictor's alpha3 f with alpha3 = -H0 is the whole
    gyroscopic torque, so there is nothing for sigma to estimate. Drop the f term and sigma has
    to soak up -H0 f (about 0.14 N m on pitch here)."""
    v = _attitude_vehicle(scenario.vehicle)
    ixx, iyy, izz = v.inertia_kg_m2
    law = make_law(law_for(kind).law, v)
    omega0 = (2.0, -1.5, 1.0)
    _, w, _ = _tumble(law, v.inertia_kg_m2, v.damping_nm_s_rad, omega0)
    sigma = law.estimates()["sigma"]
    no_f = _without_f_term(law)
    _tumble(no_f, v.inertia_kg_m2, v.damping_nm_s_rad, omega0)
    sigma_no_f = no_f.estimates()["sigma"]
    gyro_pitch_nm = -(ixx - izz) * w[0] * w[2]          # -H0_y f_y at the end, N m
    assert abs(gyro_pitch_nm) > 0.1
    assert sigma_no_f[1] == pytest.approx(gyro_pitch_nm, rel=0.25)
    assert max(abs(x) for x in sigma) < 0.2 * abs(sigma_no_f[1])


def test_control_law_cancels_alpha3_f(scenario):
    """L1's direct control law (L1Params.direct) cancels eta = alpha1 w + alpha2 g_b + sigma +
    alpha3 f with no filter (Eq. 18): with alpha3 at -H0 and nothing else estimated, u_a ~ H0
    f(omega)."""
    v = _attitude_vehicle(scenario.vehicle)
    law = L1Law(l1_params(law_for("l1").law, v, direct=True))
    _, w, _ = _tumble(law, v.inertia_kg_m2, v.damping_nm_s_rad, (2.0, -1.5, 1.0),
                      t_end_s=0.2)
    ixx, iyy, izz = v.inertia_kg_m2
    h0 = (izz - iyy, ixx - izz, iyy - ixx)
    out = law.step(LawInput(w, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), 0.002)
    est = law.estimates()
    f = (w[1] * w[2], w[0] * w[2], w[0] * w[1])
    rest = tuple(-(est["alpha1"][i] * w[i] + est["sigma"][i]) / est["lam"][i] for i in range(3))
    f_part = tuple(u - r for u, r in zip(out.u_a_nm, rest))
    # the f part of u_a is exactly -alpha3 f / lambda ...
    assert f_part == pytest.approx(tuple(-est["alpha3"][i] * f[i] / est["lam"][i]
                                         for i in range(3)), abs=1e-12)
    # ... which with alpha3 = -H0 is the gyroscopic torque H0 f, and it dominates u_a
    assert f_part == pytest.approx(tuple(h * fi for h, fi in zip(h0, f)), rel=1e-6, abs=1e-9)
    assert out.u_a_nm == pytest.approx(tuple(h * fi for h, fi in zip(h0, f)), abs=0.03)


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_alpha3_adaptation_does_not_drift_when_model_is_exact(kind, scenario):
    """The tumbling plant has no actuator and is never given u_a. L1 is told g_a = 0 and its
    predictor carries alpha3 f itself; the direct MRAC cancels f only through u_a, so its
    observer learns of the cancellation through the hedge G(s) (0 - u_a): with the law's G(s)
    that of the plant (none here), theta_f stays at -H0 too."""
    v = _attitude_vehicle(scenario.vehicle)
    lf = _law_file(kind, alpha3_gamma=50.0)
    law = make_law(lf.law, v)
    if kind == "mrac":
        # no actuator in the model, with the gains the shipped file gives on this vehicle
        law = MracObserverLaw(dataclasses.replace(law.p, actuator_lag_s=0.0,
                                                  actuator_delay_s=0.0))
    a3_nom = law.estimates()[ALPHA3[kind]]
    _tumble(law, v.inertia_kg_m2, v.damping_nm_s_rad, (2.0, -1.5, 1.0))
    a3 = law.estimates()[ALPHA3[kind]]
    assert a3 == pytest.approx(a3_nom, abs=2e-3)


# --------------------------------------------------------------------------------------------
# (f) pitch-only is a special case


pitch_input = st.builds(
    lambda q, ub, ua: LawInput((0.0, q, 0.0), (0.0, ub, 0.0), (0.0, ua, 0.0)),
    st.floats(-20.0, 20.0), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))


@pytest.mark.parametrize("kind", ADAPTIVE)
@settings(max_examples=30, deadline=None)
@given(steps=st.lists(st.tuples(pitch_input, dt_st), min_size=1, max_size=60))
def test_pitch_only_inputs_leave_roll_and_yaw_exactly_zero(kind, steps):
    v = load_scenario("paper-load").vehicle
    law = make_law(_law_file(kind, alpha3_gamma=50.0).law, v)
    init = law.estimates()
    for inp, dt in steps:
        out = law.step(inp, dt)
        assert out.u_a_nm[0] == 0.0 and out.u_a_nm[2] == 0.0
    est = law.estimates()
    for name in GAINS if kind == "mrac" else ESTIMATES:
        assert est[name][0] == init[name][0]
        assert est[name][2] == init[name][2]
    assert est["omega_hat"][0] == 0.0 and est["omega_hat"][2] == 0.0


def test_pitch_axis_does_not_depend_on_the_other_axes_when_f_is_zero(scenario):
    """With roll moving but yaw zero, f_pitch = p r = 0: the pitch channel is unchanged."""
    v = scenario.vehicle
    la, lb = make_law(law_for("l1").law, v), make_law(law_for("l1").law, v)
    rng = np.random.default_rng(3)
    for _ in range(200):
        q, ub, p = rng.normal(0, 1), rng.normal(0, 0.5), rng.normal(0, 1)
        oa = la.step(LawInput((0.0, q, 0.0), (0.0, ub, 0.0)), 0.002)
        ob = lb.step(LawInput((p, q, 0.0), (0.3 * p, ub, 0.0)), 0.002)
        assert ob.u_a_nm[1] == oa.u_a_nm[1]


def test_l1_params_derive_from_vehicle_when_law_leaves_them_empty(scenario):
    v = _attitude_vehicle(scenario.vehicle)
    lf = law_for("l1")
    assert lf.law.inertia_kg_m2 == () and lf.law.damping_nm_s_rad == ()
    p = l1_params(lf.law, v)
    assert p.k0 == pytest.approx(tuple(1.0 / i for i in v.inertia_kg_m2))
    assert p.a0 == pytest.approx(v.damping_nm_s_rad)
    assert p.u_limit_nm == tuple(v.torque_limit_nm)
    assert not p.direct
    assert l1_params(lf.law, v, direct=True).direct
    assert not make_law(law_for("l1").law, v).p.direct


# --------------------------------------------------------------------------------------------
# (g) the registry


def test_registry_holds_the_built_in_laws_in_order():
    assert law_names()[:3] == ("l1", "mrac", "off")


def test_register_rejects_a_taken_or_malformed_name():
    from mavaug.laws import register, unregister
    with pytest.raises(ValueError, match="already registered"):
        register("l1", L1Law.from_config)
    for bad in ("", "Toy", "1law", "two words"):
        with pytest.raises(ValueError, match="lowercase word"):
            register(bad, OffLaw.from_config)
    with pytest.raises(TypeError):
        register("not-callable", 3)
    register("unit-off", OffLaw.from_config)
    try:
        assert law_names()[-1] == "unit-off"
    finally:
        unregister("unit-off")
    assert "unit-off" not in law_names()


def test_make_law_of_an_unregistered_kind_names_the_registered_ones(scenario):
    law = dataclasses.replace(law_for("l1").law, kind="nope")
    with pytest.raises(ValueError, match="unknown law 'nope'; registered: 'l1', 'mrac', 'off'"):
        make_law(law, scenario.vehicle)
