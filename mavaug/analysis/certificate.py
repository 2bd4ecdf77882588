"""The L1 certificate of the paper (Sec. 4.1, Eqs. 19-28) for one axis, with python-control's
Pade approximant and a state-space form (tf2ss).

Transfer functions, per axis (s in 1/s; omega rad/s, torques N m):

=========  ==============================================================  ===============
symbol     meaning                                                         unit
=========  ==============================================================  ===============
K0, A0     nominal input gain 1 / I0 and damping (the law's nominal model)  1/(kg m^2), N m s/rad
G(s)       actuator: 1 / (tau_n s + 1) e^{-s (t_d + T/2)} (Eq. 21; the ZOH  -
           as half a sample of delay, as in linear.py), control.pade of order PADE
R_PID(s)   baseline, rate domain: (k_p + k_i / s)(1 + k_att / s)            N m s/rad
           + k_d s / (t_f s + 1)  (u_b = -R_PID omega for omega_r = 0; any
           baseline kind, linear.baseline_gains; a factor s its numerator
           shares with s^2, k_i = 0 or k_att = 0, is cancelled)
R(s)       G(s) R_PID(s) (Eq. 23)                                          N m s/rad
H(s)       K0 / (s - K0 A0 + K0 R(s)) (Eq. 24)                             rad/(N m s)
C(s)       K lam / (s + K lam): the law's filter u_a' = -K (lam u_a + ...)   -
           (Eq. 19 with F = 1), at the estimate lam; with the law's
           filter_order = 2, (K lam)^2 / (s + K lam)^2; with filter_shape =
           "lead", K lam (tau_l s + 1) / ((s + K lam)(tau_f s + 1)) (:class:`Lead`;
           docs/PARETO.md). Any strictly proper C with C(0) = 1 fits M below
M(s)       1 - C(s), or 1 - G(s) C(s) with the actuator in the loop        -
           (the plant receives G u_a while the filter holds u_a)
G2, G3     H M R and H M (Eqs. 26-27)                                      -, rad/(N m s)
G_d(s)     (1 + G2 alpha2 - G3 alpha1)^{-1} (Eq. 28)                        -
=========  ==============================================================  ===============

Two checks, each with the number it rests on:

- **L1-norm (small-gain) condition**: ||G3||_L1 max|alpha1| + ||G2||_L1 max|alpha2| < 1, the
  sufficient condition of L1 adaptive control for the projection bounds; reported without and
  with the actuator in the loop, at lam = 1 and at the lower bound of lam.
- **Eq. 28, exact**: G_d is stable at every corner of the bounds (alpha1, alpha2 at their ends,
  lam at its ends and at 1): the largest real part of its poles, the roots of
  D_H D_C + K0 s F_d (alpha2 R_n - alpha1 R_d) (numerators n, denominators d), must be < 0.
  This holds for the reference system; the small-gain form is only sufficient.

The L1 norm is the integral of |h(t)|, h the impulse response (state space, eigenvalues),
on a grid fine at the fastest pole and long enough for the slowest to decay by e^-30.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from mavaug.analysis.linear import PADE, baseline_gains, pade  # noqa: F401 (certificate.pade)
from mavaug.laws.l1 import ESTIMATES, L1Params, l1_params

def _mul(*polys):
    out = np.array([1.0])
    for p in polys:
        out = np.polymul(out, p)
    return out


@dataclass(frozen=True)
class Loop:
    """The numbers of one axis that the certificate needs (units as in the module docstring)."""

    k0: float
    a0: float
    lag_s: float
    delay_s: float          # t_d + T/2
    kp: float
    ki: float
    katt: float
    kd: float
    tf_s: float


def l1_params_of(law, vehicle):
    """The law's :class:`mavaug.laws.L1Params` (SI units per axis): ``law`` itself when it is
    one, else derived from the law's settings for ``vehicle`` (:func:`mavaug.laws.l1_params`,
    the same conversion the flying law makes).

    Parameters
    ----------
    law : L1Settings or L1Params
        The L1 law.
    vehicle : VehicleConfig
        The vehicle (its baseline and control rate; the law's nominal model for settings).

    Returns
    -------
    L1Params
        The law's parameters.
    """
    return law if isinstance(law, L1Params) else l1_params(law, vehicle)


def loop_for(law, vehicle, axis: int = 1) -> Loop:
    """The :class:`Loop` of ``axis`` from the law (its settings, or its L1Params: the nominal
    model K0, A0 and the actuator model it flies with) and the VehicleConfig (the baseline of
    its ``baseline.kind`` in the rate domain, :func:`mavaug.analysis.linear.baseline_gains`;
    the control rate).

    Parameters
    ----------
    law : L1Settings or L1Params
        The L1 law.
    vehicle : VehicleConfig
        The vehicle (its baseline and control rate; the law's nominal model for settings).
    axis : int
        0, 1, 2: roll, pitch, yaw.

    Returns
    -------
    Loop
        K0, A0, the actuator's lag and delay (with the ZOH's half sample), s, and the baseline's
        rate-domain gains.
    """
    p = l1_params_of(law, vehicle)
    g = baseline_gains(vehicle.baseline, axis)
    return Loop(k0=p.k0[axis], a0=p.a0[axis], lag_s=p.actuator_lag_s,
                delay_s=p.actuator_delay_s + 0.5 / vehicle.control_rate_hz,
                kp=g.kp, ki=g.ki, katt=g.katt, kd=g.kd, tf_s=g.tf_s)


@dataclass(frozen=True)
class Lead:
    """The lead C(s) = K lam (tau_l s + 1) / ((s + K lam)(tau_f s + 1)) of the law's
    ``filter_shape = "lead"`` (mavaug/laws/l1.py): its zero ``tau_l_s`` and pole ``tau_f_s``, s.
    Passed as the ``order`` of the functions below, in place of a filter order."""

    tau_l_s: float
    tau_f_s: float


def c_lead(k_1_s: float, lam: float, lead: Lead) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of the lead C(s) (:class:`Lead`), K in 1/s: strictly proper (tau_f > 0), C(0)
    = 1.

    Parameters
    ----------
    k_1_s : float
        The filter gain K, 1/s.
    lam : float
        The estimate lam at which C is taken (1 = nominal), dimensionless.
    lead : Lead
        The lead's zero ``tau_l_s`` and pole ``tau_f_s``, s.

    Returns
    -------
    num, den : numpy.ndarray
        C(s)'s numerator and denominator polynomials in s, highest power first.
    """
    kl = k_1_s * lam
    return kl * np.array([lead.tau_l_s, 1.0]), np.polymul([1.0, kl], [lead.tau_f_s, 1.0])


def filter_of(p: L1Params) -> int | Lead:
    """C(s) of the law's parameters, as the ``order`` argument below: its filter order, or its
    :class:`Lead` (filter_shape = "lead").

    Parameters
    ----------
    p : L1Params
        The law's parameters (SI units per axis, :func:`l1_params_of`).

    Returns
    -------
    int or Lead
        The filter order (1 or 2), or the :class:`Lead` when ``p.tau_f_s > 0``.
    """
    return Lead(p.tau_lead_s, p.tau_f_s) if p.tau_f_s > 0.0 else p.filter_order


def c_filter(k_1_s: float, lam: float, order: int | Lead = 1) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of C(s) = (K lam)^n / (s + K lam)^n, n = ``order`` (1 or 2), K in 1/s; of the
    lead C(s) when ``order`` is a :class:`Lead`.

    Parameters
    ----------
    k_1_s : float
        The filter gain K, 1/s.
    lam : float
        The estimate lam at which C is taken (1 = nominal).
    order : int or Lead
        1 or 2, or the lead.

    Returns
    -------
    num, den : numpy.ndarray
        Polynomials in s, highest power first.

    Raises
    ------
    ValueError
        An order other than 1, 2 or a :class:`Lead`.
    """
    if isinstance(order, Lead):
        return c_lead(k_1_s, lam, order)
    if order not in (1, 2):
        raise ValueError(f"filter order {order!r}: 1 or 2")
    kl = k_1_s * lam
    den = _mul(*([[1.0, kl]] * order))
    return np.array([kl ** order]), den


def _tfs(lp: Loop, k_1_s: float, lam: float, actuator: bool, order: int = 1):
    """Numerator / denominator polynomials of G (actuator), R and M."""
    pn, pd = pade(lp.delay_s)
    gn, gd = pn, np.polymul([lp.lag_s, 1.0], pd)
    # R_PID = (kp s + ki)(s + katt) / s^2 + kd s / (tf s + 1)
    rn = np.polyadd(np.polymul(_mul([lp.kp, lp.ki], [1.0, lp.katt]), [lp.tf_s, 1.0]),
                    _mul([lp.kd, 0.0, 0.0, 0.0]))
    rd = _mul([1.0, 0.0, 0.0], [lp.tf_s, 1.0])
    # without a rate integrator (ki = 0), or without an attitude loop (katt = 0), R_PID has one
    # integrator (or none): the s^2 written above shares a factor s with the numerator. Left in,
    # it is a pole at 0 in H, G2, G3 and Eq. 28 that no loop can move (||.||_L1 = inf, a pole
    # at exactly 0); cancelled, the loop is R_PID's true one.
    rn, rd = cancel_origin(rn, rd)
    r_n, r_d = np.polymul(gn, rn), np.polymul(gd, rd)
    kl = k_1_s * lam
    if order != 1:  # M = 1 - G cn / cd = (cd gd - cn gn) / (cd gd), or (cd - cn) / cd
        cn, cd = c_filter(k_1_s, lam, order)
        if actuator:
            mn, md = np.polysub(np.polymul(cd, gd), np.polymul(cn, gn)), np.polymul(cd, gd)
        else:
            mn, md = np.polysub(cd, cn), cd
        return r_n, r_d, _strip(mn), md
    if actuator:    # M = 1 - G kl / (s + kl) = ((s + kl) gd - kl gn) / ((s + kl) gd)
        mn = np.polysub(np.polymul([1.0, kl], gd), kl * gn)
        md = np.polymul([1.0, kl], gd)
    else:           # M = s / (s + kl)
        mn, md = np.array([1.0, 0.0]), np.array([1.0, kl])
    return r_n, r_d, mn, md


def cancel_origin(num, den) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) with their common factors s removed (the zero trailing coefficients both
    share: poles at the origin cancelled by zeros there), highest power first.

    Parameters
    ----------
    num, den : array_like
        Polynomials in s, highest power first.

    Returns
    -------
    num, den : numpy.ndarray
        The same without the shared factors s (leading zeros trimmed).
    """
    num, den = _strip(num), _strip(den)
    n = 0
    while n < min(num.size, den.size) - 1 and num[-1 - n] == 0.0 and den[-1 - n] == 0.0:
        n += 1
    return (num[:num.size - n], den[:den.size - n]) if n else (num, den)


def _strip(p):
    p = np.trim_zeros(np.asarray(p, dtype=float), "f")
    return p if p.size else np.array([0.0])


def g2_g3(lp: Loop, k_1_s: float, lam: float = 1.0, actuator: bool = False, order: int = 1):
    """(num, den) of G2 = H M R and of G3 = H M (Eqs. 26-27); ``order`` is C(s)'s.

    Parameters
    ----------
    lp : Loop
        The axis's loop (:func:`loop_for`).
    k_1_s : float
        The filter gain K, 1/s.
    lam : float
        The estimate lam at which C is taken (1 = nominal).
    actuator : bool
        The actuator G(s) in the loop (M = 1 - G C) or not (M = 1 - C).
    order : int or Lead
        C(s)'s order, or its lead.

    Returns
    -------
    g2, g3 : tuple of (numpy.ndarray, numpy.ndarray)
        (num, den) of G2 (-) and of G3 (rad/(N m s)).
    """
    r_n, r_d, mn, md = _tfs(lp, k_1_s, lam, actuator, order)
    # H = K0 r_d / (r_d (s - K0 A0) + K0 r_n)
    hd = np.polyadd(np.polymul(r_d, [1.0, -lp.k0 * lp.a0]), lp.k0 * r_n)
    den = np.polymul(hd, md)
    g3n = lp.k0 * np.polymul(r_d, mn)
    g2n = lp.k0 * np.polymul(r_n, mn)
    # H's r_d and R's r_d cancel in G2: G2 = K0 r_n mn / (hd md)
    return (_strip(g2n), _strip(den)), (_strip(g3n), _strip(den))


def tf2ss(num, den) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of num / den in controller canonical form, the same arrays, bit for bit, as
    ``scipy.signal.tf2ss`` gives for a single-input, single-output proper system (tested), without
    importing scipy.signal (0.4 s of every ``mavaug connect``'s preflight).

    Parameters
    ----------
    num, den : array_like
        The numerator and denominator coefficients, highest power first; ``len(num) <=
        len(den)`` after the leading zeros are dropped, and ``len(den) >= 2``.

    Returns
    -------
    tuple of numpy.ndarray
        A (n x n), B (n x 1), C (1 x n), D (1 x 1), n = len(den) - 1.
    """
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    num = np.atleast_1d(np.asarray(num, dtype=float))
    num, den = num / den[0], den / den[0]
    lead = 0
    while lead < num.size - 1 and abs(num[lead]) <= 1e-14:
        lead += 1
    num = num[lead:]
    k = den.size
    if num.size > k or k < 2:
        raise ValueError(f"tf2ss: need len(num) <= len(den) and len(den) >= 2, got "
                         f"{num.size} and {k}")
    num = np.concatenate((np.zeros(k - num.size), num))[None, :]
    a = np.r_[-np.array([den[1:]]), np.eye(k - 2, k - 1)]
    b = np.eye(k - 1, 1)
    c = num[:, 1:] - np.outer(num[:, 0], den[1:])
    return a, b, c, np.atleast_2d(num[:, 0]).reshape((1, 1))


def l1_norm(num, den) -> float:
    """||num / den||_L1 = integral of |h(t)| dt (inf for an unstable or improper system).

    Parameters
    ----------
    num, den : array_like
        A transfer function's polynomials in s, highest power first.

    Returns
    -------
    float
        The norm, in the system's gain unit.
    """
    num, den = cancel_origin(num, den)
    if not np.any(num):          # the zero system (whatever its denominator)
        return 0.0
    if num.size > den.size:
        return math.inf
    if den.size == 1:            # a static gain (tf2ss would give it a pole at 0)
        return abs(float(num[0] / den[0]))
    a, b, c, d = tf2ss(num, den)
    ev, vec = np.linalg.eig(a)
    if np.max(ev.real) >= 0.0:
        return math.inf
    slow = -np.max(ev.real)
    fast = np.max(np.abs(ev))
    t_end = 30.0 / slow
    t = np.unique(np.concatenate([np.linspace(0.0, min(t_end, 20.0 / fast * 50), 20001),
                                  np.geomspace(1e-3 / fast, t_end, 60001)]))
    left = (c @ vec).ravel()
    right = np.linalg.solve(vec, b).ravel()
    h = np.real(np.exp(np.outer(t, ev)) @ (left * right))
    return float(np.trapezoid(np.abs(h), t)) + abs(float(d[0, 0]) if d.size else 0.0)


def eq28_poles(lp: Loop, k_1_s: float, alpha1: float, alpha2: float, lam: float,
               actuator: bool = False, order: int = 1) -> np.ndarray:
    """The poles (1/s) of G_d (Eq. 28) at one point of the bounds.

    Parameters
    ----------
    lp : Loop
        The axis's loop (:func:`loop_for`).
    k_1_s : float
        The filter gain K, 1/s.
    alpha1, alpha2 : float
        The uncertainties at the point: alpha1 in N m s/rad, alpha2 dimensionless.
    lam : float
        The estimate lam at the point.
    actuator : bool
        The actuator G(s) in the loop (M = 1 - G C) or not (M = 1 - C).
    order : int or Lead
        C(s)'s order, or its lead.

    Returns
    -------
    numpy.ndarray of complex
        The poles, 1/s.
    """
    (g2n, den), (g3n, _) = g2_g3(lp, k_1_s, lam, actuator, order)
    char = np.polyadd(den, np.polysub(alpha2 * g2n, alpha1 * g3n))
    return np.roots(_strip(char))


def eq28_max_real(lp: Loop, k_1_s: float, alpha1: float, alpha2: float, lam: float,
                  actuator: bool = False, order: int = 1) -> float:
    """Largest real part (1/s) of the poles of G_d (Eq. 28) at one point of the bounds.

    Parameters
    ----------
    lp : Loop
        The axis's loop (:func:`loop_for`).
    k_1_s : float
        The filter gain K, 1/s.
    alpha1, alpha2 : float
        The uncertainties at the point: alpha1 in N m s/rad, alpha2 dimensionless.
    lam : float
        The estimate lam at the point.
    actuator : bool
        The actuator G(s) in the loop (M = 1 - G C) or not (M = 1 - C).
    order : int or Lead
        C(s)'s order, or its lead.

    Returns
    -------
    float
        The largest real part, 1/s (< 0: stable there).
    """
    return float(np.max(eq28_poles(lp, k_1_s, alpha1, alpha2, lam, actuator, order).real))


@dataclass(frozen=True)
class Certificate:
    """The certificate's numbers for one K (see the module docstring)."""

    k_filter_1_s: float
    alpha1_max: float
    alpha2_max: float
    lam_lo: float
    small_gain: float                # lam = 1, no actuator in the loop
    small_gain_actuator: float       # lam = 1, actuator in the loop
    small_gain_actuator_lam_lo: float
    eq28_max_real_1_s: float         # worst corner, actuator in the loop
    eq28_worst_corner: tuple
    filter_order: int = 1            # C(s)'s (the law's filter_order)
    filter_lead_s: tuple | None = None   # (tau_l, tau_f), s, of a lead C(s) (:class:`Lead`)

    @property
    def small_gain_holds(self) -> bool:
        """The small-gain condition with the actuator in the loop, over the lam bounds."""
        return max(self.small_gain_actuator, self.small_gain_actuator_lam_lo) < 1.0

    @property
    def eq28_holds(self) -> bool:
        return self.eq28_max_real_1_s < 0.0

    def as_dict(self) -> dict:
        """The certificate as plain types (``--json``).

        Returns
        -------
        dict
            Every number (K 1/s, the bounds, the small-gain sums, Eq. 28's pole 1/s and its
            corner) and both verdicts; C(s)'s order and lead only when not the paper's.
        """
        return {"k_filter_1_s": self.k_filter_1_s, "alpha1_max": self.alpha1_max,
                "alpha2_max": self.alpha2_max, "lam_lo": self.lam_lo,
                "small_gain": self.small_gain, "small_gain_actuator": self.small_gain_actuator,
                "small_gain_actuator_lam_lo": self.small_gain_actuator_lam_lo,
                "small_gain_holds": self.small_gain_holds,
                "eq28_max_real_1_s": self.eq28_max_real_1_s,
                "eq28_worst_corner": list(self.eq28_worst_corner),
                "eq28_holds": self.eq28_holds,
                # the paper's first-order C(s) leaves the key out (reproduce's JSON as it was)
                **({"filter_order": self.filter_order} if self.filter_order != 1 else {}),
                **({"filter_lead_s": list(self.filter_lead_s)} if self.filter_lead_s else {})}


def small_gain(lp: Loop, k_1_s: float, a1_max: float, a2_max: float, lam: float = 1.0,
               actuator: bool = False, order: int = 1) -> float:
    """||G3||_L1 max|alpha1| + ||G2||_L1 max|alpha2| (the condition holds when < 1).

    Parameters
    ----------
    lp : Loop
        The axis's loop (:func:`loop_for`).
    k_1_s : float
        The filter gain K, 1/s.
    a1_max, a2_max : float
        max|alpha1| (N m s/rad) and max|alpha2| (-).
    lam : float
        The estimate lam at which C is taken.
    actuator : bool
        The actuator G(s) in the loop (M = 1 - G C) or not (M = 1 - C).
    order : int or Lead
        C(s)'s order, or its lead.

    Returns
    -------
    float
        The sum, dimensionless.
    """
    (g2n, g2d), (g3n, g3d) = g2_g3(lp, k_1_s, lam, actuator, order)
    return l1_norm(g3n, g3d) * a1_max + l1_norm(g2n, g2d) * a2_max


def certify(law, vehicle, k_1_s: float | None = None, axis: int = 1) -> Certificate:
    """Both checks for the L1 law ``law`` (its settings, or its L1Params) on ``vehicle``'s
    baseline, on ``axis``: K is the law's unless ``k_1_s``; the bounds of alpha1 (N m s/rad),
    alpha2 and lambda are the law's on that axis, in SI units (as the law flies them); C(s) is
    of the law's ``filter_order``, or its lead (:func:`filter_of`).

    Parameters
    ----------
    law : L1Settings or L1Params
        The L1 law: its settings (converted for ``vehicle``, :func:`l1_params_of`) or its
        parameters.
    vehicle : VehicleConfig
        The vehicle whose baseline (``baseline.kind``) and control rate close the loop.
    k_1_s : float, optional
        The filter gain K, 1/s, instead of the law's.
    axis : int
        0, 1, 2: roll, pitch, yaw.

    Returns
    -------
    Certificate
        The small-gain sums (without and with the actuator, at lam = 1 and at lam's lower
        bound; < 1 holds) and Eq. 28's largest pole real part (1/s; < 0 holds) with its
        worst corner (alpha1, alpha2, lam).
    """
    p = l1_params_of(law, vehicle)
    n = filter_of(p)
    lp = loop_for(p, vehicle, axis)
    k = p.k_filter_1_s if k_1_s is None else k_1_s
    j1, j2, jl = (ESTIMATES.index(n) for n in ("alpha1", "alpha2", "lam"))
    b1 = (p.lo[j1][axis], p.hi[j1][axis])
    b2 = (p.lo[j2][axis], p.hi[j2][axis])
    lam_lo, lam_hi = p.lo[jl][axis], p.hi[jl][axis]
    a1 = max(abs(x) for x in b1)
    a2 = max(abs(x) for x in b2)
    worst, corner = -math.inf, ()
    for c1, c2, cl in itertools.product(b1, b2, sorted({lam_lo, 1.0, lam_hi})):
        m = eq28_max_real(lp, k, c1, c2, cl, actuator=True, order=n)
        if m > worst:
            worst, corner = m, (c1, c2, cl)
    return Certificate(
        k_filter_1_s=k, alpha1_max=a1, alpha2_max=a2, lam_lo=lam_lo,
        small_gain=small_gain(lp, k, a1, a2, order=n),
        small_gain_actuator=small_gain(lp, k, a1, a2, actuator=True, order=n),
        small_gain_actuator_lam_lo=small_gain(lp, k, a1, a2, lam=lam_lo, actuator=True,
                                              order=n),
        eq28_max_real_1_s=worst, eq28_worst_corner=corner,
        filter_order=n if isinstance(n, int) else 1,
        filter_lead_s=None if isinstance(n, int) else (n.tau_l_s, n.tau_f_s))
