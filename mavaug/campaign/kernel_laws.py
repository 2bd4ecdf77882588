"""The compiled law steps of the batch core (numba): ``L1Law.step`` (L1 and the MRAC built on it)
and ``MracObserverLaw.step``, with the projection's step, each exactly as the scalar code.

Called by :func:`mavaug.campaign.kernel.fly`; the same IEEE operations in the same order as
``mavaug/laws/l1.py``, ``mavaug/laws/mrac_observer.py`` and ``mavaug/laws/projection.py`` (symbols
and units there). Per-tick values that depend on dt alone come in ``tick`` (see ``fly``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _proj_step(theta, y, dt_s, lo, hi, eps):
    """mavaug.laws.projection.proj_step."""
    dev = theta - 0.5 * (lo + hi)
    if y * dev <= 0.0:
        pr = y
    elif not (lo < theta and theta < hi):
        pr = 0.0
    else:
        h2 = 0.25 * (hi - lo) * (hi - lo)
        den = eps * h2
        if den <= 0.0:
            pr = 0.0
        else:
            f = ((1.0 + eps) * dev * dev - h2) / den
            if f <= 0.0:
                pr = y
            elif f < 1.0:
                pr = y * (1.0 - f)
            else:
                pr = 0.0
    new = theta + dt_s * pr
    if new - new != 0.0:
        new = theta if theta - theta == 0.0 else 0.5 * (lo + hi)
    if new < lo:
        return lo
    if new > hi:
        return hi
    return new


@njit(cache=True)
def _clamp(v, m):
    return m if v > m else (-m if v < -m else v)


@njit(cache=True)
def _lead(theta, i, u_star, kl, dt_s, lim, tau_f, tau_l):
    """L1Law._lead (mavaug/laws/l1.py): the lead C(s)'s exact step on axis ``i``, its states
    v, w in theta[5, i], theta[6, i]; returns u_a before its clamp."""
    b = 1.0 / tau_f
    rho = tau_l * b
    v0 = theta[5, i] - u_star
    ea = math.exp(-kl * dt_s)
    x = (b - kl) * dt_s
    cross = dt_s * ea * (-math.expm1(-x) / x if x != 0.0 else 1.0)
    w = u_star + (theta[6, i] - u_star) * math.exp(-b * dt_s) + v0 * b * cross
    v = u_star + v0 * ea
    v = 0.0 if v != v else _clamp(v, lim)
    w = 0.0 if w != w else _clamp(w, lim)
    theta[5, i] = v
    theta[6, i] = w
    return rho * v + (1.0 - rho) * w


@njit(cache=True)
def _law_step(k, w, ub, ua_prev, dt, tick, LP, LA, theta, wh, sua, wprev, ubprev, gb, ga,
              fprev, ee, hist, head, xa, out):
    """L1Law.step into ``out``. LP (6, 7, 3): hi, centre, inner radius^2, lo, init, Gamma per
    estimate j < 5 and axis i (j = 5, 6: zeros, the lead filter's states v, w start there);
    theta (7, 3) the estimates and those states; LA: L, eps, K, direct, tau_f (0: no lead),
    tau_l, 3 unused, K0 x3, P B x3, u_a clamp x3."""
    L, eps, kf, direct = LA[0], LA[1], LA[2], LA[3]
    tau_f, tau_l = LA[4], LA[5]
    f = np.empty(3)
    f[0], f[1], f[2] = w[1] * w[2], w[0] * w[2], w[0] * w[1]
    if k == 0:
        for i in range(3):
            wh[i] = w[i]
            gb[i] = ub[i]
            wprev[i] = w[i]
            ubprev[i] = ub[i]
            fprev[i] = f[i]
        for r in range(32):
            for c in range(3):
                hist[r, c] = ub[c]
                hist[r, 3 + c] = 0.0
        for c in range(3):
            xa[c] = ub[c]
            xa[3 + c] = 0.0
    # the actuator model G(s) on u_b (0..2) and u_a (3..5), coefficients of this tick's dt
    h = (head + 1) % 32
    for c in range(3):
        hist[h, c] = ubprev[c]
        hist[h, 3 + c] = ua_prev[c]
    phi, nd, fr = tick[k, 4], int(tick[k, 5]), tick[k, 6]
    ia = (h - nd) % 32
    ib = (h - nd - 1) % 32
    cc = 1.0 - phi
    gb_old = gb.copy()
    ga_old = ga.copy()
    for c in range(6):
        ai = hist[ia, c]
        if fr == 0.0:
            xa[c] = phi * xa[c] + cc * ai
        else:
            xa[c] = phi * xa[c] + cc * (ai + fr * (hist[ib, c] - ai))
    for i in range(3):
        gb[i] = xa[i]
        ga[i] = xa[3 + i]
    ys = np.empty(5)
    for i in range(3):
        k0, pb, lim = LA[9 + i], LA[12 + i], LA[15 + i]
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
        ys[0] = LP[5, 0, i] * wi * g
        ys[1] = LP[5, 1, i] * gbi * g
        ys[2] = LP[5, 2, i] * fi * g
        ys[3] = LP[5, 3, i] * ga[i] * g
        ys[4] = LP[5, 4, i] * g
        for j in range(5):
            if j == 2 and LP[5, 2, i] == 0.0:
                continue
            x = theta[j, i]
            y = ys[j]
            d = x - LP[1, j, i]
            nx = x + dt * y
            lo, hi = LP[3, j, i], LP[0, j, i]
            if d * d <= LP[2, j, i] and lo <= nx and nx <= hi:
                theta[j, i] = nx
            else:
                theta[j, i] = _proj_step(x, y, dt, lo, hi, eps)
        u_star = -(theta[0, i] * wi + theta[1, i] * gbi + theta[4, i] + theta[2, i] * fi) \
            / theta[3, i]
        if direct != 0.0:
            u = u_star
        elif tau_f > 0.0:
            u = _lead(theta, i, u_star, kf * theta[3, i], dt, lim, tau_f, tau_l)
        else:
            u = u_star + (sua[i] - u_star) * math.exp(-kf * theta[3, i] * dt)
        if u != u:
            u = 0.0
        u = _clamp(u, lim)
        sua[i] = u
        out[i] = u
    for i in range(3):
        wprev[i] = w[i]
        ubprev[i] = ub[i]
        fprev[i] = f[i]


@njit(cache=True)
def _obs_step(k, w, ub, ua_app, dt, tick, LP, LA, theta, wh, ucmd, wprev, ubprev, gb, gh,
              ee, hist, head, xa, out):
    """MracObserverLaw.step (mavaug/laws/mrac_observer.py) into ``out``: LP rows 0 hi, 3 lo,
    4 init, 5 Gamma for the gains j = 0..3 (theta_omega, theta_ub, theta_f, theta_sigma) and
    axis i; LA as for :func:`_law_step`."""
    L, eps = LA[0], LA[1]
    f = np.empty(3)
    f[0], f[1], f[2] = w[1] * w[2], w[0] * w[2], w[0] * w[1]
    if k == 0:
        for i in range(3):
            wh[i] = w[i]
            gb[i] = ub[i]
            wprev[i] = w[i]
            ubprev[i] = ub[i]
        for r in range(32):
            for c in range(3):
                hist[r, c] = ub[c]
                hist[r, 3 + c] = 0.0
        for c in range(3):
            xa[c] = ub[c]
            xa[3 + c] = 0.0
    h = (head + 1) % 32
    for c in range(3):
        hist[h, c] = ubprev[c]
        hist[h, 3 + c] = ua_app[c] - ucmd[c]
    phi, nd, fr = tick[k, 4], int(tick[k, 5]), tick[k, 6]
    ia = (h - nd) % 32
    ib = (h - nd - 1) % 32
    cc = 1.0 - phi
    gb_old = gb.copy()
    gh_old = gh.copy()
    for c in range(6):
        ai = hist[ia, c]
        if fr == 0.0:
            xa[c] = phi * xa[c] + cc * ai
        else:
            xa[c] = phi * xa[c] + cc * (ai + fr * (hist[ib, c] - ai))
    for i in range(3):
        gb[i] = xa[i]
        gh[i] = xa[3 + i]
    for i in range(3):
        k0, pb, lim = LA[9 + i], LA[12 + i], LA[15 + i]
        wi, fi = w[i], f[i]
        wm = 0.5 * (wprev[i] + wi)
        c = k0 * (0.5 * (gb_old[i] + gb[i]) + 0.5 * (gh_old[i] + gh[i])) - L * wm
        whi = tick[k, 7 + i] * wh[i] + tick[k, 10 + i] * c
        wh[i] = whi
        ei = whi - wi
        ee[i] = ei
        g = -ei * pb
        theta[0, i] = _proj_step(theta[0, i], LP[5, 0, i] * wi * g, dt, LP[3, 0, i],
                                 LP[0, 0, i], eps)
        theta[1, i] = _proj_step(theta[1, i], LP[5, 1, i] * gb[i] * g, dt, LP[3, 1, i],
                                 LP[0, 1, i], eps)
        if LP[5, 2, i] != 0.0:
            theta[2, i] = _proj_step(theta[2, i], LP[5, 2, i] * fi * g, dt, LP[3, 2, i],
                                     LP[0, 2, i], eps)
        theta[3, i] = _proj_step(theta[3, i], LP[5, 3, i] * g, dt, LP[3, 3, i], LP[0, 3, i],
                                 eps)
        u = -(theta[0, i] * wi + theta[1, i] * ub[i] + theta[2, i] * fi + theta[3, i])
        if u != u:
            u = 0.0
        u = _clamp(u, lim)
        ucmd[i] = u
        out[i] = u
    for i in range(3):
        wprev[i] = w[i]
        ubprev[i] = ub[i]
