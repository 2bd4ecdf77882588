"""The actuator model G(s) of mavaug/laws/actuator.py compiled (numba), for the laws' kernels.

:func:`actuator_step` is :meth:`mavaug.laws.actuator.ActuatorModel.step` on six channels
(u_b on 0..2, a u_a channel on 3..5, N m) with the coefficients of the tick's dt computed
before, in Python (:meth:`~mavaug.laws.actuator.ActuatorModel.coefficients`); :func:`start`
the first sample's state of the L1 and MRAC steps. Imported only by the ``*_kernel`` modules.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def start(w, ub, f, wh, gb, wprev, ubprev, fprev, hist, xa):
    """The first sample: the predictor on the measurement, the actuator model at rest on u_b."""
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


@njit(cache=True)
def actuator_step(k, head, tick, hist, xa, ub_prev, ua_in):
    """The actuator model G(s) (mavaug/laws/actuator.py) on six channels, u_b on 0..2 and
    ``ua_in`` on 3..5 (N m), with this tick's coefficients tick[k, 4:7] (phi, whole delay
    steps, fraction); updates ``hist`` (32, 6) at (head + 1) % 32 and the states ``xa`` (6,)."""
    h = (head + 1) % 32
    for c in range(3):
        hist[h, c] = ub_prev[c]
        hist[h, 3 + c] = ua_in[c]
    phi, nd, fr = tick[k, 4], int(tick[k, 5]), tick[k, 6]
    ia = (h - nd) % 32
    ib = (h - nd - 1) % 32
    cc = 1.0 - phi
    for c in range(6):
        ai = hist[ia, c]
        if fr == 0.0:
            xa[c] = phi * xa[c] + cc * ai
        else:
            xa[c] = phi * xa[c] + cc * (ai + fr * (hist[ib, c] - ai))
