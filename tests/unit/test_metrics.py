"""The paper's indicators (mavaug/metrics.py) on synthetic signals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavaug.metrics import RAD2DEG, Row, energy, indicators, mse_deg2, sup_abs

pytestmark = pytest.mark.unit

DT = 0.002
D2R = math.pi / 180.0


def _t(duration_s=20.0, dt=DT):
    return np.arange(int(round(duration_s / dt))) * dt


def test_indicators_on_a_plateau_with_one_peak():
    t = _t()
    t0, w = 7.0, 3.0
    desired = np.radians(10.0) * np.sin(t)          # any desired response: only the error counts
    err_deg = np.zeros_like(t)
    win = (t >= t0) & (t <= t0 + w)
    err_deg[win] = 1.0                              # 1 deg over the window ...
    k_peak = int(np.argmin(np.abs(t - (t0 + 1.2))))
    err_deg[k_peak] = 4.0                           # ... and a 4 deg peak at t0 + 1.2 s
    theta = desired - err_deg * D2R                 # sign does not matter: |theta - desired|
    row = indicators(t, theta, desired, t0, w)
    assert isinstance(row, Row)
    assert row.reaction_s == pytest.approx(1.2, abs=1e-9)
    assert row.max_error_deg == pytest.approx(4.0, rel=1e-9)
    n = int(win.sum())
    assert row.avg_error_deg == pytest.approx((n - 1 + 4.0) / n, rel=1e-9)


def test_indicators_ignore_errors_outside_the_window():
    t = _t()
    theta = np.zeros_like(t)
    theta[t < 7.0] = np.radians(50.0)               # before t0
    theta[t > 10.0 + 1e-9] = np.radians(-80.0)      # after the window
    k = int(np.argmin(np.abs(t - 8.0)))
    theta[k] = np.radians(2.0)
    row = indicators(t, theta, np.zeros_like(t), 7.0, 3.0)
    assert row.max_error_deg == pytest.approx(2.0)
    assert row.reaction_s == pytest.approx(1.0, abs=1e-9)


def test_indicators_of_a_decaying_exponential():
    """e(t) = A exp(-(t - t0)/tau) after t0: peak A at t0, mean A tau (1 - e^{-w/tau}) / w."""
    t = _t(dt=1e-4)
    t0, w, a, tau = 2.0, 3.0, 5.0, 0.5
    err = np.where(t >= t0, a * np.exp(-(t - t0) / tau), 0.0)
    row = indicators(t, np.radians(err), np.zeros_like(t), t0, w)
    assert row.reaction_s == pytest.approx(0.0, abs=1e-9)
    assert row.max_error_deg == pytest.approx(a, rel=1e-6)
    assert row.avg_error_deg == pytest.approx(a * tau * (1 - math.exp(-w / tau)) / w, rel=1e-3)


def test_indicators_need_samples_in_the_window():
    t = _t(5.0)
    with pytest.raises(ValueError):
        indicators(t, np.zeros_like(t), np.zeros_like(t), 7.0, 3.0)


def test_row_as_dict_has_the_json_keys():
    assert Row(0.3, 0.9, 0.25).as_dict() == {"reaction_s": 0.3, "max_error_deg": 0.9,
                                             "avg_error_deg": 0.25}


def test_mse_of_a_sine_is_half_its_amplitude_squared_in_deg2():
    t = _t(10.0)
    ref = np.radians(28.0) * (t > 3.0)
    amp_deg = 3.0
    theta = ref + np.radians(amp_deg) * np.sin(2 * np.pi * 1.0 * t)   # 10 whole periods
    assert mse_deg2(theta, ref) == pytest.approx(amp_deg ** 2 / 2, rel=1e-6)


def test_mse_of_a_constant_offset():
    theta = np.full(100, np.radians(2.0))
    assert mse_deg2(theta, np.zeros(100)) == pytest.approx(4.0)
    assert mse_deg2(theta, theta) == 0.0


def test_energy_of_a_constant_torque():
    t = _t(2.0)                                      # 1000 samples, 2 ms apart: 2 s
    m = np.full_like(t, 3.0)
    assert energy(t, m) == pytest.approx(3.0 * math.sqrt(2.0), rel=1e-9)


def test_energy_of_a_sine_torque():
    t = _t(4.0)
    m = 2.0 * np.sin(2 * np.pi * 0.5 * t)            # two whole periods
    assert energy(t, m) == pytest.approx(math.sqrt(2.0 ** 2 * 4.0 / 2), rel=1e-6)


def test_energy_weights_by_sample_spacing():
    """Non-uniform ticks: each sample counts for its own interval."""
    t = np.array([0.0, 0.1, 0.3, 0.6])               # intervals 0.1, 0.2, 0.3, last repeats 0.3
    m = np.array([1.0, 2.0, 3.0, 4.0])
    expect = math.sqrt(1 * 0.1 + 4 * 0.2 + 9 * 0.3 + 16 * 0.3)
    assert energy(t, m) == pytest.approx(expect, rel=1e-12)


def test_energy_of_zero_is_zero():
    t = _t(1.0)
    assert energy(t, np.zeros_like(t)) == 0.0


def test_sup_abs_after_start_up():
    t = _t(5.0)
    x = np.zeros((len(t), 3))
    x[t < 0.5, 1] = 10.0                             # start-up transient: excluded
    x[int(2.0 / DT), 2] = -0.07
    x[int(3.0 / DT), 0] = 0.05
    assert sup_abs(t, x, 0.5) == pytest.approx(0.07)
    assert sup_abs(t, x, 0.0) == pytest.approx(10.0)
    assert sup_abs(t, x[:, 0], 0.5) == pytest.approx(0.05)
    assert sup_abs(t, x, 99.0) == 0.0


def test_rad2deg():
    assert RAD2DEG * math.pi == pytest.approx(180.0)
