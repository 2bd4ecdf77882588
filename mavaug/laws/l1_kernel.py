"""L1Law.step compiled (numba), beside the law (mavaug/laws/l1.py), and its parameters packed.

:func:`step` is :meth:`mavaug.laws.l1.L1Law.step` for the paper's C(s) (``filter_order`` 1),
its direct form and the lead C(s), with the same IEEE operations in the same order (symbols
and units in l1.py); the campaign's batch core (mavaug/campaign/kernel.py) calls it once per
tick. :func:`pack` reads the law's public :class:`~mavaug.laws.l1.L1Params` into the two arrays
the step takes, laid out by the index constants below. Registered with the law in
mavaug/laws/registry.py and imported only from there, lazily: the laws package imports
without numba.

Layout
------
LP (6, 7, 3): row ``LP_*`` for estimate j (ESTIMATES order, j < 5) and axis i; j = 5, 6 hold
zeros, where the lead filter's states v, w (N m) start. LA (18,): the ``LA_*`` scalars, and
from ``LA_K0``, ``LA_PB``, ``LA_U_LIMIT`` three values per axis.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mavaug.laws.l1 import ESTIMATES, L1Law
from mavaug.laws.actuator_kernel import actuator_step, start
from mavaug.laws.proj_kernel import clamp, proj_step

#: the code of this step in mavaug.campaign.kernel.fly
CODE = 1
#: LP rows: the bound's upper end, its centre, the inner radius^2 h^2 / (1 + eps) inside which
#: Proj(theta, y) = y, the lower end, the initial value, Gamma
LP_HI, LP_CENTRE, LP_INNER_R2, LP_LO, LP_INIT, LP_GAMMA = range(6)
#: LA: L (1/s), eps (-), K (1/s), direct (1.0 or 0.0), tau_f (s; 0: no lead), tau_l (s);
#: K0 (1/(kg m^2)), P B, the u_a clamp (N m), per axis
LA_L, LA_EPS, LA_K, LA_DIRECT, LA_TAU_F, LA_TAU_L = range(6)
LA_K0, LA_PB, LA_U_LIMIT = 9, 12, 15


def usable(law) -> str | None:
    """None when :func:`step` flies ``law`` exactly, else why not (one phrase).

    Parameters
    ----------
    law : Law
        The law the batch core would fly.

    Returns
    -------
    str or None
        None, or the reason (the law is not the plain L1Law, or its C(s) is not first order).
    """
    if not isinstance(law, L1Law) or type(law).step is not L1Law.step:
        return f"{type(law).__name__} is not L1Law's step"
    if law.p.filter_order != 1:
        return f"an order-{law.p.filter_order} C(s) is not compiled"
    return None


def estimate_names(law) -> tuple[str, ...]:
    """The estimates the step records, in its order: ESTIMATES, omega_hat, e.

    Parameters
    ----------
    law : Law
        The law.

    Returns
    -------
    tuple of str
        The names.
    """
    return (*ESTIMATES, "omega_hat", "e")


def pack(law) -> tuple[np.ndarray, np.ndarray]:
    """(LP, LA) of ``law`` (module docstring), from its public params ``law.p``.

    Parameters
    ----------
    law : Law
        The law.

    Returns
    -------
    LP, LA : numpy.ndarray
        The per-estimate and per-axis parameters, and the scalars.
    """
    p = law.p
    LP = np.zeros((6, 7, 3))
    for i in range(3):
        for j in range(len(ESTIMATES)):
            lo, hi = p.lo[j][i], p.hi[j][i]
            LP[LP_HI, j, i], LP[LP_LO, j, i] = hi, lo
            LP[LP_CENTRE, j, i] = 0.5 * (lo + hi)
            LP[LP_INNER_R2, j, i] = (0.5 * (hi - lo)) ** 2 / (1.0 + p.eps)
            LP[LP_INIT, j, i], LP[LP_GAMMA, j, i] = p.init[j][i], p.gamma[j][i]
    LA = np.zeros(18)
    LA[LA_L], LA[LA_EPS], LA[LA_K] = p.l_gain_1_s, p.eps, p.k_filter_1_s
    LA[LA_DIRECT], LA[LA_TAU_F], LA[LA_TAU_L] = 1.0 if p.direct else 0.0, p.tau_f_s, p.tau_lead_s
    LA[LA_K0:LA_K0 + 3], LA[LA_PB:LA_PB + 3] = p.k0, p.pb
    LA[LA_U_LIMIT:LA_U_LIMIT + 3] = p.u_limit_nm
    return LP, LA


@njit(cache=True)
def lead(theta, i, u_star, kl, dt_s, lim, tau_f, tau_l):
    """L1Law._lead: the lead C(s)'s exact step on axis ``i``, its states v, w (N m) in
    theta[5, i], theta[6, i]; u_star N m, kl = K lam 1/s, tau_f, tau_l s; returns u_a (N m)
    before its clamp."""
    b = 1.0 / tau_f
    rho = tau_l * b
    v0 = theta[5, i] - u_star
    ea = math.exp(-kl * dt_s)
    x = (b - kl) * dt_s
    cross = dt_s * ea * (-math.expm1(-x) / x if x != 0.0 else 1.0)
    w = u_star + (theta[6, i] - u_star) * math.exp(-b * dt_s) + v0 * b * cross
    v = u_star + v0 * ea
    v = 0.0 if v != v else clamp(v, lim)
    w = 0.0 if w != w else clamp(w, lim)
    theta[5, i] = v
    theta[6, i] = w
    return rho * v + (1.0 - rho) * w


@njit(cache=True)
def _adapt(theta, i, ys, dt, LP, eps):
    """Eqs. 33-37 on axis ``i``: inside the inner set the projection is the identity, else
    proj_step (ys (5,) the unprojected directions)."""
    for j in range(5):
        if j == 2 and LP[LP_GAMMA, 2, i] == 0.0:
            continue
        x = theta[j, i]
        y = ys[j]
        d = x - LP[LP_CENTRE, j, i]
        nx = x + dt * y
        lo, hi = LP[LP_LO, j, i], LP[LP_HI, j, i]
        if d * d <= LP[LP_INNER_R2, j, i] and lo <= nx and nx <= hi:
            theta[j, i] = nx
        else:
            theta[j, i] = proj_step(x, y, dt, lo, hi, eps)


@njit(cache=True)
def step(k, w, ub, ua_prev, dt, tick, LP, LA, theta, wh, sua, wprev, ubprev, gb, ga,
         fprev, ee, hist, head, xa, out):
    """L1Law.step at tick ``k`` into ``out`` (3,) N m. w rad/s, ub and ua_prev N m, dt s; tick
    the per-tick values (mavaug.campaign.kernel.fly); LP, LA from :func:`pack`; theta (7, 3)
    the estimates and the lead's states; the rest the law's state, as L1State names it."""
    L, eps, kf, direct = LA[LA_L], LA[LA_EPS], LA[LA_K], LA[LA_DIRECT]
    tau_f, tau_l = LA[LA_TAU_F], LA[LA_TAU_L]
    f = np.empty(3)
    f[0], f[1], f[2] = w[1] * w[2], w[0] * w[2], w[0] * w[1]
    if k == 0:
        start(w, ub, f, wh, gb, wprev, ubprev, fprev, hist, xa)
    gb_old = gb.copy()
    ga_old = ga.copy()
    actuator_step(k, head, tick, hist, xa, ubprev, ua_prev)
    for i in range(3):
        gb[i] = xa[i]
        ga[i] = xa[3 + i]
    ys = np.empty(5)
    for i in range(3):
        k0, pb, lim = LA[LA_K0 + i], LA[LA_PB + i], LA[LA_U_LIMIT + i]
        gbi = gb[i]
        gbm = 0.5 * (gb_old[i] + gbi)
        gam = 0.5 * (ga_old[i] + ga[i])
        wi = w[i]
        fi = f[i]
        wm = 0.5 * (wprev[i] + wi)
        c = k0 * (gbm + theta[0, i] * wm + theta[1, i] * gbm + theta[3, i] * gam + theta[4, i]
                  + theta[2, i] * 0.5 * (fprev[i] + fi)) - L * wm
        whi = tick[k, 7 + i] * wh[i] + tick[k, 10 + i] * c
        wh[i] = whi
        ei = whi - wi
        ee[i] = ei
        g = -ei * pb
        ys[0] = LP[LP_GAMMA, 0, i] * wi * g
        ys[1] = LP[LP_GAMMA, 1, i] * gbi * g
        ys[2] = LP[LP_GAMMA, 2, i] * fi * g
        ys[3] = LP[LP_GAMMA, 3, i] * ga[i] * g
        ys[4] = LP[LP_GAMMA, 4, i] * g
        _adapt(theta, i, ys, dt, LP, eps)
        u_star = -(theta[0, i] * wi + theta[1, i] * gbi + theta[4, i] + theta[2, i] * fi) \
            / theta[3, i]
        if direct != 0.0:
            u = u_star
        elif tau_f > 0.0:
            u = lead(theta, i, u_star, kf * theta[3, i], dt, lim, tau_f, tau_l)
        else:
            u = u_star + (sua[i] - u_star) * math.exp(-kf * theta[3, i] * dt)
        if u != u:
            u = 0.0
        u = clamp(u, lim)
        sua[i] = u
        out[i] = u
    for i in range(3):
        wprev[i] = w[i]
        ubprev[i] = ub[i]
        fprev[i] = f[i]
