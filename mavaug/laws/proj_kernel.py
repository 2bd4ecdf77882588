"""The projection's exact discrete step compiled (numba), for the laws' kernels.

:func:`proj_step` is :func:`mavaug.laws.projection.proj_step` (symbols and units there) with the
same IEEE operations in the same order; :func:`clamp` is the symmetric clamp every law step
ends with. Imported only by the ``*_kernel`` modules, themselves imported lazily by
:func:`mavaug.laws.registry.kernel`: the laws package imports without numba.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def proj_step(theta, y, dt_s, lo, hi, eps):
    """One Euler step of d(theta)/dt = Proj(theta, y), clamped to [lo, hi] (mavaug/laws/
    projection.py); theta, lo, hi in the estimate's unit, y in unit/s, dt_s s, eps -."""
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
def clamp(v, m):
    """v clamped to [-m, m] (m >= 0, same unit as v)."""
    return m if v > m else (-m if v < -m else v)
