"""The L1 law's lead filter (mavaug/laws/l1.py, filter_shape = "lead"):
C(s) = K lam (tau_l s + 1) / ((s + K lam)(tau_f s + 1)).

With the adaptation off (every bandwidth 0) and sigma's bound moved off zero, the estimates stay
at their start values (lam = 1) and u* = -sigma0 is constant: the law's u_a is then the step
response of C(s), with a = K, b = 1 / tau_f,

    u*(1 - b (1 - tau_l a) / (b - a) e^{-a t} - a (tau_l b - 1) / (b - a) e^{-b t}),

exact at every tick whatever the tick (the discretisation is exact for u* held over the step).
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from mavaug.config import ConfigError, law_for, load_law, load_scenario
from mavaug.laws.l1 import L1Adaptation, L1Law, L1Settings, l1_params
from mavaug.laws.settings import SettingsError
from mavaug.laws.types import LawInput

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def setup():
    sc = load_scenario("paper-load")
    return law_for("l1", sc).law, sc.nominal


def _settings(base, sigma_frac, **kw):
    return dataclasses.replace(
        base, filter_shape="lead",
        adaptation_x_tick=L1Adaptation(alpha1=0.0, alpha2=0.0, alpha3=0.0, lam=0.0, sigma=0.0),
        bounds=dataclasses.replace(base.bounds, sigma_frac=sigma_frac), **kw)


def _fly(law, dt_s, n):
    out = []
    for _ in range(n):
        y = law.step(LawInput(omega_rad_s=(0.0, 0.0, 0.0), u_b_nm=(0.0, 0.0, 0.0),
                              u_a_applied_nm=(0.0, 0.0, 0.0)), dt_s)
        out.append(y.u_a_nm[1])
    return out


def _step(t, a, b, tau_l):
    return 1.0 - (b * (1.0 - tau_l * a) * math.exp(-a * t)
                  + a * (tau_l * b - 1.0) * math.exp(-b * t)) / (b - a)


@pytest.mark.parametrize("lead_x_act, tau_f_x_act", [(0.6, 0.05), (1.0, 0.25), (0.2, 0.5)])
def test_step_response_is_exact_at_any_tick(setup, lead_x_act, tau_f_x_act):
    base, vehicle = setup
    for dt_s in (0.002, 0.005):
        law = L1Law(l1_params(_settings(base, (0.1, 0.2), filter_lead_x_act=lead_x_act,
                                        filter_tau_f_x_act=tau_f_x_act), vehicle))
        p = law.p
        a, b, tau_l = p.k_filter_1_s, 1.0 / p.tau_f_s, p.tau_lead_s
        tau_act = p.actuator_lag_s + p.actuator_delay_s + 0.5 * vehicle.control_dt_s
        assert tau_l == pytest.approx(lead_x_act * tau_act)
        assert p.tau_f_s == pytest.approx(tau_f_x_act * tau_act)
        u_star = -p.init[4][1]
        assert u_star < 0.0
        got = _fly(law, dt_s, 600)
        for n, u in enumerate(got):
            want = u_star * _step((n + 1) * dt_s, a, b, tau_l)
            assert u == pytest.approx(want, rel=1e-9, abs=1e-12)
        assert got[-1] == pytest.approx(u_star, rel=1e-6)     # C(0) = 1


def test_lead_is_ahead_of_the_papers_filter_at_the_start(setup):
    base, vehicle = setup
    lead = _fly(L1Law(l1_params(_settings(base, (0.1, 0.2), filter_lead_x_act=0.6,
                                          filter_tau_f_x_act=0.05), vehicle)), 0.002, 40)
    plain = dataclasses.replace(_settings(base, (0.1, 0.2)), filter_shape="poles")
    one = _fly(L1Law(l1_params(plain, vehicle)), 0.002, 40)
    assert all(abs(x) > abs(y) for x, y in zip(lead[:20], one[:20]))


def test_pole_equal_to_k_lam_is_continuous(setup):
    """b = a (x = 0 in the step's cross term): the step is the limit of b -> a."""
    base, vehicle = setup
    laws = []
    for eps in (0.0, 1e-9):
        s = _settings(base, (0.1, 0.2), filter_lead_x_act=0.6)
        p = l1_params(s, vehicle)
        tau = p.actuator_lag_s + p.actuator_delay_s + 0.5 * vehicle.control_dt_s
        # tau_f = 1 / K (1 + eps): the lead's pole on the first stage's
        k_x_act = s.k_filter_x_act
        s = dataclasses.replace(s, filter_tau_f_x_act=1.0 / k_x_act * (1.0 + eps))
        laws.append(L1Law(l1_params(s, vehicle)))
        assert 1.0 / laws[-1].p.tau_f_s == pytest.approx(laws[-1].p.k_filter_1_s, rel=2e-9)
        assert tau > 0.0
    x, y = (_fly(law, 0.002, 30) for law in laws)
    assert all(math.isfinite(u) for u in x)
    assert x == pytest.approx(y, rel=1e-7, abs=1e-12)


def test_lead_anti_windup_clamps_both_states(setup):
    base, vehicle = setup
    law = L1Law(l1_params(_settings(base, (1.2, 1.4), filter_lead_x_act=0.6,
                                    filter_tau_f_x_act=0.05), vehicle))
    lim = law.p.u_limit_nm[1]
    got = _fly(law, 0.002, 500)
    assert all(abs(u) <= lim for u in got) and got[-1] == pytest.approx(-lim)
    assert law.state.u_f[1] == pytest.approx(-lim) and law.state.u_w[1] == pytest.approx(-lim)


def test_default_is_the_papers_filter_and_lead_is_loaded(setup, tmp_path):
    base, vehicle = setup
    default = L1Settings()
    p = l1_params(default, vehicle)
    assert default.filter_shape == "poles" and p.tau_f_s == 0.0 and p.tau_lead_s == 0.0
    assert base.filter_shape == "poles"       # configs/l1.toml ships the paper's filter
    src = (load_scenario("paper-load").path.parent / "l1.toml").read_text()
    f = tmp_path / "l1-lead.toml"
    f.write_text(src.replace('kind = "l1"', 'kind = "l1"\nfilter_shape = "lead"\n'
                             'filter_tau_f_x_act = 0.1'))
    law = load_law(f).law
    assert law.filter_shape == "lead" and law.filter_tau_f_x_act == 0.1
    f.write_text(src.replace('kind = "l1"', 'kind = "l1"\nfilter_shape = "zeros"'))
    with pytest.raises(ConfigError, match="filter_shape"):
        load_law(f)
    f.write_text(src.replace('kind = "l1"', 'kind = "l1"\nfilter_shape = "lead"\n'
                             'filter_tau_f_x_act = 0.0'))
    with pytest.raises(ConfigError, match="filter_tau_f_x_act"):
        load_law(f)
    with pytest.raises(SettingsError, match="filter_order"):
        l1_params(dataclasses.replace(base, filter_shape="lead", filter_order=2), vehicle)
