"""The L1 law's filter_order option (mavaug/laws/l1.py): C(s) = (K lam)^2 / (s + K lam)^2.

With the adaptation off (every bandwidth 0) and sigma's bound moved off zero, the estimates stay
at their start values and u* = -sigma0 / lam is constant: the law's u_a is then the step response
of C(s), u*(1 - e^{-K t}(1 + K t)) for order 2 and u*(1 - e^{-K t}) for order 1, exact at every
tick whatever the tick (the discretisation is exact for u* held over the step).
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from mavaug.config import law_for, load_scenario
from mavaug.laws.l1 import L1Adaptation, L1Law, l1_params
from mavaug.laws.types import LawInput

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def setup():
    sc = load_scenario("paper-load")
    return law_for("l1", sc).law, sc.nominal


def _law(base, vehicle, order, sigma_frac):
    s = dataclasses.replace(
        base, filter_order=order, filter_shape="poles",
        adaptation_x_tick=L1Adaptation(alpha1=0.0, alpha2=0.0, alpha3=0.0, lam=0.0, sigma=0.0),
        bounds=dataclasses.replace(base.bounds, sigma_frac=sigma_frac))
    return L1Law(l1_params(s, vehicle))


def _fly(law, dt_s, n):
    out = []
    for _ in range(n):
        y = law.step(LawInput(omega_rad_s=(0.0, 0.0, 0.0), u_b_nm=(0.0, 0.0, 0.0),
                              u_a_applied_nm=(0.0, 0.0, 0.0)), dt_s)
        out.append(y.u_a_nm[1])
    return out


@pytest.mark.parametrize("order", [1, 2])
def test_step_response_is_exact_at_any_tick(setup, order):
    base, vehicle = setup
    for dt_s in (0.002, 0.005):
        law = _law(base, vehicle, order, (0.1, 0.2))
        k = law.p.k_filter_1_s
        u_star = -law.p.init[4][1]          # -sigma0 / lam, lam = 1
        assert u_star < 0.0
        got = _fly(law, dt_s, 40)
        for n, u in enumerate(got):
            t = (n + 1) * dt_s                # each step, the first too, advances C(s) by dt
            want = u_star * (1.0 - math.exp(-k * t) * ((1.0 + k * t) if order == 2 else 1.0))
            assert u == pytest.approx(want, rel=1e-9, abs=1e-12)


def test_order2_lags_order1_and_both_reach_u_star(setup):
    base, vehicle = setup
    one = _fly(_law(base, vehicle, 1, (0.1, 0.2)), 0.002, 2000)
    two = _fly(_law(base, vehicle, 2, (0.1, 0.2)), 0.002, 2000)
    assert all(abs(b) < abs(a) for a, b in zip(one[1:50], two[1:50]))
    assert two[-1] == pytest.approx(one[-1], rel=1e-9)


def test_order2_anti_windup_clamps_both_stages(setup):
    base, vehicle = setup
    law = _law(base, vehicle, 2, (1.2, 1.4))      # u* = -1.2 u_max: beyond the limit
    lim = law.p.u_limit_nm[1]
    got = _fly(law, 0.002, 500)
    assert min(got) == pytest.approx(-lim)
    assert all(abs(u) <= lim for u in law.state.u_f)
    assert law.state.u_f[1] == pytest.approx(-lim)


def test_default_is_order1_and_order2_is_loaded(setup, tmp_path):
    base, vehicle = setup
    assert base.filter_order == 1 and l1_params(base, vehicle).filter_order == 1
    from mavaug.config import ConfigError, load_law
    src = (load_scenario("paper-load").path.parent / "l1.toml").read_text()
    f = tmp_path / "l1-2.toml"
    f.write_text(src.replace('kind = "l1"', 'kind = "l1"\nfilter_order = 2'))
    assert load_law(f).law.filter_order == 2
    f.write_text(src.replace('kind = "l1"', 'kind = "l1"\nfilter_order = 3'))
    with pytest.raises(ConfigError, match="filter_order"):
        load_law(f)


def test_the_campaigns_compiled_core_leaves_order2_to_the_scalar_engine(setup):
    from mavaug.campaign.batch import _known
    base, vehicle = setup
    assert _known(L1Law(l1_params(base, vehicle))) == "l1"
    order2 = dataclasses.replace(base, filter_order=2, filter_shape="poles")
    assert _known(L1Law(l1_params(order2, vehicle))) is None
