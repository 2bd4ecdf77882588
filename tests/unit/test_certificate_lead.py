"""The L1 certificate with the lead C(s) = K lam (tau_l s + 1) / ((s + K lam)(tau_f s + 1)) (the
law's filter_shape = "lead"; mavaug/analysis/certificate.py, Lead), against the closed loop
assembled block by block (tests/support/certificate_loop.py with ``lead``: the paper's stage,
then the lead-lag as one more state and the output rho v + (1 - rho) w).

||G3||_1 and ||G2||_1 from the loop's impulse response (scipy.signal.lsim), Eq. 28's poles from
the eigenvalues of the loop closed with w = alpha1 omega - alpha2 g_b. The vehicle is paper-load's
without the rate integrator, so that the slowest mode decays in seconds (the test stays quick).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mavaug.analysis import certificate
from mavaug.config import law_for, load_scenario
from mavaug.laws.l1 import l1_params
from support.certificate_loop import closed_loop, simulated_norms

pytestmark = pytest.mark.unit

K_1_S = 16.5


@pytest.fixture(scope="module")
def loop():
    sc = load_scenario("paper-load")
    v = sc.nominal
    v = dataclasses.replace(v, baseline=dataclasses.replace(v.baseline,
                                                            rate_i_nm_rad=(0.0, 0.0, 0.0)))
    law = dataclasses.replace(law_for("l1", sc).law, filter_shape="lead",
                              filter_lead_x_act=0.6, filter_tau_f_x_act=0.05)
    p = l1_params(law, v)
    lead = certificate.Lead(p.tau_lead_s, p.tau_f_s)
    return certificate.loop_for(law, v), law, v, lead


def test_lead_c_is_strictly_proper_with_unit_dc_gain(loop):
    *_, lead = loop
    cn, cd = certificate.c_filter(K_1_S, 0.7, lead)
    assert cd.size == cn.size + 1
    assert np.polyval(cn, 0.0) / np.polyval(cd, 0.0) == pytest.approx(1.0)
    # its zero is tau_l's, its poles K lam's and 1 / tau_f's
    assert np.roots(cn) == pytest.approx([-1.0 / lead.tau_l_s])
    assert sorted(np.roots(cd).real) == pytest.approx(sorted([-K_1_S * 0.7, -1.0 / lead.tau_f_s]))


@pytest.mark.parametrize("actuator", [False, True], ids=["no actuator", "actuator"])
def test_lead_norms_match_the_simulated_loop(loop, actuator):
    lp, _, _, lead = loop
    (g2n, g2d), (g3n, g3d) = certificate.g2_g3(lp, K_1_S, actuator=actuator, order=lead)
    g3, g2 = simulated_norms(lp, K_1_S, 1.0, actuator, lead=(lead.tau_l_s, lead.tau_f_s))
    assert certificate.l1_norm(g3n, g3d) == pytest.approx(g3, rel=2e-3)
    assert certificate.l1_norm(g2n, g2d) == pytest.approx(g2, rel=2e-3)
    # and it is not the paper's first-order filter's
    (f2n, f2d), _ = certificate.g2_g3(lp, K_1_S, actuator=actuator)
    assert abs(certificate.l1_norm(f2n, f2d) / g2 - 1.0) > 0.01


def test_lead_eq28_poles_are_the_closed_loops(loop):
    lp, _, _, lead = loop
    a2, lam = 0.5, 0.1
    for a1 in (-0.01, 0.01):
        a, b, c3, c2 = closed_loop(lp, K_1_S, lam, True, lead=(lead.tau_l_s, lead.tau_f_s))
        ev = np.linalg.eigvals(a + np.outer(b, a1 * c3 - a2 * c2))
        want = np.max(ev.real[np.abs(ev) > 1e-9])
        got = certificate.eq28_max_real(lp, K_1_S, a1, a2, lam, actuator=True, order=lead)
        assert got == pytest.approx(want, rel=1e-5, abs=1e-6)


def test_certify_reads_the_laws_lead(loop):
    _, law, v, lead = loop
    c = certificate.certify(law, v)
    c1 = certificate.certify(dataclasses.replace(law, filter_shape="poles"), v)
    assert c.filter_lead_s == (lead.tau_l_s, lead.tau_f_s) and c.filter_order == 1
    assert c.as_dict()["filter_lead_s"] == [lead.tau_l_s, lead.tau_f_s]
    assert "filter_lead_s" not in c1.as_dict()
    assert c.small_gain_actuator != pytest.approx(c1.small_gain_actuator, rel=1e-3)
    assert c.eq28_holds
