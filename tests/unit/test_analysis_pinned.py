"""Behaviour of the analysis helpers that the mutation run (docs/TESTING.md) found unpinned,
each on a synthetic input whose answer is known exactly.

- envelope(): each window is detrended by its own least-squares line, so a pure ramp leaves a
  peak of 0 (to rounding) in every window; a window with fewer than 3 samples is skipped, one with
  exactly 3 is kept; a window is (a, b], its left edge out and its right edge in.
- l1_norm() of a static gain num/den is |num/den|.
- proj() on a bound so narrow that its half-width squared underflows stops an outward update.
"""

from __future__ import annotations

import numpy as np
import pytest

from mavaug.analysis.certificate import l1_norm
from mavaug.analysis.delay_margin import InstabilityTest, envelope

pytestmark = pytest.mark.unit

TEST = InstabilityTest(window_s=2.0, n_windows=4)  # windows of 0.5 s over [t_end - 2, t_end]


def test_a_ramp_has_no_envelope_in_any_window():
    t = np.arange(0.0, 10.0 + 1e-9, 0.002)
    cen, pk = envelope(t, 0.3 * t - 1.0, 10.0, TEST)
    assert cen.tolist() == pytest.approx([8.25, 8.75, 9.25, 9.75])
    assert np.max(pk) < 1e-12
    # a ramp plus a bump in one window: only that window's peak is the bump's height
    bump = np.where((t > 9.1) & (t < 9.2), 0.05, 0.0)
    _, pk = envelope(t, 0.3 * t + bump, 10.0, TEST)
    assert pk[0] < 1e-12 and pk[1] < 1e-12 and pk[3] < 1e-12
    assert 0.03 < pk[2] < 0.05


def test_windows_need_three_samples_and_are_open_on_the_left():
    # samples on the window edges 8.0, 8.5, 9.0, 9.5, 10.0 and in between
    t = np.array([8.0, 8.1, 8.2, 8.5,  8.6, 8.7, 9.0,  9.1, 9.2,  9.6, 9.7, 9.8, 9.9])
    y = np.array([5.0, 0.0, 1.0, 0.0,  0.0, 2.0, 0.0,  0.0, 0.0,  0.0, 0.0, 3.0, 0.0])
    cen, pk = envelope(t, y, 10.0, TEST)
    # (8, 8.5]: 8.1 8.2 8.5 -> kept (3 samples; 8.0 with its 5.0 is out: the left edge is open)
    # (8.5, 9]: 8.6 8.7 9.0 -> kept; (9, 9.5]: 9.1 9.2 -> 2 samples, skipped; (9.5, 10]: 4 kept
    assert cen.tolist() == pytest.approx([8.25, 8.75, 9.75])
    for k, (x, v) in enumerate([((8.1, 8.2, 8.5), (0.0, 1.0, 0.0)),
                                ((8.6, 8.7, 9.0), (0.0, 2.0, 0.0)),
                                ((9.6, 9.7, 9.8, 9.9), (0.0, 0.0, 3.0, 0.0))]):
        x, v = np.array(x), np.array(v)
        c = np.polyfit(x - x[0], v, 1)
        assert pk[k] == pytest.approx(np.max(np.abs(v - np.polyval(c, x - x[0]))), rel=1e-12)
    assert pk[0] < 1.0   # the 5.0 at t = 8.0 (on the left edge) is not in the first window


def test_l1_norm_of_a_static_gain():
    assert l1_norm([3.0], [2.0]) == pytest.approx(1.5, rel=1e-15)
    assert l1_norm([-3.0], [4.0]) == pytest.approx(0.75, rel=1e-15)
    assert l1_norm([0.0, 3.0], [0.0, 0.0, 2.0]) == pytest.approx(1.5, rel=1e-15)  # leading 0s



def test_projection_of_a_bound_so_narrow_that_its_square_underflows():
    """proj() on [0, 1e-170]: h^2 = (5e-171)^2 underflows to 0, so the bound is treated as
    reached: an outward update is stopped (0.0, not a division by zero), an inward one passes."""
    from mavaug.laws.projection import proj

    assert proj(0.75e-170, 1.0, 0.0, 1e-170, 0.1) == 0.0
    assert proj(0.75e-170, -1.0, 0.0, 1e-170, 0.1) == -1.0
    assert proj(0.25e-170, -1.0, 0.0, 1e-170, 0.1) == 0.0
