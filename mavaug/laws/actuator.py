"""Nominal actuator model G(s) of Eq. 21, discretised from the real dt.

G(s) = 1 / (tau_n s + 1) * (1 - e^{-s t_s}) / (s t_s) * e^{-s t_d}

=========  ==========================================  ====
symbol     meaning                                     unit
=========  ==========================================  ====
tau_n      first-order actuator (motor) lag             s
t_s        sample period (the zero-order hold)          s
t_d        pure delay (transport + ESC)                 s
u          commanded torque                             N m
g          modelled torque acting on the body           N m
=========  ==========================================  ====

Discrete form: the input is held over each step (the zero-order hold), delayed by t_d (an integer
and a fractional number of the current steps, linearly interpolated in a short history), then
passed through the exact ZOH discretisation of the lag, x_{k+1} = phi x_k + (1 - phi) u_del,
phi = exp(-dt / tau_n). The state after a step depends only on earlier inputs, as for the real
actuator. Every channel is independent; the model is vectorised over ``n`` channels (three axes,
or six when one model carries both u_b and u_a) in plain floats.
"""

from __future__ import annotations

import math

#: history length of the delay line, in steps (t_d up to HISTORY - 2 steps)
HISTORY = 32


class ActuatorModel:
    """``n`` independent copies of G(s). ``step(u, dt)`` returns g at the end of the step."""

    __slots__ = ("lag_s", "delay_s", "n", "hist", "head", "x", "_dt", "_phi", "_n", "_frac")

    def __init__(self, lag_s: float, delay_s: float, n: int = 3):
        self.lag_s = float(lag_s)
        self.delay_s = float(delay_s)
        self.n = n
        self.reset()

    def reset(self, value=None) -> None:
        """Forget the history; the model sits in steady state at ``value`` (default zeros).

        Parameters
        ----------
        value : sequence of n float, optional
            The steady-state torque, N m (default zeros).
        """
        value = [0.0] * self.n if value is None else list(value)
        self.hist = [list(value) for _ in range(HISTORY)]
        self.head = 0
        self.x = list(value)
        self._dt = -1.0
        self._phi = 0.0
        self._n = 0
        self._frac = 0.0

    def _coeffs(self, dt_s: float) -> None:
        self._dt = dt_s
        self._phi = math.exp(-dt_s / self.lag_s) if self.lag_s > 0.0 else 0.0
        steps = min(self.delay_s / dt_s, HISTORY - 2.0)
        self._n = int(steps)
        self._frac = steps - self._n

    def coefficients(self, dt_s: float) -> tuple[float, int, float]:
        """(phi, whole delay steps, their fraction) of a step of ``dt_s`` (s), as step uses.

        Parameters
        ----------
        dt_s : float
            The step, s.

        Returns
        -------
        phi : float
            The lag's factor over the step, exp(-dt / lag) (0 without a lag).
        steps : int
            Whole steps of the delay.
        frac : float
            The delay's fraction of one step beyond them.
        """
        self._coeffs(dt_s)
        return self._phi, self._n, self._frac

    def step(self, u, dt_s: float) -> list[float]:
        """Advance one step with ``u`` (n values) held over it; return the modelled torque g.

        The returned list is the model's own state: copy it to keep it past the next step.

        Parameters
        ----------
        u : sequence of n float
            The commanded torque held over the step, N m.
        dt_s : float
            The step, s.

        Returns
        -------
        list of float
            g, the modelled applied torque at the end of the step (n values), N m.
        """
        if dt_s != self._dt:
            self._coeffs(dt_s)
        self.head = h = (self.head + 1) % HISTORY
        slot = self.hist[h]
        slot[:] = u
        a = self.hist[(h - self._n) % HISTORY]
        b = self.hist[(h - self._n - 1) % HISTORY]
        fr = self._frac
        phi = self._phi
        c = 1.0 - phi
        x = self.x
        if fr == 0.0:       # the delay is a whole number of steps: no interpolation
            for i in range(self.n):
                x[i] = phi * x[i] + c * a[i]
        else:
            for i in range(self.n):
                ai = a[i]
                x[i] = phi * x[i] + c * (ai + fr * (b[i] - ai))
        return x
