"""The paper's MRAC augmentation: direct, with an observer in place of the reference model.

The paper flies Table 1 with "a similar MRAC adaptive augmentation scheme" beside L1 and names it
direct, against the indirect L1; its reference model is an observer "placed where the
uncertainty lies". In the matched form of Eq. 16, with theta = (alpha1, alpha2, alpha3, sigma) /
lambda,

    d omega/dt = K0 (A0 omega + g_b) + K0 lambda (g_a + theta^T Phi),  Phi = (omega, g_b, f, 1),

the direct law adapts the controller's gains theta_hat themselves (no lambda_hat, no division by
it, no C(s)) and cancels with them:

    u_a = -(theta_omega omega + theta_ub u_b + theta_f f + theta_sigma)

The observer is the nominal closed loop, the baseline's own response, with an error injection L:

    d omega_hat/dt = K0 (A0 omega_hat + g_b + g_h) + L e,   e = omega_hat - omega,

so e measures how far the vehicle is from its nominal behaviour. g_h = G(s) (u_a,applied -
u_a,commanded) hedges what the augmenter did not let through (ramps, limits, disengaged): the
observer is told the part of the command that did not act, and the gains do not wind up on it.
With V = P e^2 + lambda |theta_hat - theta|^2 / Gamma the adaptive laws are those of Eqs. 33-35
and 37 with this regressor: d theta_hat/dt = Proj(theta_hat, -Gamma Phi e P B), B = K0, which
need only lambda > 0, not its value. u_b (not g_b) multiplies theta_ub in u_a, so the
cancellation reaches the body through the actuator together with the baseline's torque:
G(s) theta_ub u_b = theta_ub g_b.

L follows the paper's remark: L1's smaller sup e (0.04 against MRAC's 0.12 rad/s) is "due to
the fact that the matrix L was changed so to quicken the error dynamics", so the MRAC observer is
slower than L1's L = -50 (configs/mrac.toml gives the value and how it was chosen).

==============  ==========================================================  ============
symbol          meaning                                                     unit
==============  ==========================================================  ============
omega           measured body rate                                          rad/s
omega_hat       observer state                                              rad/s
e               omega_hat - omega                                           rad/s
K0, A0          nominal input gain 1 / I0 and nominal damping               1/(kg m^2),
                                                                            N m s/rad
L               observer gain (Hurwitz, < 0)                                1/s
P, PB           scalar Lyapunov solution of (K0 A0 + L); P K0               s, s/(kg m^2)
g_b, g_h        G(s) u_b and G(s) (u_a,applied - u_a,commanded)             N m
f               f(omega) = [q r, p r, p q]                                  rad^2/s^2
theta_omega     gain on omega (alpha1 / lambda)                             N m s/rad
theta_ub        gain on u_b (alpha2 / lambda)                               -
theta_f         gain on f (alpha3 / lambda; starts at -H0, as alpha3)       kg m^2
theta_sigma     constant term (sigma / lambda)                              N m
Gamma           adaptation gains, one per gain                              per gain
u_a             augmentation torque (clamped to the torque limit)           N m
==============  ==========================================================  ============

The law file's keys (:class:`MracSettings`): ``l_gain_x_act`` is L tau_act,
``[law.adaptation_x_act]`` theta_omega, theta_ub, theta_f, theta_sigma the gains' adaptation
bandwidths times tau_act (:mod:`mavaug.laws.settings`), and ``[law.bounds]``
theta_omega_1_s, theta_ub, theta_f_frac, theta_sigma_frac their normalised bounds (theta_f's
about -H0); :func:`mrac_params` converts them for the vehicle.
Discretisation as in :mod:`mavaug.laws.l1`: G(s) advanced with the inputs of step k-1, the
observer's linear part integrated exactly with its inputs at their trapezoidal mean, e_k formed,
the gains take a projected Euler step, u_a_k computed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from mavaug.laws.actuator import ActuatorModel
from mavaug.laws.projection import proj_step
from mavaug.laws.settings import (
    L_MAX_1_S,
    LawSettings,
    NominalModel,
    bandwidth,
    bound,
    check_bounds,
    nominal_model,
    on_bounds,
    param,
    per_axis,
    scaled,
)
from mavaug.laws.types import LawInput, LawOutput, Vec3

#: the direct law's gains, in the order of the regressor (omega, u_b, f, 1)
GAINS = ("theta_omega", "theta_ub", "theta_f", "theta_sigma")


@dataclass(frozen=True)
class MracAdaptation:
    """``[law.adaptation_x_act]``: each gain's adaptation bandwidth times the actuator's time
    scale, omega tau_act (the adaptation closes its loop through the motors, so it is stated
    against them).

    Gamma = 2 |a| omega^2 / (K0 x_ref)^2 per axis (:mod:`mavaug.laws.settings`), with x_ref
    1 rad/s for theta_omega, the torque limit for theta_ub, 1 rad^2/s^2 for theta_f and 1 N m
    for theta_sigma. 0 leaves the gain at its start value.
    """

    theta_omega: float = bandwidth(0.31)
    theta_ub: float = bandwidth(0.155)
    theta_f: float = bandwidth(0.0)
    theta_sigma: float = bandwidth(0.78)


@dataclass(frozen=True)
class MracBounds:
    """``[law.bounds]``: the projection bounds [lo, hi] of each gain, normalised."""

    #: theta_omega / I0, 1/s
    theta_omega_1_s: tuple[float, float] = bound((-5.0, 5.0))
    #: theta_ub, -
    theta_ub: tuple[float, float] = bound((-0.5, 0.5))
    #: (theta_f + H0) / I0: about its start value -H0, as a fraction of I0
    theta_f_frac: tuple[float, float] = bound((-1.0, 1.0))
    #: theta_sigma / u_max, a fraction of the torque limit
    theta_sigma_frac: tuple[float, float] = bound((-1.5, 1.5))

    def check(self) -> None:
        """lo < hi on each (SettingsError)."""
        check_bounds(self)


@dataclass(frozen=True)
class MracSettings(LawSettings):
    """The MRAC's ``[law]`` table: the observer, the adaptation, the bounds (vehicle-free)."""

    kind: str = param("mrac")
    #: observer gain L (Hurwitz: negative) times the actuator's time scale, L tau_act
    l_gain_x_act: float = param(-1.8, lo=-L_MAX_1_S, hi=0.0, hi_open=True)
    #: projection epsilon (where the projection starts)
    eps: float = param(0.9, lo=0.0, lo_open=True, hi=1.0e3)
    adaptation_x_act: MracAdaptation = field(default_factory=MracAdaptation)
    bounds: MracBounds = field(default_factory=MracBounds)



def x_ref(model: NominalModel) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """The regressor reference per gain (GAINS order) and axis: 1, u_max, 1, 1.

    Parameters
    ----------
    model : NominalModel
        The nominal model (its torque limit u_max, N m).

    Returns
    -------
    tuple of 4 Vec3
        The references, per gain: dimensionless or N m.
    """
    one = (1.0, 1.0, 1.0)
    return (one, model.torque_limit_nm, one, one)


@dataclass(frozen=True)
class MracParams:
    """Everything the step needs; derived once from the law and vehicle configs."""

    k0: Vec3                      # 1/I0, 1/(kg m^2)
    a0: Vec3                      # nominal damping, N m s/rad
    l_gain_1_s: float             # observer gain L (< 0), 1/s
    eps: float                    # projection tolerance
    gamma: tuple[Vec3, Vec3, Vec3, Vec3]            # Gamma per gain (GAINS order) and axis
    lo: tuple[Vec3, Vec3, Vec3, Vec3]               # lower bound per gain and axis
    hi: tuple[Vec3, Vec3, Vec3, Vec3]               # upper bound per gain and axis
    init: tuple[Vec3, Vec3, Vec3, Vec3]             # start value per gain and axis
    actuator_lag_s: float
    actuator_delay_s: float
    u_limit_nm: Vec3              # clamp of u_a, N m

    def __post_init__(self):
        # a Gamma given as one number holds on every axis
        object.__setattr__(self, "gamma", tuple(
            (float(g),) * 3 if isinstance(g, (int, float)) else tuple(g) for g in self.gamma))

    @property
    def pb(self) -> Vec3:
        """P B per axis, with P the scalar Lyapunov solution for Q = 1."""
        return tuple(k / (2.0 * -(k * a + self.l_gain_1_s)) for k, a in zip(self.k0, self.a0))

    @property
    def pole_1_s(self) -> Vec3:
        """K0 A0 + L per axis, 1/s: the predictor's pole (its step is exp(pole dt))."""
        return tuple(k * a + self.l_gain_1_s for k, a in zip(self.k0, self.a0))


def mrac_params(law: MracSettings, vehicle) -> MracParams:
    """Derive :class:`MracParams` (SI units, per axis) from the law's settings and a vehicle.

    As :func:`mavaug.laws.l1.l1_params` does: the nominal model with the settings' overrides,
    L = l_gain_x_act / tau_act and Gamma per axis from each bandwidth omega = x_act / tau_act
    (:func:`x_ref`), the bounds scaled by I0 (theta_omega,
    theta_f) and the torque limit (theta_sigma); theta_f starts at -H0, the others at 0.

    Parameters
    ----------
    law : MracSettings
        The law file's settings (bandwidths as multiples of 1 / tau_act, bounds as fractions).
    vehicle : VehicleConfig
        The nominal vehicle (duck-typed): inertia, damping, actuator model, torque limits.

    Returns
    -------
    MracParams
        K0 (1/(kg m^2)), A0 (N m s/rad), L (1/s), Gamma, the bounds and initial estimates per
        axis, the actuator lag and delay (s) and the u_a limit (N m).
    """
    m = nominal_model(law, vehicle)
    a3_nom = tuple(-h for h in m.h0_kg_m2)
    b = law.bounds
    w = law.adaptation_x_act
    per_s = 1.0 / m.actuator_time_s
    l_gain = law.l_gain_x_act * per_s
    inertia = m.inertia_kg_m2
    bounds = [scaled(b.theta_omega_1_s, inertia), scaled(b.theta_ub, (1.0, 1.0, 1.0)),
              scaled(b.theta_f_frac, inertia, a3_nom),
              scaled(b.theta_sigma_frac, m.torque_limit_nm)]
    gamma = tuple(per_axis(bw * per_s, m, l_gain, ref) for bw, ref in zip(
        (w.theta_omega, w.theta_ub, w.theta_f, w.theta_sigma), x_ref(m)))
    init = [(0.0,) * 3, (0.0,) * 3, a3_nom, (0.0,) * 3]
    init = on_bounds(init, bounds)
    return MracParams(
        k0=m.k0, a0=m.damping_nm_s_rad, l_gain_1_s=l_gain, eps=law.eps,
        gamma=gamma, lo=tuple(bd[0] for bd in bounds), hi=tuple(bd[1] for bd in bounds),
        init=tuple(init), actuator_lag_s=m.lag_s, actuator_delay_s=m.delay_s,
        u_limit_nm=tuple(vehicle.torque_limit_nm))


class MracState:
    """Mutable state of one law instance (three axes, plain floats), owned by the law."""

    __slots__ = ("omega_hat", "theta", "u_cmd", "omega_prev", "u_b_prev", "g_b", "g_h",
                 "e", "act", "started", "_dt", "_phi")

    def __init__(self, p: MracParams):
        self.theta = [list(v) for v in p.init]      # theta[j][i]: gain j, axis i
        self.omega_hat = [0.0, 0.0, 0.0]
        self.u_cmd = [0.0, 0.0, 0.0]
        self.omega_prev = [0.0, 0.0, 0.0]
        self.u_b_prev = [0.0, 0.0, 0.0]
        self.g_b = [0.0, 0.0, 0.0]
        self.g_h = [0.0, 0.0, 0.0]
        self.e = [0.0, 0.0, 0.0]
        # one G(s) for six channels: u_b on 0..2, the hedge on 3..5
        self.act = ActuatorModel(p.actuator_lag_s, p.actuator_delay_s, n=6)
        self.started = False
        self._dt = -1.0
        self._phi = [(0.0, 0.0)] * 3


class MracObserverLaw:
    """The paper's direct MRAC with an observer as reference model (module docstring).

    Parameters
    ----------
    params : MracParams
        The derived parameters (:func:`mrac_params`).
    """

    kind = "mrac"

    #: what the chatter guard tells a user to lower when this law chatters
    chatter_hint = "law.adaptation_x_act (theta_sigma first)"
    #: the settings class of the law file's ``[law]`` table
    settings = MracSettings

    @classmethod
    def from_config(cls, law_config: MracSettings, vehicle) -> MracObserverLaw:
        """The registry's factory: the law of ``law_config`` (an MracSettings) for ``vehicle``.

        Parameters
        ----------
        law_config : MracSettings
            The law file's ``[law]`` table.
        vehicle : VehicleConfig
            The nominal vehicle (inertia, damping, actuator model, torque limits in N m).

        Returns
        -------
        MracObserverLaw
            The law in its safe state.
        """
        return cls(mrac_params(law_config, vehicle))

    def __init__(self, params: MracParams):
        self.p = params
        self._pb = params.pb
        self._a = tuple(k * a + params.l_gain_1_s for k, a in zip(params.k0, params.a0))
        self.reset()

    def reset(self) -> None:
        """Go to the safe state: gains at their start values, u_a = 0."""
        self.state = MracState(self.p)

    def step(self, inp: LawInput, dt_s: float) -> LawOutput:
        """Advance one control step of ``dt_s`` (s) and return u_a (N m).

        ``inp.u_a_applied_nm`` is the augmentation torque actually applied over the previous
        step; its difference from the previous command is the hedge g_h.

        Parameters
        ----------
        inp : LawInput
            omega (rad/s), u_b (N m) and the u_a applied over the previous step (N m).
        dt_s : float
            The real time since the previous step, s.

        Returns
        -------
        LawOutput
            u_a (roll, pitch, yaw), N m, finite.
        """
        s = self.state
        p = self.p
        w = inp.omega_rad_s
        ub = inp.u_b_nm
        ua_app = inp.u_a_applied_nm
        f = (w[1] * w[2], w[0] * w[2], w[0] * w[1])
        if not s.started:
            # first sample: the observer starts on the measurement, the actuator at rest on u_b
            s.started = True
            s.omega_hat[:] = w
            s.act.reset((ub[0], ub[1], ub[2], 0.0, 0.0, 0.0))
            s.g_b[:] = ub
            s.omega_prev[:] = w
            s.u_b_prev[:] = ub
        if dt_s != s._dt:
            s._dt = dt_s
            s._phi = [(math.exp(a * dt_s), (math.exp(a * dt_s) - 1.0) / a) for a in self._a]
        gb_old, gh_old = s.g_b, s.g_h
        ubp, uc = s.u_b_prev, s.u_cmd
        g6 = s.act.step((ubp[0], ubp[1], ubp[2], ua_app[0] - uc[0], ua_app[1] - uc[1],
                         ua_app[2] - uc[2]), dt_s)
        s.g_b = gb = g6[0:3]
        s.g_h = gh = g6[3:6]
        lgain = p.l_gain_1_s
        wh, wp, e = s.omega_hat, s.omega_prev, s.e
        t_w, t_u, t_f, t_s = s.theta
        lo, hi, eps = p.lo, p.hi, p.eps
        gam = p.gamma
        out = [0.0, 0.0, 0.0]
        for i in range(3):
            k0 = p.k0[i]
            g_w, g_u, g_f, g_s = gam[0][i], gam[1][i], gam[2][i], gam[3][i]
            wi, fi = w[i], f[i]
            # observer over [k-1, k]: d wh = a wh + c, c held at the mean (exact step)
            wm = 0.5 * (wp[i] + wi)
            c = k0 * (0.5 * (gb_old[i] + gb[i]) + 0.5 * (gh_old[i] + gh[i])) - lgain * wm
            phi, psi = s._phi[i]
            whi = phi * wh[i] + psi * c
            wh[i] = whi
            ei = whi - wi
            e[i] = ei
            g = -ei * self._pb[i]   # -e P B
            t_w[i] = proj_step(t_w[i], g_w * wi * g, dt_s, lo[0][i], hi[0][i], eps)
            t_u[i] = proj_step(t_u[i], g_u * gb[i] * g, dt_s, lo[1][i], hi[1][i], eps)
            if g_f:
                t_f[i] = proj_step(t_f[i], g_f * fi * g, dt_s, lo[2][i], hi[2][i], eps)
            t_s[i] = proj_step(t_s[i], g_s * g, dt_s, lo[3][i], hi[3][i], eps)
            ua = -(t_w[i] * wi + t_u[i] * ub[i] + t_f[i] * fi + t_s[i])
            if ua != ua:  # NaN from a degenerate input: the safe value
                ua = 0.0
            lim = p.u_limit_nm[i]
            ua = lim if ua > lim else (-lim if ua < -lim else ua)
            uc[i] = ua
            out[i] = ua
        wp[:] = w
        s.u_b_prev[:] = ub
        return LawOutput(u_a_nm=(out[0], out[1], out[2]))

    def state_ok(self, limit: float) -> bool:
        """True when the observer is finite and at most ``limit`` in magnitude (the gains stay
        inside their bounds by proj_step; u_a is clamped and NaN-guarded in the step).

        Parameters
        ----------
        limit : float
            The largest magnitude allowed (the augmenter's ``explode_limit``).

        Returns
        -------
        bool
            False makes the augmenter reset the law and latch a fault.
        """
        a, b, c = self.state.omega_hat
        return -limit <= a <= limit and -limit <= b <= limit and -limit <= c <= limit

    def bounds(self) -> dict[str, tuple[Vec3, Vec3]]:
        """Each gain's projection bound (lo, hi) per axis, in its SI unit.

        Returns
        -------
        dict of str to (Vec3, Vec3)
            Gain name -> (lo, hi) per axis.
        """
        return {name: (self.p.lo[j], self.p.hi[j]) for j, name in enumerate(GAINS)}

    def estimates(self) -> dict[str, Vec3]:
        """The gains, the observer state and its error per axis.

        Returns
        -------
        dict of str to Vec3
            Each gain of ``GAINS`` (SI units, the module docstring's table), ``omega_hat``
            (the observer, rad/s) and ``e`` (its error, rad/s), per axis.
        """
        s = self.state
        d = {name: tuple(v) for name, v in zip(GAINS, s.theta)}
        d["omega_hat"] = tuple(s.omega_hat)
        d["e"] = tuple(s.e)
        return d
