"""The projection operator for scalar bounds, and its exact discrete step.

Symbols
-------
============  ====================================================  ======
symbol        meaning                                               unit
============  ====================================================  ======
theta         the estimate                                          any
y             the unprojected update direction d(theta)/dt          unit/s
[lo, hi]      the bound; centre c = (lo + hi)/2, half-width h       any
eps           where the projection starts: |theta - c| = h / sqrt(1 + eps)  -
f             ((1 + eps)(theta - c)^2 - h^2) / (eps h^2)            -
============  ====================================================  ======

Proj(theta, y) = y (1 - f) when f > 0 and y (theta - c) > 0, else y (the textbook operator; for a
scalar the gradient term grad f grad f^T / |grad f|^2 is 1). f = 1 exactly on the bound, so in
continuous time the estimate never leaves [lo, hi].

An Euler step ``theta + dt * Proj(theta, y)`` can still overshoot when dt * |y| is large, so
:func:`proj_step` ends with a clamp to [lo, hi]: the bound holds exactly for every finite input,
including huge Gamma * dt. A non-finite update leaves the estimate where it was.
"""

from __future__ import annotations


def proj(theta: float, y: float, lo: float, hi: float, eps: float) -> float:
    """Projected update direction Proj(theta, y) for the bound [lo, hi].

    Parameters
    ----------
    theta : float
        Current estimate.
    y : float
        Unprojected update direction.
    lo, hi : float
        The bound, lo < hi.
    eps : float
        Projection tolerance, > 0.

    Returns
    -------
    float
        The projected direction; equals ``y`` inside the inner set or when ``y`` points inwards.
    """
    dev = theta - 0.5 * (lo + hi)
    if y * dev <= 0.0:           # pointing inwards (or no update): unchanged
        return y
    if not lo < theta < hi:      # on (or past) the bound: nothing may go further out
        return 0.0
    h2 = 0.25 * (hi - lo) * (hi - lo)
    den = eps * h2
    if den <= 0.0:               # a bound so narrow that h^2 underflows: treat as on the bound
        return 0.0
    f = ((1.0 + eps) * dev * dev - h2) / den
    if f <= 0.0:
        return y
    return y * (1.0 - f) if f < 1.0 else 0.0


def proj_step(theta: float, y: float, dt_s: float, lo: float, hi: float, eps: float) -> float:
    """One Euler step of d(theta)/dt = Proj(theta, y), clamped to [lo, hi].

    Returns the new estimate, always inside [lo, hi]; a non-finite ``y`` or ``dt_s`` returns the
    (clamped) old estimate, and a non-finite old estimate returns the centre.

    Parameters
    ----------
    theta : float
        Current estimate (the bound's unit).
    y : float
        Unprojected update direction d(theta)/dt, unit/s.
    dt_s : float
        The step, s.
    lo, hi : float
        The bound, lo < hi.
    eps : float
        Projection tolerance, > 0.

    Returns
    -------
    float
        The new estimate, in [lo, hi].
    """
    new = theta + dt_s * proj(theta, y, lo, hi, eps)
    if new - new != 0.0:  # NaN or +-inf: keep the old value (or the centre if that is bad too)
        new = theta if theta - theta == 0.0 else 0.5 * (lo + hi)
    if new < lo:
        return lo
    if new > hi:
        return hi
    return new
