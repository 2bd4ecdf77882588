"""An exact rigid-body plant that closes the loop around one law, for the pinned-law tests.

The plant is Euler's equations with a linear damping, an input gain and a constant torque, per
body axis i (roll, pitch, yaw):

    I_i d(omega_i)/dt = (I_j - I_k) omega_j omega_k + A_i omega_i + b_b,i u_b,i + b_a,i u_a,i + d_i

=========  ===========================================================  ============
symbol     meaning                                                      unit
=========  ===========================================================  ============
I          true principal inertia                                       kg m^2
A          true damping                                                 N m s/rad
b_b, b_a   true gain of the baseline's and the augmentation's torque    -
d          constant disturbance torque (from ``d_on_s`` on)             N m
u_b        baseline torque, a rate P loop  kp (omega_r(t) - omega)      N m
u_a        the applied augmentation torque: the law's plus a probe      N m
omega_r    reference rate: a sum of sines per axis                      rad/s
dt         control period; the torques are held over it (zero-order)   s
=========  ===========================================================  ============

The law is given the nominal model (I0, A0) in its :class:`L1Params` and no actuator model
(lag 0, delay 0: its G(s) is the one-step hold the plant applies), so the only uncertainty is the
one a case puts into the true values. In closed loop u_a follows u_b through C(s), so g_a and
g_b are nearly collinear and lambda cannot be told from alpha2; a case that needs both adds a
known probe (sums of sines) to the applied u_a, and the law is told the u_a applied, probe
included, as the Law protocol says (``u_a_applied_nm``). Integration: classical RK4, one step
per control period (the plant's fastest mode, kp / I = 5 1/s, is slow against 1 kHz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mavaug.laws import L1Law, L1Params, LawInput

I0 = (0.1, 0.1, 0.18)          # nominal inertia, kg m^2 (configs/vehicle.toml)
A0 = (-0.02, -0.02, -0.02)     # nominal damping, N m s/rad
KP = (0.5, 0.5, 0.9)           # baseline rate P gain, N m s/rad (bandwidth kp / I = 5 1/s)
DT_S = 0.001                   # control period, s


@dataclass(frozen=True)
class Plant:
    """True vehicle of one case (see the module docstring)."""

    inertia_kg_m2: tuple = I0
    damping_nm_s_rad: tuple = A0
    b_b: tuple = (1.0, 1.0, 1.0)
    b_a: tuple = (1.0, 1.0, 1.0)
    d_nm: tuple = (0.0, 0.0, 0.0)
    d_on_s: float = 0.0
    # reference: per axis a list of (amplitude rad/s, angular frequency rad/s)
    ref: tuple = ((), ((0.6, 1.3), (0.4, 3.7), (0.3, 7.9)), ())
    # probe: per axis (amplitude N m, angular frequency rad/s) added to the applied u_a
    probe: tuple = ((), (), ())


def params(*, k_filter_1_s: float = 20.0, gamma=(2000.0, 2000.0, 0.0, 2000.0, 2e5),
           lam0: float = 1.0, direct: bool = False, l_gain_1_s: float = -50.0) -> L1Params:
    """L1Params for the nominal model I0, A0: the bounds of configs/l1.toml, no actuator model.

    ``gamma`` is Gamma_1..5 (alpha1, alpha2, alpha3, lambda, sigma); ``lam0`` the start (and,
    with Gamma_4 = 0, the fixed value) of lambda.
    """
    a3 = (I0[1] - I0[2], I0[2] - I0[0], I0[0] - I0[1])   # -H0, Eq. 14
    z = (0.0, 0.0, 0.0)
    lo = ((-0.5,) * 3, (-0.5,) * 3, tuple(a - 0.1 for a in a3), (0.1,) * 3, (-3.0,) * 3)
    hi = ((0.5,) * 3, (0.5,) * 3, tuple(a + 0.1 for a in a3), (2.0,) * 3, (3.0,) * 3)
    return L1Params(k0=tuple(1.0 / i for i in I0), a0=A0, l_gain_1_s=l_gain_1_s,
                    k_filter_1_s=k_filter_1_s, eps=0.9, gamma=tuple(gamma), lo=lo, hi=hi,
                    init=(z, z, a3, (lam0,) * 3, z), actuator_lag_s=0.0, actuator_delay_s=0.0,
                    u_limit_nm=(5.0, 5.0, 5.0), direct=direct)


@dataclass
class History:
    """What a closed-loop run recorded, one row per control step."""

    t_s: np.ndarray
    omega_rad_s: np.ndarray
    u_a_nm: np.ndarray
    u_b_nm: np.ndarray
    est: dict = field(default_factory=dict)   # estimate name -> (n, 3)

    def settle_s(self, name: str, axis: int, target: float, tol: float) -> float:
        """First time after which estimate ``name`` stays within ``tol`` of ``target``
        (inf if it is outside at the end)."""
        err = np.abs(self.est[name][:, axis] - target)
        out = np.flatnonzero(err > tol)
        if out.size == 0:
            return float(self.t_s[0])
        if out[-1] == err.size - 1:
            return math.inf
        return float(self.t_s[out[-1] + 1])


def _rhs(p: Plant, w, tau):
    ix, iy, iz = p.inertia_kg_m2
    a = p.damping_nm_s_rad
    return ((tau[0] + (iy - iz) * w[1] * w[2] + a[0] * w[0]) / ix,
            (tau[1] + (iz - ix) * w[0] * w[2] + a[1] * w[1]) / iy,
            (tau[2] + (ix - iy) * w[0] * w[1] + a[2] * w[2]) / iz)


def _rk4(p: Plant, w, tau, h):
    k1 = _rhs(p, w, tau)
    k2 = _rhs(p, [w[i] + 0.5 * h * k1[i] for i in range(3)], tau)
    k3 = _rhs(p, [w[i] + 0.5 * h * k2[i] for i in range(3)], tau)
    k4 = _rhs(p, [w[i] + h * k3[i] for i in range(3)], tau)
    return [w[i] + h / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(3)]


class _Trace:
    """The per-step records of a drive of ``law`` over ``n`` steps of ``dt_s``."""

    def __init__(self, law, n: int, dt_s: float):
        self.law = law
        self.t = np.arange(n) * dt_s
        self.om, self.ua, self.ub = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        self.est = {k: np.empty((n, 3)) for k in law.estimates()}

    def add(self, k: int, w, ub, ua) -> None:
        self.om[k], self.ub[k], self.ua[k] = w, ub, ua
        for name, v in self.law.estimates().items():
            self.est[name][k] = v

    def history(self) -> History:
        return History(self.t, self.om, self.ua, self.ub, self.est)


def run(law, plant: Plant, t_end_s: float, dt_s: float = DT_S) -> History:
    """Close the loop of ``law`` (any Law) around ``plant`` for ``t_end_s`` seconds."""
    n = int(round(t_end_s / dt_s))
    tr = _Trace(law, n, dt_s)
    w = [0.0, 0.0, 0.0]
    ua_prev = (0.0, 0.0, 0.0)
    for k in range(n):
        tk = k * dt_s
        ref = [sum(a * math.sin(f * tk) for a, f in axis_ref) for axis_ref in plant.ref]
        ub = tuple(KP[i] * (ref[i] - w[i]) for i in range(3))
        ua = law.step(LawInput(tuple(w), ub, ua_prev), dt_s).u_a_nm
        ua = tuple(ua[i] + sum(a * math.sin(f * tk) for a, f in plant.probe[i])
                   for i in range(3))
        tr.add(k, w, ub, ua)
        d = plant.d_nm if tk >= plant.d_on_s else (0.0, 0.0, 0.0)
        tau = [plant.b_b[i] * ub[i] + plant.b_a[i] * ua[i] + d[i] for i in range(3)]
        w = _rk4(plant, w, tau, dt_s)
        ua_prev = ua
    return tr.history()


def open_loop(law, t_end_s: float, dt_s: float = DT_S) -> History:
    """Drive ``law`` with a fixed input sequence (omega, u_b sums of sines, u_a applied 0): the
    estimates then depend on the inputs only, not on the law's own output."""
    n = int(round(t_end_s / dt_s))
    tr = _Trace(law, n, dt_s)
    for k in range(n):
        tk = k * dt_s
        w = (0.0, 0.5 * math.sin(2.1 * tk) + 0.2 * math.sin(9.0 * tk), 0.0)
        ub = (0.0, 0.3 * math.cos(1.7 * tk) - 0.1 * math.sin(6.3 * tk), 0.0)
        ua = law.step(LawInput(w, ub, (0.0, 0.0, 0.0)), dt_s).u_a_nm
        tr.add(k, w, ub, ua)
    return tr.history()


def l1(**kw) -> L1Law:
    """An L1 law (``direct=True``: its direct form, no C(s)) on the nominal model; keywords as
    :func:`params`."""
    return L1Law(params(**kw))
