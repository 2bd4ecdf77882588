"""MracObserverLaw.step compiled (numba), beside the law (mavaug/laws/mrac_observer.py), and
its parameters packed.

:func:`step` is :meth:`mavaug.laws.mrac_observer.MracObserverLaw.step` with the same IEEE
operations in the same order (symbols and units in mrac_observer.py); the campaign's batch core
(mavaug/campaign/kernel.py) calls it once per tick. :func:`pack` reads the law's public
:class:`~mavaug.laws.mrac_observer.MracParams` into the arrays the step takes. Registered with
the law in mavaug/laws/registry.py and imported only from there, lazily.

Layout
------
LP (6, 5, 3): rows ``LP_HI``, ``LP_LO``, ``LP_INIT``, ``LP_GAMMA`` for gain j (GAINS order,
j < 4) and axis i (the other rows zeros: the L1 kernel's layout, so one ``fly`` takes both).
LA (18,): L (1/s) at ``LA_L``, eps at ``LA_EPS``, and from ``LA_K0``, ``LA_PB``, ``LA_U_LIMIT``
three values per axis.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mavaug.laws.actuator_kernel import actuator_step, start
from mavaug.laws.l1_kernel import (LA_EPS, LA_K0, LA_L, LA_PB, LA_U_LIMIT, LP_GAMMA, LP_HI,
                                   LP_INIT, LP_LO)
from mavaug.laws.mrac_observer import GAINS, MracObserverLaw
from mavaug.laws.proj_kernel import clamp, proj_step

#: the code of this step in mavaug.campaign.kernel.fly
CODE = 2


def usable(law) -> str | None:
    """None when :func:`step` flies ``law`` exactly, else why not (one phrase).

    Parameters
    ----------
    law : Law
        The law the batch core would fly.

    Returns
    -------
    str or None
        None, or the reason (the law is not the plain MracObserverLaw).
    """
    if type(law) is not MracObserverLaw:
        return f"{type(law).__name__} is not MracObserverLaw"
    return None


def estimate_names(law) -> tuple[str, ...]:
    """The estimates the step records, in its order: GAINS, omega_hat, e.

    Parameters
    ----------
    law : Law
        The law.

    Returns
    -------
    tuple of str
        The names.
    """
    return (*GAINS, "omega_hat", "e")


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
    LP = np.zeros((6, 5, 3))
    for j in range(len(GAINS)):
        LP[LP_HI, j], LP[LP_LO, j] = p.hi[j], p.lo[j]
        LP[LP_INIT, j], LP[LP_GAMMA, j] = p.init[j], p.gamma[j]
    LA = np.zeros(18)
    LA[LA_L], LA[LA_EPS] = p.l_gain_1_s, p.eps
    LA[LA_K0:LA_K0 + 3], LA[LA_PB:LA_PB + 3] = p.k0, p.pb
    LA[LA_U_LIMIT:LA_U_LIMIT + 3] = p.u_limit_nm
    return LP, LA


@njit(cache=True)
def step(k, w, ub, ua_app, dt, tick, LP, LA, theta, wh, ucmd, wprev, ubprev, gb, gh,
         ee, hist, head, xa, out):
    """MracObserverLaw.step at tick ``k`` into ``out`` (3,) N m. w rad/s, ub and ua_app N m,
    dt s; tick the per-tick values (mavaug.campaign.kernel.fly); LP, LA from :func:`pack`;
    theta (5, 3) the gains (rows 0..3); the rest the law's state, as MracState names it."""
    L, eps = LA[LA_L], LA[LA_EPS]
    f = np.empty(3)
    f[0], f[1], f[2] = w[1] * w[2], w[0] * w[2], w[0] * w[1]
    if k == 0:
        start(w, ub, f, wh, gb, wprev, ubprev, np.empty(3), hist, xa)
    hedge = np.empty(3)
    for c in range(3):
        hedge[c] = ua_app[c] - ucmd[c]
    gb_old = gb.copy()
    gh_old = gh.copy()
    actuator_step(k, head, tick, hist, xa, ubprev, hedge)
    for i in range(3):
        gb[i] = xa[i]
        gh[i] = xa[3 + i]
    for i in range(3):
        k0, pb, lim = LA[LA_K0 + i], LA[LA_PB + i], LA[LA_U_LIMIT + i]
        wi, fi = w[i], f[i]
        wm = 0.5 * (wprev[i] + wi)
        c = k0 * (0.5 * (gb_old[i] + gb[i]) + 0.5 * (gh_old[i] + gh[i])) - L * wm
        whi = tick[k, 7 + i] * wh[i] + tick[k, 10 + i] * c
        wh[i] = whi
        ei = whi - wi
        ee[i] = ei
        g = -ei * pb
        theta[0, i] = proj_step(theta[0, i], LP[LP_GAMMA, 0, i] * wi * g, dt, LP[LP_LO, 0, i],
                                LP[LP_HI, 0, i], eps)
        theta[1, i] = proj_step(theta[1, i], LP[LP_GAMMA, 1, i] * gb[i] * g, dt,
                                LP[LP_LO, 1, i], LP[LP_HI, 1, i], eps)
        if LP[LP_GAMMA, 2, i] != 0.0:
            theta[2, i] = proj_step(theta[2, i], LP[LP_GAMMA, 2, i] * fi * g, dt,
                                    LP[LP_LO, 2, i], LP[LP_HI, 2, i], eps)
        theta[3, i] = proj_step(theta[3, i], LP[LP_GAMMA, 3, i] * g, dt, LP[LP_LO, 3, i],
                                LP[LP_HI, 3, i], eps)
        u = -(theta[0, i] * wi + theta[1, i] * ub[i] + theta[2, i] * fi + theta[3, i])
        if u != u:
            u = 0.0
        u = clamp(u, lim)
        ucmd[i] = u
        out[i] = u
    for i in range(3):
        wprev[i] = w[i]
        ubprev[i] = ub[i]
