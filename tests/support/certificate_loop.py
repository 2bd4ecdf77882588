"""The L1 certificate's loop assembled block by block as a state-space model, independent of
mavaug/analysis/certificate.py's transfer functions: the check of its numbers
(tests/unit/test_certificate_baseline.py, tests/unit/test_certificate_order2.py).

The plant K0 / (s - K0 A0), the baseline's rate PID with its attitude loop (the integrator kept
even at k_i = 0), the actuator on u_b and on u_a (a Pade delay, then the lag), and the filter
C(s) as ``stages`` first-order stages kl / (s + kl) (1: the paper's; 2: the order-2 filter),
or with ``lead`` = (tau_l, tau_f) the paper's stage v followed by the lead-lag as a state
w' = (v - w) / tau_f and the output rho v + (1 - rho) w, rho = tau_l / tau_f (the lead filter).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal
from scipy.interpolate import pade as scipy_pade

from mavaug.analysis import certificate


def _delay_ss(delay_s: float, order: int = certificate.PADE):
    """State space of the [order/order] Pade approximant of e^{-s delay}, from scipy's Pade of
    the Taylor series of e^{-x} (x = s delay; scaled afterwards, well conditioned)."""
    an = [(-1.0) ** k / math.factorial(k) for k in range(2 * order + 1)]
    p, q = scipy_pade(an, order, order)
    # p(x) / q(x) with x = s delay: the coefficient of s^k is that of x^k times delay^k
    num = np.array([c * delay_s ** k for k, c in enumerate(p.coeffs[::-1])])[::-1]
    den = np.array([c * delay_s ** k for k, c in enumerate(q.coeffs[::-1])])[::-1]
    return signal.tf2ss(num / den[0], den / den[0])


def closed_loop(lp: certificate.Loop, k_1_s: float, lam: float, actuator: bool, stages: int = 1,
                lead: tuple[float, float] | None = None):
    """(A, B, c_g3, c_g2): the loop of G3 = H M (output omega) and G2 = H M R (output the
    baseline's applied torque G R_PID omega), input the impulse w, block by block."""
    ap, bp, cp, dp = _delay_ss(lp.delay_s)
    npd = ap.shape[0]
    # states: omega, theta, z (rate integral), wf (D filter), u_b's delay and lag,
    #         xc (filter C), u_a's delay and lag
    i_w, i_th, i_z, i_f = 0, 1, 2, 3
    i_pb = 4
    i_lb = i_pb + npd
    i_c1 = i_lb + 1                # the filter's first stage
    i_c = i_c1 + stages - 1         # its last: the filter's output
    i_lw = i_c + 1                 # the lead's lag state (when ``lead``)
    i_pa = i_lw + (lead is not None)
    i_la = i_pa + npd
    n = i_la + 1
    a = np.zeros((n, n))
    b = np.zeros(n)
    kl = k_1_s * lam
    # u_b = k_p e + k_i z - k_d d(wf)/dt, e = -katt theta - omega (omega_r = 0)
    ub = np.zeros(n)
    ub[i_w] = -lp.kp - lp.kd / lp.tf_s
    ub[i_th] = -lp.kp * lp.katt
    ub[i_z] = lp.ki
    ub[i_f] = lp.kd / lp.tf_s
    a[i_th, i_w] = 1.0
    a[i_z, i_w], a[i_z, i_th] = -1.0, -lp.katt
    a[i_f, i_w], a[i_f, i_f] = 1.0 / lp.tf_s, -1.0 / lp.tf_s
    # actuator on u_b: delay then lag
    sb = slice(i_pb, i_pb + npd)
    a[sb, sb] = ap
    a[sb, :] += np.outer(bp[:, 0], ub)
    a[i_lb, sb] += cp[0] / lp.lag_s
    a[i_lb, :] += dp[0, 0] * ub / lp.lag_s
    a[i_lb, i_lb] -= 1.0 / lp.lag_s
    # the filter C(s) = (kl / (s + kl))^stages on w: stages in a chain
    a[i_c1, i_c1], b[i_c1] = -kl, kl
    for k in range(i_c1 + 1, i_c + 1):
        a[k, k], a[k, k - 1] = -kl, kl
    # the filter's output u_a = cy x: the last stage, or the lead's rho v + (1 - rho) w
    cy = np.zeros(n)
    cy[i_c] = 1.0
    if lead is not None:
        rho = lead[0] / lead[1]
        a[i_lw, i_c], a[i_lw, i_lw] = 1.0 / lead[1], -1.0 / lead[1]
        cy[i_c], cy[i_lw] = rho, 1.0 - rho
    # actuator on u_a (the filter's output)
    sa = slice(i_pa, i_pa + npd)
    a[sa, sa] = ap
    a[sa, :] += np.outer(bp[:, 0], cy)
    a[i_la, sa] += cp[0] / lp.lag_s
    a[i_la, :] += dp[0, 0] * cy / lp.lag_s
    a[i_la, i_la] -= 1.0 / lp.lag_s
    # plant: omega' = K0 A0 omega + K0 (v + g_b), v = w - G C w (or w - C w)
    a[i_w, i_w] = lp.k0 * lp.a0
    a[i_w, i_lb] += lp.k0
    if actuator:
        a[i_w, i_la] -= lp.k0
    else:
        a[i_w, :] -= lp.k0 * cy
    b[i_w] = lp.k0
    c3 = np.zeros(n)
    c3[i_w] = 1.0
    c2 = np.zeros(n)
    c2[i_lb] = -1.0      # g_b = -G R_PID omega
    return a, b, c3, c2


def simulated_norms(lp: certificate.Loop, k_1_s: float, lam: float, actuator: bool,
                    t_end_s: float | None = None, stages: int = 1,
                    lead: tuple[float, float] | None = None) -> tuple[float, float]:
    """(||G3||_1, ||G2||_1) from the impulse response of :func:`closed_loop` (lsim), to
    ``t_end_s`` (default: e^-35 of the slowest mode the output sees, in [4, 250] s)."""
    a, b, c3, c2 = closed_loop(lp, k_1_s, lam, actuator, stages, lead)
    if t_end_s is None:
        ev = np.linalg.eigvals(a)
        t_end_s = min(250.0, max(4.0, 35.0 / np.min(-ev.real[np.abs(ev) > 1e-9])))
    sys = signal.StateSpace(a, np.zeros((a.shape[0], 1)), np.vstack([c3, c2]), np.zeros((2, 1)))
    t1 = np.linspace(0.0, 2.0, 20001)
    _, y1, x1 = signal.lsim(sys, np.zeros_like(t1), t1, X0=b)
    t2 = np.linspace(2.0, t_end_s, int(round((t_end_s - 2.0) / 2e-3)) + 1)
    _, y2, _ = signal.lsim(sys, np.zeros_like(t2), t2 - 2.0, X0=x1[-1])
    return tuple(float(np.trapezoid(np.abs(y1[:, j]), t1) + np.trapezoid(np.abs(y2[:, j]), t2))
                 for j in (0, 1))
