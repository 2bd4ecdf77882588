"""The rate-loop model of one axis, simulated exactly on a uniform grid.

    d omega / dt = b g(t) + a omega(t),    g = G(s) u,   G(s) = e^{-s T} / (tau s + 1)

=========  ================================================================  =============
symbol     meaning                                                           unit
=========  ================================================================  =============
u          torque demand normalised by the torque limit, held over a sample  -
g          the torque acting, u through the actuator (lag tau, delay T)      -
omega      body rate of the axis                                             rad/s
b          control effectiveness: torque_limit / inertia                     rad/s^2
a          damping over inertia (negative is dissipative)                    1/s
tau        first-order actuator lag                                          s
T          pure delay between the demand and the actuator                    s
=========  ================================================================  =============

The input is held over each sample period (the zero-order hold, as a flight controller holds its
output), and the delay T = (d + f) dt splits every period into a part f dt that still sees
u[k - d - 1] and a part (1 - f) dt that sees u[k - d]. The two-state system x = (omega, g),
x' = A x + B u(t - T), is integrated exactly over both parts (in closed form: A is upper
triangular), which gives a discrete transfer function run with ``scipy.signal.lfilter``:
no approximation beyond the held input. As in :mod:`mavaug.laws.actuator` and
:mod:`mavaug.analysis.linear`, T is the delay on top of the hold, so it is the vehicle file's
``input_delay_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter, ss2tf

#: a lag below this is taken as none (g = the delayed u)
_TAU_NONE_S = 1.0e-6


@dataclass(frozen=True)
class RateModel:
    """One axis's parameters (symbols and units in the module docstring)."""

    b: float
    a: float
    tau_s: float
    delay_s: float

    def frequency_response(self, f_hz) -> np.ndarray:
        """Continuous H(j 2 pi f) = b e^{-j w T} / ((tau j w + 1)(j w - a)), rad/s per unit u.

        Parameters
        ----------
        f_hz : array_like
            Frequencies, Hz (> 0).

        Returns
        -------
        numpy.ndarray of complex
            H at each frequency, rad/s per unit u.
        """
        s = 2j * np.pi * np.asarray(f_hz, float)
        return self.b * np.exp(-s * self.delay_s) / ((self.tau_s * s + 1.0) * (s - self.a))


def _phi1(x: float) -> float:
    """(e^x - 1) / x, 1 at 0."""
    return math.expm1(x) / x if abs(x) > 1e-12 else 1.0 + 0.5 * x


def _zoh(model: RateModel, h_s: float):
    """Exact step of x = (omega, g) over ``h_s`` with the input v held: (Phi, Gamma), in closed
    form (A is upper triangular: the lag feeds the rigid body)."""
    a, b = model.a, model.b
    e_a = math.exp(a * h_s)
    i0 = h_s * _phi1(a * h_s)                   # int_0^h e^{a (h - s)} ds
    if model.tau_s <= _TAU_NONE_S:
        return np.array([[e_a]]), np.array([b * i0])
    inv = 1.0 / model.tau_s
    e_g = math.exp(-h_s * inv)
    i1 = e_a * h_s * _phi1(-(a + inv) * h_s)     # int_0^h e^{a (h - s)} e^{-s / tau} ds
    phi = np.array([[e_a, b * i1], [0.0, e_g]])
    gam = np.array([b * (i0 - i1), 1.0 - e_g])
    return phi, gam


def discrete_tf(model: RateModel, dt_s: float):
    """The exact discrete transfer function from u[k] to omega[k] (held input, fractional delay).

    Parameters
    ----------
    model : RateModel
        b, a, tau, T.
    dt_s : float
        Sample period, s.

    Returns
    -------
    num, den : numpy.ndarray
        ``lfilter`` coefficients in powers of z^-1, the whole delay included.
    """
    d_float = max(0.0, model.delay_s) / dt_s
    d = int(np.floor(d_float + 1e-12))
    f = d_float - d
    phi1, gam1 = _zoh(model, f * dt_s)
    phi2, gam2 = _zoh(model, (1.0 - f) * dt_s)
    n = phi1.shape[0]
    phi = phi2 @ phi1
    gam_prev = phi2 @ gam1          # the part of the period still on u[k - d - 1]
    # state z = (x, v[k-1]) with v = u delayed by d steps: z+ = F z + G v[k]
    big_f = np.zeros((n + 1, n + 1))
    big_f[:n, :n] = phi
    big_f[:n, n] = gam_prev
    big_g = np.zeros(n + 1)
    big_g[:n] = gam2
    big_g[n] = 1.0
    big_c = np.zeros((1, n + 1))
    big_c[0, 0] = 1.0
    num, den = ss2tf(big_f, big_g[:, None], big_c, np.zeros((1, 1)))
    num = np.atleast_1d(np.squeeze(num))
    num[np.abs(num) < 1e-300] = 0.0
    return np.concatenate([np.zeros(d), num]), np.atleast_1d(den)


def simulate(model: RateModel, u, dt_s: float) -> np.ndarray:
    """omega[k] from the input alone, the model started at rest.

    Parameters
    ----------
    model : RateModel
        The axis's parameters.
    u : array_like, shape (n,)
        Normalised torque demand, held over each sample.
    dt_s : float
        Sample period, s.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The simulated rate, rad/s.
    """
    num, den = discrete_tf(model, dt_s)
    return lfilter(num, den, np.asarray(u, float))
