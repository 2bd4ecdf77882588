"""The identification's core on data from its own model: the exact simulation, the frequency
response, the fit with its intervals, and each refusal rule (mavaug/identify/)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from mavaug.identify import RateModel, fit_axis, simulate
from mavaug.identify.fit import (_block_covariance, active_span, blocks_of, power_band,
                                 white_noise_rms)
from mavaug.identify.synthetic import chirp_excitation

pytestmark = pytest.mark.unit


def euler_reference(model: RateModel, u, dt_s: float, sub: int = 400) -> np.ndarray:
    """omega at the samples by fine Euler steps of the continuous model, u held per sample."""
    w = g = 0.0
    out = np.empty(len(u))
    h = dt_s / sub
    for k in range(len(u)):
        out[k] = w
        for s in range(sub):
            j = int(math.floor((k * dt_s + s * h - model.delay_s) / dt_s + 1e-9))
            v = u[j] if j >= 0 else 0.0
            g = v if model.tau_s == 0.0 else g + h * (v - g) / model.tau_s
            w += h * (model.a * w + model.b * g)
    return out


@pytest.mark.parametrize("tau_s, delay_s", [(0.015, 0.0033), (0.0, 0.005), (0.03, 0.0)])
def test_simulation_is_the_continuous_model_with_the_input_held(tau_s, delay_s):
    """The discrete transfer function (held input, the delay split inside a period) matches a
    400-substep Euler integration of the continuous model to its own error (~1e-3 relative)."""
    rng = np.random.default_rng(3)
    dt = 0.002
    u = 0.1 * rng.standard_normal(400)
    m = RateModel(b=20.0, a=-0.5, tau_s=tau_s, delay_s=delay_s)
    y = simulate(m, u, dt)
    ref = euler_reference(m, u, dt)
    assert np.max(np.abs(y - ref)) < 2e-3 * np.max(np.abs(ref))
    # and the delay is causal: nothing moves before the first held input reaches the body
    assert np.all(y[: int(delay_s / dt) + 1] == 0.0)


def test_frequency_response_matches_the_simulated_sinusoid():
    """|H| and arg H at 4 Hz are those of the simulated steady state (a sine well above |a|,
    read after the lag's transient, cross-correlated over whole periods; the held input adds
    its half-period delay, 0.5 dt, on top of T)."""
    m = RateModel(b=20.0, a=-1.0, tau_s=0.02, delay_s=0.004)
    dt, f = 0.001, 4.0
    t = np.arange(int(20.0 / dt)) * dt
    y = simulate(m, np.sin(2 * np.pi * f * t), dt)
    keep = t >= 10.0
    z = 2.0 * np.mean(y[keep] * np.exp(-2j * np.pi * f * t[keep]))   # the phasor of y
    h = m.frequency_response([f])[0] * np.exp(-2j * np.pi * f * 0.5 * dt) * -1j
    assert abs(z) == pytest.approx(abs(h), rel=2e-3)
    assert np.angle(z / h) == pytest.approx(0.0, abs=2e-3)


def open_loop_log(b=20.0, a=-0.3, tau_s=0.015, delay_s=0.003, rate_hz=500.0, seconds=30.0,
                  amp=0.15, noise=0.005, seed=1):
    """u a chirp, omega the model's response plus white gyro noise."""
    dt = 1.0 / rate_hz
    t = np.arange(int(seconds * rate_hz)) * dt
    u = amp * chirp_excitation(t, 0.5, 15.0)
    y = simulate(RateModel(b, a, tau_s, delay_s), u, dt)
    rng = np.random.default_rng(seed)
    return t, u, y + noise * rng.standard_normal(len(t))


def test_fit_recovers_its_own_model_within_the_intervals():
    """Output error on the model's own data, four noise draws: of the 16 (draw, parameter) pairs
    at least 14 have the truth inside the 95 % interval (15.2 expected) and all inside 1.5 times
    it (the intervals are calibrated, not overconfident); b to 0.5 %, the lag to 5 %; the
    held-out blocks explained; a model, no reason to refuse it. Without noise, exact."""
    inside, fits = [], []
    for seed in (1, 2, 3, 4):
        t, u, w = open_loop_log(seed=seed)
        fit = fit_axis("pitch", u, w, 500.0, t)
        assert fit.ok, fit.reasons
        fits.append(fit)
        for name, true in (("b", 20.0), ("a", -0.3), ("tau_s", 0.015), ("delay_s", 0.003)):
            iv = getattr(fit, name)
            inside.append(iv.lo <= true <= iv.hi)
            assert abs(iv.value - true) <= 0.75 * (iv.hi - iv.lo), (seed, name, iv)
    assert sum(inside) >= 14, inside
    fit = fits[0]
    # without noise the truth to 0.05 %: what is left is the drift basis (a cubic per 5 s
    # segment) standing in for the response to u's removed trend, e^(a t) with a = -0.3 1/s
    exact = fit_axis("pitch", *open_loop_log(noise=0.0)[1:], 500.0)
    assert exact.b.value == pytest.approx(20.0, rel=5e-4)
    assert exact.tau_s.value == pytest.approx(0.015, rel=1e-3)
    assert exact.delay_s.value == pytest.approx(0.003, rel=1e-2)
    assert fit.b.value == pytest.approx(20.0, rel=0.005)
    assert fit.tau_s.value == pytest.approx(0.015, rel=0.05)
    assert fit.vaf_heldout > 0.95
    assert fit.excitation.source == "u" and fit.excitation.coherence > 0.9
    assert fit.excitation.u_rms == pytest.approx(0.15 / math.sqrt(2), rel=0.2)


def test_a_drift_and_a_trim_do_not_bias_the_fit():
    """A constant torque (0.02 of the limit: a trim) and a slow 0.05 Hz disturbance on the rate
    are taken out over each 5 s segment; b stays within 1 %."""
    t, u, w = open_loop_log(seed=2)
    dt = t[1] - t[0]
    w = w + simulate(RateModel(20.0, -0.3, 0.015, 0.003), np.full_like(u, 0.02), dt)
    w = w + 0.3 * np.sin(2 * np.pi * 0.05 * t)
    fit = fit_axis("roll", u, w, 500.0, t)
    assert fit.b.value == pytest.approx(20.0, rel=0.01)
    assert fit.ok, fit.reasons


def test_a_one_hertz_log_is_refused_for_its_rate():
    """The 1-Hz case: refused, with the rate named as the reason."""
    t, u, w = open_loop_log(rate_hz=1.0, seconds=600.0)
    fit = fit_axis("roll", u, w, 1.0, t)
    assert not fit.ok
    assert any("sample rate 1 Hz is below 100 Hz" in r and "lag" in r for r in fit.reasons), \
        fit.reasons


def test_no_excitation_is_refused_for_it():
    """Hover: u is 0.02 % of the limit, omega is gyro noise. Refused for the torque demand's RMS,
    the rate at the noise floor and the coherence."""
    t, u, w = open_loop_log(amp=0.0003)
    fit = fit_axis("yaw", u, w, 500.0, t)
    text = " | ".join(fit.reasons)
    assert not fit.ok
    assert "torque demand too small" in text
    assert "noise floor" in text
    assert "coherence" in text


def test_a_wide_interval_on_b_and_a_poor_held_out_fit_are_refused():
    """Excited, but the noise is 20 times the response: b is known to no better than +-25 %, the
    held-out variance explained is below 50 %: both reasons."""
    t, u, w = open_loop_log(amp=0.02, noise=0.5, seconds=10.0)
    fit = fit_axis("roll", u, w, 500.0, t)
    text = " | ".join(fit.reasons)
    assert "b's 95 % interval" in text
    assert "held-out variance explained" in text


def test_the_wrong_sign_is_refused():
    """u logged with the opposite sign (a swapped axis): b < 0 is not a model."""
    t, u, w = open_loop_log(seconds=10.0)
    fit = fit_axis("roll", -u, w, 500.0, t)
    assert fit.b.value < 0
    assert any("not positive" in r for r in fit.reasons)


def test_a_slow_log_cannot_resolve_a_fast_lag():
    """At 120 Hz (above the 100 Hz floor) a 60 ms lag has its corner at 2.7 Hz: fine; the rule
    on Nyquist against 3 x the corner refuses a 3 ms lag (corner 53 Hz > 60 Hz / 3)."""
    t, u, w = open_loop_log(rate_hz=120.0, tau_s=0.06, delay_s=0.0, noise=0.002)
    slow = fit_axis("roll", u, w, 120.0, t)
    assert slow.ok, slow.reasons
    t, u, w = open_loop_log(rate_hz=120.0, tau_s=0.003, delay_s=0.0, noise=0.002)
    fast = fit_axis("roll", u, w, 120.0, t)
    assert any("cannot resolve the lag" in r for r in fast.reasons), fast.reasons


def test_the_excited_stretch_is_found_from_the_reference():
    """A chirp from 20 s to 40 s in a 60 s log: the stretch is that span (+- 1 s), not the log."""
    rate = 250.0
    t = np.arange(int(60 * rate)) / rate
    ref = np.zeros_like(t)
    on = (t >= 20.0) & (t < 40.0)
    ref[on] = 0.15 * chirp_excitation(t[on], 0.5, 10.0)
    i0, i1 = active_span(ref, rate)
    assert t[i0] == pytest.approx(20.0, abs=1.0) and t[i1 - 1] == pytest.approx(40.0, abs=1.0)
    # no such span: the whole log
    assert active_span(np.sin(t), rate) == (0, len(t))


def test_held_out_blocks_are_three_of_ten():
    train, held = blocks_of(1000)
    assert held == [(200, 300), (500, 600), (800, 900)]
    assert train == [(0, 200), (300, 500), (600, 800), (900, 1000)]


def test_an_undetermined_parameter_gets_an_infinite_interval():
    """A Jacobian column of zeros (a parameter the residuals do not depend on) is no zero-width
    interval: its variance is infinite, the others' stay finite."""
    rng = np.random.default_rng(0)
    jac = np.column_stack([rng.standard_normal(500), np.zeros(500)])
    res = rng.standard_normal(500)
    cov, k = _block_covariance(jac, res, 50)
    assert k == 10
    assert math.isfinite(cov[0, 0]) and cov[0, 0] > 0
    assert math.isinf(cov[1, 1])


def test_white_noise_floor_estimate():
    rng = np.random.default_rng(4)
    t = np.arange(20000) / 500.0
    x = np.sin(2 * np.pi * 1.0 * t) + 0.01 * rng.standard_normal(len(t))
    assert white_noise_rms(x) == pytest.approx(0.01, rel=0.05)
    assert power_band(signal.chirp(t, 1.0, t[-1], 10.0), 500.0, 0.1, 100.0)[1] \
        == pytest.approx(10.0, rel=0.1)
