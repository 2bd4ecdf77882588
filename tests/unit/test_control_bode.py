"""mavaug/analysis/bode.py's loops and margins, checked by other means: the loops built here from
python-control's block algebra, the closed loop of L_1 against the baseline's (with the model
exact, the L1 adds 1 - G C's zeros and nothing else), and each margin by what it means (the
loop scaled by the gain margin, or turned by the phase margin, passes through -1)."""

from __future__ import annotations

import cmath
import dataclasses
import math

import control
import numpy as np
import pytest

from mavaug.analysis import bode
from mavaug.analysis import certificate
from mavaug.config import law_for, load_scenario

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def paper():
    sc = load_scenario("paper-load")
    return certificate.l1_params_of(law_for("l1", sc).law, sc.nominal), sc.nominal


def _blocks(p, vehicle, order):
    """G, R_PID P and C as python-control systems, from the loop's numbers (``order`` 1, 2, or
    "lead": K (tau_l s + 1) / ((s + K)(tau_f s + 1)))."""
    lp = certificate.loop_for(p, vehicle, 1)
    s = control.tf("s")
    g = control.tf(*control.pade(lp.delay_s, certificate.PADE)) / (lp.lag_s * s + 1.0)
    r = (lp.kp + lp.ki / s) * (1.0 + lp.katt / s) + lp.kd * s / (lp.tf_s * s + 1.0)
    kl = p.k_filter_1_s
    if order == "lead":
        c = kl * (p.tau_lead_s * s + 1.0) / ((s + kl) * (p.tau_f_s * s + 1.0))
    else:
        c = (kl / (s + kl)) ** order
    return g, r * lp.k0 / (s - lp.k0 * lp.a0), c


@pytest.mark.parametrize("order", [1, 2, "lead"])
def test_loops_are_the_block_diagram(paper, order):
    p, vehicle = paper
    tau = p.actuator_lag_s
    p = (dataclasses.replace(p, tau_lead_s=0.5 * tau, tau_f_s=0.1 * tau) if order == "lead"
         else dataclasses.replace(p, filter_order=order, tau_lead_s=0.0, tau_f_s=0.0))
    g, rp, c = _blocks(p, vehicle, order)
    want = {"baseline": g * rp, "l1": g * (rp + c) / (1 - g * c)}
    got = bode.loops(p, vehicle)
    w = np.array([0.3, 3.0, 30.0, 50.0, 300.0])
    for name in want:
        assert got[name](1j * w) == pytest.approx(want[name](1j * w), rel=1e-9)
        # the block product keeps its common factors (degree 21 for order 2): its margins'
        # polynomials overflow at a frequency far above the crossovers (minreal's default
        # tolerance cancels a pair that is not one, 1e-5 off)
        with np.errstate(over="ignore"):
            m_want = control.stability_margins(want[name])
        m = bode.margins(got[name])
        assert (m.gain_margin, m.phase_margin_deg, m.phase_crossover_rad_s,
                m.gain_crossover_rad_s) == pytest.approx(np.array(m_want)[[0, 1, 3, 4]],
                                                         rel=1e-6)
    # the model exact: 1 + L_1 = (1 + L_b) / (1 - G C), the baseline's closed loop
    one = (1 + got["baseline"](1j * w)) / (1 - g(1j * w) * c(1j * w))
    assert 1 + got["l1"](1j * w) == pytest.approx(one, rel=1e-9)


def test_margins_mean_what_they_say(paper):
    p, vehicle = paper
    for loop in bode.loops(p, vehicle).values():
        m = bode.margins(loop)
        assert 0.0 < m.phase_margin_deg < 90.0 and m.gain_margin > 1.0
        at_pc = complex(loop(1j * m.phase_crossover_rad_s))
        assert at_pc * m.gain_margin == pytest.approx(-1.0, abs=1e-6)
        at_gc = complex(loop(1j * m.gain_crossover_rad_s))
        turned = at_gc * cmath.exp(-1j * math.radians(m.phase_margin_deg))
        assert turned == pytest.approx(-1.0, abs=1e-6)
        # scaled by its gain margin, the closed loop has a pole on the imaginary axis
        num, den = loop.num[0][0], loop.den[0][0]
        poles = np.roots(np.polyadd(den, m.gain_margin * num))
        assert np.max(poles.real) == pytest.approx(0.0, abs=1e-6 * np.max(np.abs(poles)))
    with_l1 = bode.margins(bode.loops(p, vehicle)["l1"])
    assert with_l1.phase_margin_deg < bode.margins(bode.loops(p, vehicle)["baseline"]) \
        .phase_margin_deg      # C(s) takes phase at the crossover


def test_crossovers_above_the_pade_are_left_out(paper):
    p, vehicle = paper
    w_max = bode.valid_below_rad_s(p, vehicle)
    assert w_max == pytest.approx(bode.PADE_VALID_W_TD / certificate.loop_for(p, vehicle).delay_s)
    loop = bode.loops(p, vehicle)["l1"]
    every = bode.margins(loop).phase_crossovers
    kept = bode.margins(loop, w_max).phase_crossovers
    assert kept == tuple(x for x in every if x[0] <= w_max) and len(kept) < len(every)
    assert bode.margins(loop, w_max).as_dict()["gain_margin_db"] == pytest.approx(
        20.0 * math.log10(bode.margins(loop).gain_margin))
