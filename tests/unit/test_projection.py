"""The projection operator and its discrete step (mavaug/laws/projection.py, docs/DESIGN.md §5).

Invariants driven by Hypothesis: the projected Euler step keeps every estimate inside [lo, hi]
for any finite input, including huge Gamma * dt; a non-finite update keeps the estimate; Proj is
the identity inside the inner set and whenever the update points inwards; on the bound an
outward update is cancelled.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from mavaug.laws.projection import proj, proj_step

pytestmark = pytest.mark.unit

finite = st.floats(allow_nan=False, allow_infinity=False)
# moderate magnitudes, where the inner-set geometry is exactly representable enough to test
moderate = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
eps_st = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False, allow_infinity=False)
# update directions up to 1e300 (Gamma * regressor * e * PB can be huge)
y_st = st.floats(min_value=-1e300, max_value=1e300, allow_nan=False, allow_infinity=False)
dt_st = st.floats(min_value=0.0, max_value=1e3, allow_nan=False, allow_infinity=False)
non_finite = st.sampled_from([math.nan, math.inf, -math.inf])


@st.composite
def bounds(draw, values=finite):
    a = draw(values)
    b = draw(values)
    assume(a != b)
    return (a, b) if a < b else (b, a)


@st.composite
def wide_bounds(draw):
    """Any finite bound not narrower than 1e-100 (h^2 representable)."""
    lo, hi = draw(bounds())
    assume(hi - lo > 1e-100)
    return lo, hi


@st.composite
def moderate_bounds(draw):
    lo, hi = draw(bounds(moderate))
    assume(hi - lo > 1e-3)
    return lo, hi


def _centre_half(lo, hi):
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


# --------------------------------------------------------------------------------------------
# the bound holds exactly


@settings(max_examples=400, deadline=None)
@given(theta=finite, y=y_st, dt=dt_st, b=wide_bounds(), eps=eps_st)
@example(theta=0.0, y=1e300, dt=1e3, b=(-0.4, 0.4), eps=0.9)
@example(theta=0.0, y=-1e300, dt=1e3, b=(-0.4, 0.4), eps=0.9)
@example(theta=0.39, y=1e300, dt=1e3, b=(-0.4, 0.4), eps=0.9)
@example(theta=5.0, y=1e5, dt=0.02, b=(0.8, 1.2), eps=0.9)        # start outside the bound
@example(theta=-1e308, y=-1e308, dt=1e3, b=(-1e308, 1e308), eps=1e-6)
def test_projection_keeps_estimate_inside_bound(theta, y, dt, b, eps):
    lo, hi = b
    new = proj_step(theta, y, dt, lo, hi, eps)
    assert math.isfinite(new)
    assert lo <= new <= hi


@settings(max_examples=300, deadline=None)
@given(theta=finite, y=y_st, dt=dt_st, b=bounds(), eps=eps_st)
@example(theta=0.0, y=0.0, dt=0.0, b=(0.0, 6.862263781796747e-299), eps=1.0)
def test_projection_survives_very_narrow_bounds(theta, y, dt, b, eps):
    """A bound so narrow that eps * h^2 underflows to 0 must not raise (ZeroDivisionError)."""
    lo, hi = b
    new = proj_step(theta, y, dt, lo, hi, eps)
    assert lo <= new <= hi
    p = proj(min(max(theta, lo), hi), y, lo, hi, eps)
    assert abs(p) <= abs(y)


@settings(max_examples=200, deadline=None)
@given(theta0=moderate, ys=st.lists(y_st, min_size=1, max_size=50),
       dt=dt_st, b=moderate_bounds(), eps=eps_st)
def test_projection_bound_holds_over_many_steps(theta0, ys, dt, b, eps):
    lo, hi = b
    theta = theta0
    for y in ys:
        theta = proj_step(theta, y, dt, lo, hi, eps)
        assert lo <= theta <= hi


@settings(max_examples=200, deadline=None)
@given(theta=moderate, y=non_finite, dt=st.floats(1e-4, 0.02), b=moderate_bounds(), eps=eps_st)
def test_non_finite_update_keeps_the_estimate(theta, y, dt, b, eps):
    lo, hi = b
    inside = min(max(theta, lo), hi)
    assert proj_step(inside, y, dt, lo, hi, eps) == inside


@settings(max_examples=300, deadline=None)
@given(theta=moderate, y=moderate, dt=non_finite, b=moderate_bounds(), eps=eps_st)
def test_non_finite_dt_keeps_the_estimate(theta, y, dt, b, eps):
    lo, hi = b
    inside = min(max(theta, lo), hi)
    assert proj_step(inside, y, dt, lo, hi, eps) == inside


@pytest.mark.parametrize("theta", [math.nan, math.inf, -math.inf])
def test_non_finite_estimate_returns_to_the_centre(theta):
    assert proj_step(theta, 1.0, 0.002, 0.8, 1.2, 0.9) == pytest.approx(1.0)


# --------------------------------------------------------------------------------------------
# the operator itself


@settings(max_examples=400, deadline=None)
@given(r=st.floats(min_value=-0.999, max_value=0.999), y=y_st, b=moderate_bounds(), eps=eps_st)
def test_proj_is_identity_inside_inner_set(r, y, b, eps):
    lo, hi = b
    c, h = _centre_half(lo, hi)
    theta = c + r * h / math.sqrt(1.0 + eps)     # |theta - c| < h / sqrt(1 + eps): f < 0
    assert proj(theta, y, lo, hi, eps) == y


@settings(max_examples=400, deadline=None)
@given(r=st.floats(min_value=-1.0, max_value=1.0), y=y_st, b=moderate_bounds(), eps=eps_st)
def test_proj_is_identity_when_pointing_inward(r, y, b, eps):
    lo, hi = b
    c, h = _centre_half(lo, hi)
    theta = min(max(c + r * h, lo), hi)
    y_in = -abs(y) if theta > c else abs(y)       # towards the centre
    assert proj(theta, y_in, lo, hi, eps) == y_in
    # and the step with an inward update moves the estimate exactly by dt * y (when it lands
    # inside the bound)
    dt = 1e-3
    target = theta + dt * y_in
    if lo <= target <= hi:
        assert proj_step(theta, y_in, dt, lo, hi, eps) == target


@settings(max_examples=400, deadline=None)
@given(r=st.floats(min_value=-1.0, max_value=1.0), y=y_st, b=moderate_bounds(), eps=eps_st)
def test_proj_scales_outward_update_between_zero_and_y(r, y, b, eps):
    lo, hi = b
    c, h = _centre_half(lo, hi)
    theta = min(max(c + r * h, lo), hi)
    p = proj(theta, y, lo, hi, eps)
    # never reverses the update and never enlarges it
    assert abs(p) <= abs(y)
    assert p * y >= 0.0


@settings(max_examples=300, deadline=None)
@given(y=st.floats(min_value=1e-300, max_value=1e300), b=moderate_bounds(), eps=eps_st)
@example(y=1.0, b=(0.0, 3.819374462822452), eps=2.0)
def test_proj_cancels_outward_update_on_the_bound(y, b, eps):
    """On the bound f = 1: Proj(theta, outward y) = y (1 - f) = 0 exactly (docs/DESIGN.md §5)."""
    lo, hi = b
    assert proj(hi, y, lo, hi, eps) == 0.0
    assert proj(lo, -y, lo, hi, eps) == 0.0


@settings(max_examples=300, deadline=None)
@given(y=st.floats(min_value=1e-300, max_value=1e300), dt=st.floats(1e-6, 1e3),
       b=moderate_bounds(), eps=eps_st)
def test_step_on_the_bound_with_outward_update_stays_on_the_bound(y, dt, b, eps):
    lo, hi = b
    assert proj_step(hi, y, dt, lo, hi, eps) == hi
    assert proj_step(lo, -y, dt, lo, hi, eps) == lo


def test_proj_matches_textbook_formula_in_the_boundary_layer():
    lo, hi, eps = -0.4, 0.4, 0.9
    c, h = _centre_half(lo, hi)
    theta = 0.35                                   # inside the bound, outside the inner set
    f = ((1.0 + eps) * (theta - c) ** 2 - h * h) / (eps * h * h)
    assert 0.0 < f < 1.0
    assert proj(theta, 2.0, lo, hi, eps) == pytest.approx(2.0 * (1.0 - f), rel=1e-12)
    assert proj(theta, -2.0, lo, hi, eps) == -2.0   # inward: untouched
