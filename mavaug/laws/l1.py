"""L1 adaptive augmentation (Sec. 4); the predictor and adaptive laws it shares with MRAC.

Per axis i (all matrices of the paper are diagonal here: K0, A0, L, and the estimates are per
axis, so P and P B are diagonal):

==============  ==========================================================  ============
symbol          meaning                                                     unit
==============  ==========================================================  ============
omega           measured body rate                                          rad/s
omega_hat       predictor state (Eq. 29)                                    rad/s
e               omega_hat - omega (Eq. 30)                                  rad/s
K0              nominal input gain 1 / I0                                   1/(kg m^2)
A0              nominal damping                                             N m s/rad
L               predictor gain (Hurwitz, < 0)                               1/s
P               Lyapunov solution of (K0 A0 + L) P + P (K0 A0 + L) = -1     s
PB              P K0                                                        s/(kg m^2)
g_b, g_a        G(s) u_b, G(s) u_a: the nominal actuator model of Eq. 21    N m
f               f(omega) = [q r, p r, p q] (Eq. 4)                          rad^2/s^2
alpha1          uncertain damping                                           N m s/rad
alpha2          uncertain gain on the baseline command                      -
alpha3          uncertain gyroscopic coefficient (nominal -H0, Eq. 14)      kg m^2
lam             uncertain input gain lambda                                 -
sigma           lumped disturbance sigma~ (Eq. 15)                          N m
Gamma_j         adaptation gains (Eqs. 33-37)                               per estimate
K               L1 filter gain, C(s) = K F D / (1 + K F D), D = 1/s         1/s
u_a             augmentation torque                                         N m
==============  ==========================================================  ============

Predictor (Eq. 29):
  d omega_hat/dt = K0 (A0 omega_hat + g_b) + K0 (alpha1 omega + alpha2 g_b + lam g_a + sigma
                   + alpha3 f) + L e
The paper writes lam u_a; we feed the predictor g_a = G(s) u_a, the augmentation torque through
the same nominal actuator model as u_b, so the predictor sees what the motors do (docs/DESIGN.md
§5: feed it the input actually applied). Adaptive laws (Eqs. 33-37): d theta/dt = Proj(theta,
-Gamma x e P B) with regressor x = omega, g_b, f, g_a, 1. Control (Eq. 32), L1:
  d u_a/dt = -K eta,  eta = alpha1 omega + alpha2 g_b + lam u_a + sigma + alpha3 f
discretised exactly for the step (eta is affine in u_a): u_a -> u* + (u_a - u*) exp(-K lam dt),
u* = -(eta - lam u_a) / lam. The direct form (``L1Params.direct``, not registered: the tests
and the campaign core use it to show what C(s) does): u_a = u* at once, the L1 predictor with
certainty-equivalence cancellation and no filter. The paper's MRAC is
:mod:`mavaug.laws.mrac_observer`.

``filter_order = 2`` (L1Settings; default 1, the paper's C(s)) filters u* through two equal
first-order stages instead: C(s) = (K lam)^2 / (s + K lam)^2, strictly proper of relative degree
2 with C(0) = 1, as L1 theory allows (docs/PARETO.md). With u* and lam held over the step it is
discretised exactly: with r = K lam dt, z1 = u_f - u*, z2 = u_a - u*,
  u_a -> u* + exp(-r) (z2 + r z1),   u_f -> u* + exp(-r) z1,
and both stages are clamped at the torque limit (the anti-windup of the first-order filter,
applied to each state).

``filter_shape = "lead"`` shapes the first-order filter with the actuator model instead:
  C(s) = K lam (tau_l s + 1) / ((s + K lam)(tau_f s + 1)),   C(0) = 1, relative degree 1,
tau_l = filter_lead_x_act tau_act (the zero on the actuator's time scale: G(s) C(s) is then
close to the paper's C(s) with less phase lag), tau_f = filter_tau_f_x_act tau_act (the pole
that keeps it strictly proper). It is the paper's stage v = u_f followed by the lead-lag
(tau_l s + 1) / (tau_f s + 1) written as u_a = rho v + (1 - rho) w, w = v / (tau_f s + 1),
rho = tau_l / tau_f, and discretised exactly with u* and lam held: with a = K lam, b = 1 / tau_f,
  v -> u* + e^{-a dt} (v - u*),
  w -> u* + e^{-b dt} (w - u*) + (v - u*) b (e^{-a dt} - e^{-b dt}) / (b - a)
(the last factor as dt e^{-a dt} (1 - e^{-x}) / x, x = (b - a) dt, continuous through a = b);
v and w are clamped at the torque limit (docs/PARETO.md).

Discretisation from the real dt: the predictor's linear part is integrated exactly over the step
(exp((K0 A0 + L) dt)), with its inputs (omega, f, g_b, g_a) held at their trapezoidal mean
over the step, which keeps the step second-order accurate: a first-order hold of omega alone
leaves an L * d(omega)/dt * dt / 2 error that the adaptation would read as uncertainty; the
estimates take a projected Euler step with a final clamp (see projection.py). Order within a step k:
actuator models advanced with the inputs of step k-1, predictor propagated k-1 -> k, e_k formed,
estimates updated, u_a_k computed.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from mavaug.laws.actuator import ActuatorModel
from mavaug.laws.projection import proj_step
from mavaug.laws.settings import (
    K_MAX_1_S,
    L_MAX_1_S,
    LawSettings,
    NominalModel,
    SettingsError,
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

ESTIMATES = ("alpha1", "alpha2", "alpha3", "lam", "sigma")


@dataclass(frozen=True)
class L1Adaptation:
    """``[law.adaptation_x_tick]``: each estimate's adaptation bandwidth times the tick period,
    omega_j dt (rad per tick; Eqs. 33-37).

    Gamma_j = 2 |a| omega_j^2 / (K0 x_ref)^2 per axis (:mod:`mavaug.laws.settings`), with x_ref
    1 rad/s for alpha1, the torque limit for alpha2 and lambda, 1 rad^2/s^2 for alpha3 and 1 N m
    for sigma. 0 leaves the estimate at its start value.
    """

    alpha1: float = bandwidth(0.0892643685355)
    alpha2: float = bandwidth(0.178528737071)
    alpha3: float = bandwidth(0.0)
    lam: float = bandwidth(0.178528737071)
    sigma: float = bandwidth(0.892643685355)


@dataclass(frozen=True)
class L1Bounds:
    """``[law.bounds]``: the projection bounds [lo, hi] of each estimate, normalised."""

    #: alpha1 / I0 (a damping rate), 1/s
    alpha1_1_s: tuple[float, float] = bound((-1.0, 1.0))
    #: alpha2, -
    alpha2: tuple[float, float] = bound((-0.5, 0.5))
    #: (alpha3 + H0) / I0: about its nominal value -H0 (Eq. 14), as a fraction of I0
    alpha3_frac: tuple[float, float] = bound((-1.0, 1.0))
    #: lambda, -; the lower end must be positive
    lam: tuple[float, float] = bound((0.1, 2.0))
    #: sigma / u_max, a fraction of the torque limit
    sigma_frac: tuple[float, float] = bound((-1.5, 1.5))

    def check(self) -> None:
        """lo < hi on each, and lambda's lower end positive (SettingsError)."""
        check_bounds(self)
        if self.lam[0] <= 0.0:
            raise SettingsError("lam", list(self.lam),
                                "lambda must stay positive: lower bound > 0")


@dataclass(frozen=True)
class L1Settings(LawSettings):
    """The L1 law's ``[law]`` table: the filter, the predictor, the adaptation, the bounds.

    Nothing here depends on the vehicle: :func:`l1_params` converts it with the nominal model.
    """

    #: L1 filter gain K in C(s) = K F D / (1 + K F D), D = 1/s (Eqs. 19-20, 32), times the
    #: actuator's time scale: K tau_act (:class:`~mavaug.laws.settings.NominalModel`)
    k_filter_x_act: float = param(0.37, lo=0.0, lo_open=True, hi=K_MAX_1_S)
    #: predictor gain L = diag(l), Hurwitz: negative, 1/s (Eq. 29)
    l_gain_1_s: float = param(-50.0, lo=-L_MAX_1_S, hi=0.0, hi_open=True)
    #: projection epsilon (where the projection starts)
    eps: float = param(0.9, lo=0.0, lo_open=True, hi=1.0e3)
    adaptation_x_tick: L1Adaptation = field(default_factory=L1Adaptation)
    bounds: L1Bounds = field(default_factory=L1Bounds)
    #: order of C(s): 1 = K lam / (s + K lam) (the paper's), 2 = (K lam)^2 / (s + K lam)^2
    #: (two equal stages; docs/PARETO.md). Not in the compiled campaign core (refused there).
    filter_order: int = param(1, lo=1, hi=2)
    #: shape of C(s): "poles", filter_order equal real poles (above); "lead", the paper's
    #: first-order filter shaped with the actuator model, K lam (tau_l s + 1) / ((s + K lam)
    #: (tau_f s + 1)) (order 1 only; module docstring, docs/PARETO.md)
    filter_shape: str = param("poles", choices=("poles", "lead"))
    #: the lead's zero tau_l (s), a fraction of tau_act ("lead" only; 0 = no lead)
    filter_lead_x_act: float = param(1.0, lo=0.0, hi=10.0)
    #: the lead's pole tau_f (s), a fraction of tau_act ("lead" only): C(s) strictly proper
    filter_tau_f_x_act: float = param(0.25, lo=0.0, lo_open=True, hi=10.0)


def with_filter_k(settings: L1Settings, vehicle, k_1_s: float) -> L1Settings:
    """``settings`` with the filter gain K = ``k_1_s`` (1/s) on ``vehicle``: k_filter_x_act =
    K tau_act of the vehicle's nominal model (a sweep over K in the vehicle's units).

    Parameters
    ----------
    settings : L1Settings
        The law's settings.
    vehicle : VehicleConfig
        The nominal vehicle (its actuator time tau_act, unless the settings override it).
    k_1_s : float
        The filter gain K, 1/s.

    Returns
    -------
    L1Settings
        The same settings with ``k_filter_x_act`` = K tau_act.
    """
    tau = nominal_model(settings, vehicle).actuator_time_s
    return dataclasses.replace(settings, k_filter_x_act=k_1_s * tau)


def x_ref(model: NominalModel) -> tuple[Vec3, Vec3, Vec3, Vec3, Vec3]:
    """The regressor reference per estimate (ESTIMATES order) and axis: 1, u_max, 1, u_max, 1.

    Parameters
    ----------
    model : NominalModel
        The nominal model (its torque limit u_max, N m).

    Returns
    -------
    tuple of 5 Vec3
        The references, per estimate: dimensionless or N m.
    """
    one = (1.0, 1.0, 1.0)
    u = model.torque_limit_nm
    return (one, u, one, u, one)


@dataclass(frozen=True)
class L1Params:
    """Everything the step needs; derived once from the law and vehicle configs."""

    k0: Vec3                      # 1/I0, 1/(kg m^2)
    a0: Vec3                      # nominal damping, N m s/rad
    l_gain_1_s: float             # predictor gain L (< 0)
    k_filter_1_s: float           # L1 filter gain K
    eps: float                    # projection tolerance
    gamma: tuple[Vec3, Vec3, Vec3, Vec3, Vec3]        # Gamma_1..5 in ESTIMATES order, per axis
    lo: tuple[Vec3, Vec3, Vec3, Vec3, Vec3]           # lower bound per estimate and axis
    hi: tuple[Vec3, Vec3, Vec3, Vec3, Vec3]           # upper bound per estimate and axis
    init: tuple[Vec3, Vec3, Vec3, Vec3, Vec3]         # initial (safe) value per estimate and axis
    actuator_lag_s: float
    actuator_delay_s: float
    u_limit_nm: Vec3              # clamp on the filter state (anti-windup), N m
    direct: bool                  # True = the direct form (u_a = u*, no C(s) filter)
    filter_order: int = 1         # 1: C = K lam / (s + K lam); 2: its square (module docstring)
    tau_lead_s: float = 0.0       # the lead's zero tau_l, s ("lead" shape)
    tau_f_s: float = 0.0          # the lead's pole tau_f, s; 0 = no lead (the other shapes)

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


def l1_params(law: L1Settings, vehicle, direct: bool = False) -> L1Params:
    """Derive :class:`L1Params` (SI units, per axis) from the law's settings and a vehicle.

    The nominal model is the vehicle's with the settings' overrides
    (:func:`mavaug.laws.settings.nominal_model`). Each adaptation bandwidth (omega dt) becomes
    Gamma per axis at the nominal tick (:func:`x_ref`), the filter K = k_filter_x_act / tau_act;
    the bounds are scaled by I0 (alpha1, alpha3) and by the torque limit
    (sigma). alpha3 starts at its nominal value -H0 (Eq. 14) with its bounds about it; every
    other estimate starts at 0 (lambda at 1), the values of a plant that matches its model.

    Parameters
    ----------
    law : L1Settings
        The ``[law]`` table of the law file.
    vehicle : mavaug.config.VehicleConfig
        Inertia (kg m^2), damping (N m s/rad), torque limits (N m), motor lag and input delay (s).
    direct : bool
        True for the direct form: u_a = u*, no C(s) (module docstring).

    Returns
    -------
    L1Params
        K0 (1/(kg m^2)), A0 (N m s/rad), L and K (1/s), Gamma, the bounds and initial estimates
        per axis, the actuator lag and delay (s), the u_a limit (N m) and C(s)'s shape.

    Raises
    ------
    SettingsError
        ``filter_shape = "lead"`` with a ``filter_order`` other than 1.
    """
    m = nominal_model(law, vehicle)
    a3_nom = tuple(-h for h in m.h0_kg_m2)
    b = law.bounds
    w = law.adaptation_x_tick
    per_s = 1.0 / m.control_dt_s
    inertia = m.inertia_kg_m2
    ones = (1.0, 1.0, 1.0)
    bounds = [scaled(b.alpha1_1_s, inertia), scaled(b.alpha2, ones),
              scaled(b.alpha3_frac, inertia, a3_nom), scaled(b.lam, ones),
              scaled(b.sigma_frac, m.torque_limit_nm)]
    refs = x_ref(m)
    gamma = tuple(per_axis(bw * per_s, m, law.l_gain_1_s, ref)
                  for bw, ref in zip((w.alpha1, w.alpha2, w.alpha3, w.lam, w.sigma), refs))
    init = [(0.0,) * 3, (0.0,) * 3, a3_nom, (1.0,) * 3, (0.0,) * 3]
    init = on_bounds(init, bounds)
    lead = law.filter_shape == "lead"
    if lead and law.filter_order != 1:
        raise SettingsError("filter_order", law.filter_order,
                            'filter_shape = "lead" shapes the first-order filter: 1')
    tau = m.actuator_time_s
    return L1Params(
        k0=m.k0, a0=m.damping_nm_s_rad,
        l_gain_1_s=law.l_gain_1_s, k_filter_1_s=law.k_filter_x_act / m.actuator_time_s,
        eps=law.eps,
        gamma=gamma, lo=tuple(bd[0] for bd in bounds), hi=tuple(bd[1] for bd in bounds),
        init=tuple(init), actuator_lag_s=m.lag_s, actuator_delay_s=m.delay_s,
        u_limit_nm=tuple(vehicle.torque_limit_nm), direct=direct,
        filter_order=law.filter_order,
        tau_lead_s=law.filter_lead_x_act * tau if lead else 0.0,
        tau_f_s=law.filter_tau_f_x_act * tau if lead else 0.0)


class L1State:
    """Mutable state of one law instance (three axes, plain floats), owned by the law."""

    __slots__ = ("omega_hat", "theta", "u_a", "omega_prev", "u_b_prev", "g_b", "g_a",
                 "f_prev", "e", "act", "started", "_dt", "_phi", "u_f", "u_w")

    def __init__(self, p: L1Params):
        self.theta = [list(v) for v in p.init]      # theta[j][i]: estimate j, axis i
        self.omega_hat = [0.0, 0.0, 0.0]
        self.u_a = [0.0, 0.0, 0.0]
        self.u_f = [0.0, 0.0, 0.0]      # the first stage of an order-2 or lead C(s), N m
        self.u_w = [0.0, 0.0, 0.0]      # the lead's lag state 1 / (tau_f s + 1) u_f, N m
        self.omega_prev = [0.0, 0.0, 0.0]
        self.u_b_prev = [0.0, 0.0, 0.0]
        self.g_b = [0.0, 0.0, 0.0]
        self.g_a = [0.0, 0.0, 0.0]
        self.f_prev = [0.0, 0.0, 0.0]
        self.e = [0.0, 0.0, 0.0]
        # one G(s) for six channels: u_b on 0..2, u_a on 3..5
        self.act = ActuatorModel(p.actuator_lag_s, p.actuator_delay_s, n=6)
        self.started = False
        self._dt = -1.0
        self._phi = [0.0, 0.0, 0.0]


class L1Law:
    """L1 (or, with ``params.direct``, its direct form) augmentation law. Pure: no I/O.

    The law owns its state (:attr:`state`, an :class:`L1State`); :meth:`reset` replaces it with
    the safe one, :meth:`step` advances it in place.

    Parameters
    ----------
    params : L1Params
        The derived parameters (:func:`l1_params`).
    """

    #: what the chatter guard tells a user to lower when this law chatters
    chatter_hint = "law.adaptation_x_tick (sigma first) or law.k_filter_x_act"
    #: the settings class of the law file's ``[law]`` table
    settings = L1Settings

    @classmethod
    def from_config(cls, law_config: L1Settings, vehicle) -> L1Law:
        """The registry's factory: the law of ``law_config`` (an L1Settings) for ``vehicle``.

        Parameters
        ----------
        law_config : L1Settings
            The law file's ``[law]`` table.
        vehicle : VehicleConfig
            The nominal vehicle (inertia, damping, actuator model, torque limits in N m).

        Returns
        -------
        L1Law
            The law in its safe state.
        """
        return cls(l1_params(law_config, vehicle))

    def __init__(self, params: L1Params):
        self.p = params
        self._pb = params.pb
        self._a = tuple(k * a + params.l_gain_1_s for k, a in zip(params.k0, params.a0))
        # per axis i: P B, the u_a clamp, and per estimate j the bound's centre, the inner
        # radius^2 h^2 / (1 + eps) inside which Proj(theta, y) = y, the bound itself, then
        # Gamma_1..5 (flat: one unpacking a tick in the step)
        n_est = len(params.lo)
        self._axis = tuple(
            (self._pb[i], params.u_limit_nm[i],
             tuple(0.5 * (params.lo[j][i] + params.hi[j][i]) for j in range(n_est)),
             tuple((0.5 * (params.hi[j][i] - params.lo[j][i])) ** 2 / (1.0 + params.eps)
                   for j in range(n_est)),
             tuple(params.lo[j][i] for j in range(n_est)),
             tuple(params.hi[j][i] for j in range(n_est)))
            + tuple(params.gamma[j][i] for j in range(n_est))
            for i in range(3))
        # which C(s) the step takes: the lead, none (direct), order 2, else the paper's (last: the
        # default's branch placed last measured as fast as before the lead, first 2 % slower)
        order2 = params.filter_order == 2
        self._shape = (params.tau_f_s > 0.0,
                       params.direct, order2)
        self.reset()

    @property
    def kind(self) -> str:
        return "l1-direct" if self.p.direct else "l1"

    def reset(self) -> None:
        """Go to the safe state: estimates at their initial values, u_a = 0."""
        self.state = L1State(self.p)

    def step(self, inp: LawInput, dt_s: float) -> LawOutput:
        """Advance one control step of length ``dt_s`` (s) and return the output u_a (N m).

        The steps in their order (module docstring): the actuator models, the predictor, then
        :meth:`_adapt_and_filter` (the adaptive laws and the control law through C(s)).

        Parameters
        ----------
        inp : LawInput
            omega (rad/s), u_b (N m) and the u_a actually applied over the previous step (after
            the augmenter's limits and the plant's saturation), N m.
        dt_s : float
            The real time since the previous step, s.

        Returns
        -------
        LawOutput
            u_a (roll, pitch, yaw), N m, finite.
        """
        s = self.state
        w = inp.omega_rad_s
        ub = inp.u_b_nm
        ua_prev = inp.u_a_applied_nm
        f = (w[1] * w[2], w[0] * w[2], w[0] * w[1])
        if not s.started:
            self._start(w, ub, f)
        if dt_s != s._dt:
            self._set_dt(dt_s)
        gb_old = s.g_b
        ga_old = s.g_a
        ubp = s.u_b_prev
        g6 = s.act.step((ubp[0], ubp[1], ubp[2], ua_prev[0], ua_prev[1], ua_prev[2]), dt_s)
        s.g_b = gb = g6[0:3]
        s.g_a = ga = g6[3:6]
        # the predictor (Eq. 29) over [k-1, k]: d wh = a wh + c, c held at the inputs'
        # trapezoidal mean (module docstring), its exact step; then e = wh - omega
        a1, a2, a3, lam, sig = s.theta
        k0 = self.p.k0
        L = self.p.l_gain_1_s
        wh = s.omega_hat
        wp = s.omega_prev
        fp = s.f_prev
        e = s.e
        for i, (phi, psi) in enumerate(s._phi):
            gbm = 0.5 * (gb_old[i] + gb[i])
            gam = 0.5 * (ga_old[i] + ga[i])
            wi = w[i]
            wm = 0.5 * (wp[i] + wi)
            c = k0[i] * (gbm + a1[i] * wm + a2[i] * gbm + lam[i] * gam + sig[i]
                         + a3[i] * 0.5 * (fp[i] + f[i])) - L * wm
            whi = phi * wh[i] + psi * c
            wh[i] = whi
            e[i] = whi - wi
        out = self._adapt_and_filter(w, f, gb, ga, e, dt_s)
        wp[:] = w
        ubp[:] = ub
        fp[:] = f
        return LawOutput(u_a_nm=(out[0], out[1], out[2]))

    def _start(self, w: Vec3, ub: Vec3, f: Vec3) -> None:
        """The first sample: the predictor starts on the measurement ``w`` (rad/s), the
        actuator models at rest on u_b ``ub`` (N m), f(omega) ``f`` (rad^2/s^2) as the last."""
        s = self.state
        s.started = True
        s.omega_hat[:] = w
        s.act.reset((ub[0], ub[1], ub[2], 0.0, 0.0, 0.0))
        s.g_b[:] = ub
        s.omega_prev[:] = w
        s.u_b_prev[:] = ub
        s.f_prev[:] = f

    def _set_dt(self, dt_s: float) -> None:
        """The predictor's exact step for a new ``dt_s`` (s): per axis (exp(a dt), (exp(a dt) -
        1) / a), a = K0 A0 + L (1/s)."""
        s = self.state
        s._dt = dt_s
        s._phi = [(math.exp(a * dt_s), (math.exp(a * dt_s) - 1.0) / a) for a in self._a]

    def _adapt_and_filter(self, w: Vec3, f: Vec3, gb: Vec3, ga: Vec3, e: Vec3,
                          dt_s: float) -> list[float]:
        """The adaptive laws (Eqs. 33-37), then the control law (Eq. 32) through C(s), per axis,
        from omega_k ``w`` (rad/s), f(omega_k) ``f`` (rad^2/s^2), g_b ``gb`` and g_a ``ga`` (N m)
        at k and e ``e`` (rad/s); ``dt_s`` the step (s). Returns u_a (N m), clamped, finite."""
        s = self.state
        a1, a2, a3, lam, sig = s.theta
        sua = s.u_a
        suf = s.u_f
        eps, kf = self.p.eps, self.p.k_filter_1_s
        lead, direct, order2 = self._shape
        exp = math.exp
        out = [0.0, 0.0, 0.0]
        for i, (pb, lim, C, R, LO, HI, gam1, gam2, gam3, gam4, gam5) in enumerate(self._axis):
            gbi = gb[i]
            wi = w[i]
            fi = f[i]
            g = -e[i] * pb   # -e P B
            # inside the inner set Proj is the identity; else (or non-finite) proj_step
            x = a1[i]
            y = gam1 * wi * g
            d = x - C[0]
            nx = x + dt_s * y
            if not (d * d <= R[0] and LO[0] <= nx <= HI[0]):
                nx = proj_step(x, y, dt_s, LO[0], HI[0], eps)
            a1[i] = nx
            x = a2[i]
            y = gam2 * gbi * g
            d = x - C[1]
            nx = x + dt_s * y
            if not (d * d <= R[1] and LO[1] <= nx <= HI[1]):
                nx = proj_step(x, y, dt_s, LO[1], HI[1], eps)
            a2[i] = nx
            if gam3:
                x = a3[i]
                y = gam3 * fi * g
                d = x - C[2]
                nx = x + dt_s * y
                if not (d * d <= R[2] and LO[2] <= nx <= HI[2]):
                    nx = proj_step(x, y, dt_s, LO[2], HI[2], eps)
                a3[i] = nx
            x = lam[i]
            y = gam4 * ga[i] * g
            d = x - C[3]
            nx = x + dt_s * y
            if not (d * d <= R[3] and LO[3] <= nx <= HI[3]):
                nx = proj_step(x, y, dt_s, LO[3], HI[3], eps)
            lam[i] = nx
            x = sig[i]
            y = gam5 * g
            d = x - C[4]
            nx = x + dt_s * y
            if not (d * d <= R[4] and LO[4] <= nx <= HI[4]):
                nx = proj_step(x, y, dt_s, LO[4], HI[4], eps)
            sig[i] = nx
            # control law (Eq. 32): u* cancels the estimated uncertainty
            li = lam[i]
            u_star = -(a1[i] * wi + a2[i] * gbi + sig[i] + a3[i] * fi) / li
            if direct:
                ua = u_star
            elif order2:   # two equal stages (module docstring), the first clamped too
                r = kf * li * dt_s
                er = exp(-r)
                z1 = suf[i] - u_star
                ua = u_star + er * (sua[i] - u_star + r * z1)
                uf = u_star + er * z1
                if uf != uf:
                    uf = 0.0
                suf[i] = lim if uf > lim else (-lim if uf < -lim else uf)
            elif lead:
                ua = self._lead(i, u_star, kf * li, dt_s, lim)
            else:
                ua = u_star + (sua[i] - u_star) * exp(-kf * li * dt_s)
            if ua != ua:  # NaN from a degenerate input: the safe value
                ua = 0.0
            ua = lim if ua > lim else (-lim if ua < -lim else ua)
            sua[i] = ua
            out[i] = ua
        return out

    def _lead(self, i: int, u_star: float, kl: float, dt_s: float, lim: float) -> float:
        """One exact step of the lead C(s) on axis ``i`` with u* (N m) and kl = K lam (1/s)
        held: the first stage v = u_f, the lag w = u_w, u_a = rho v + (1 - rho) w (module
        docstring); both states clamped at ``lim`` (N m). Returns u_a before its clamp."""
        s = self.state
        b = 1.0 / self.p.tau_f_s
        rho = self.p.tau_lead_s * b
        v0 = s.u_f[i] - u_star
        ea = math.exp(-kl * dt_s)
        x = (b - kl) * dt_s
        cross = dt_s * ea * (-math.expm1(-x) / x if x != 0.0 else 1.0)
        w = u_star + (s.u_w[i] - u_star) * math.exp(-b * dt_s) + v0 * b * cross
        v = u_star + v0 * ea
        v = 0.0 if v != v else (lim if v > lim else (-lim if v < -lim else v))
        w = 0.0 if w != w else (lim if w > lim else (-lim if w < -lim else w))
        s.u_f[i] = v
        s.u_w[i] = w
        return rho * v + (1.0 - rho) * w

    def state_ok(self, limit: float) -> bool:
        """True when the predictor is finite and at most ``limit`` in magnitude.

        The estimates need no check: proj_step keeps each inside its bound and never lets a
        non-finite value in, and u_a is clamped and NaN-guarded in the step.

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
        """Each estimate's projection bound (lo, hi) per axis, in its SI unit.

        Returns
        -------
        dict of str to (Vec3, Vec3)
            Estimate name -> (lo, hi) per axis.
        """
        return {name: (self.p.lo[j], self.p.hi[j]) for j, name in enumerate(ESTIMATES)}

    def estimates(self) -> dict[str, Vec3]:
        """Current estimates, predictor state and prediction error per axis.

        Returns
        -------
        dict of str to Vec3
            Each estimate of ``ESTIMATES`` (SI units, the module docstring's table),
            ``omega_hat`` (the predictor, rad/s) and ``e`` (the prediction error
            omega_hat - omega, rad/s), per axis.
        """
        s = self.state
        d = {name: tuple(v) for name, v in zip(ESTIMATES, s.theta)}
        d["omega_hat"] = tuple(s.omega_hat)
        d["e"] = tuple(s.e)
        return d
