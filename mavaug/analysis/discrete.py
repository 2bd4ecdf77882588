"""Is a law's adaptation stable at its tick period? The linearised discrete loop of e and theta.

Both laws adapt each estimate theta_j by a projected Euler step, theta_k = theta_{k-1} -
dt Gamma_j x_j e_k P B, on the prediction error e_k that the predictor (L1) or the observer
(MRAC) has just formed, and both integrate their predictor's linear part exactly over the step
(``mavaug/laws/l1.py``, ``mavaug/laws/mrac_observer.py``: phi = e^{a dt}, psi = (phi - 1) / a,
a = K0 A0 + L). Inside the projection's inner set the loop of e and theta~ = theta - theta_true
is linear. Per axis, with the regressor x_j held at a reference x_ref and the scaled error
u = K0 x theta~ (rad/s^2):

==============  ===========================================================  ============
symbol          meaning                                                      unit
==============  ===========================================================  ============
dt              the tick period                                              s
a               K0 A0 + L, the predictor's (observer's) pole                 1/s
PB              P B = K0 / (2 |a|)                                           s/(kg m^2)
x_ref           regressor reference: 1 rad/s (alpha1, theta_omega), the      its unit
                torque limit (alpha2, lam, theta_ub), 1 rad^2/s^2 (alpha3,
                theta_f), 1 N m (sigma, theta_sigma); ``x_ref`` overrides
omega_j         bandwidth, omega_j^2 = Gamma_j x_ref^2 K0 PB (the law       rad/s
                files' adaptation table: mavaug/laws/settings.py)
lam             the true input gain (MRAC; 1 unless given)                   -
tau, t_d        the law's nominal actuator lag and delay                    s
rho             spectral radius of the loop's one-step matrix                -
==============  ===========================================================  ============

**L1**: the predictor holds theta_{k-1} over the step, so (trapezoidal inputs, as the step
assumes)

    e_k = phi e_{k-1} + psi u_{k-1},   u_k = u_{k-1} - dt omega_j^2 e_k.

u_a reaches the plant and the predictor alike (lam_hat g_a against lam g_a, equal at the
trim), so the filter C(s), the actuator and the baseline drop out: the loop is 2 x 2, with
characteristic z^2 - (1 + phi - g) z + phi, g = dt psi omega_j^2. It is stable for
g < 2 (1 + phi) and, whatever Gamma, rho >= sqrt(phi) (0.951 at 2 ms, a = -50.2 1/s): a bound
of 0.9 on rho could never be met, so the margin is stated on the gain instead (below).

**MRAC**: the observer carries no theta; theta acts through u_a = -theta_hat x, the actuator
and the plant: e' = a e + lam G(s)[u] in continuous time, u held over each tick, delayed by t_d,
lagged by tau (the law's own G(s)). Discretised exactly over a tick (the delay split into whole
ticks and a fraction), with the delay line of u in the state: a (2 + n + 2)-square matrix.

**Together**: every adapted estimate of an axis feeds the same e, and u = sum_j K0 x_j theta~_j:
the loop is the same one with omega^2 = sum_j omega_j^2 (the other directions of theta~ are
neutral, z = 1: no persistent excitation). So one limit per axis, omega_lim, serves every
estimate: Gamma_j,lim = omega_lim^2 / (x_ref^2 K0 PB).

**Margin**: ``gain_margin`` (default 2, i.e. 6 dB) on Gamma: an estimate passes when
Gamma_j <= Gamma_j,lim / gain_margin (its bandwidth <= omega_lim / sqrt(gain_margin)), an axis
when sum_j omega_j^2 <= omega_lim^2 / gain_margin. omega_lim is the smallest bandwidth at which
rho reaches 1 (a log scan then bisection to 1e-9 relative).

Left out (a linearisation): the projection (inactive inside the inner set), the regressor's own
motion (x held at x_ref: a larger |omega| raises alpha1's effective bandwidth in proportion),
the trapezoid's residual (third order in dt), the augmenter's rate limit and ramp. The trim is
lam_hat = lam: with lambda adapted beside sigma the pair may settle elsewhere on the direction
the regressors cannot tell apart (sigma + lam g_a fixed), where lam_hat - lam lets the filter's
u_a into e and the loop is another one. The check is validated against the laws' own step in
closed loop with a plant (tests/unit/test_discrete.py): the growth it predicts is the one
measured, within 3 % per tick (L1) and 10 % per second (MRAC).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavaug.laws.l1 import ESTIMATES, L1Params
from mavaug.laws.mrac_observer import GAINS, MracParams

#: default gain margin on Gamma (a factor 2: 6 dB)
GAIN_MARGIN = 2.0
AXES = ("roll", "pitch", "yaw")
_UNSTABLE = 1.0 + 1e-12


def expm(m: np.ndarray) -> np.ndarray:
    """e^M of a small square matrix: Taylor series after scaling to norm <= 1/8, then squared.

    Parameters
    ----------
    m : numpy.ndarray, shape (n, n)
        The matrix.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        e^M.
    """
    m = np.asarray(m, dtype=float)
    norm = float(np.max(np.sum(np.abs(m), axis=1))) if m.size else 0.0
    k = max(0, int(math.ceil(math.log2(norm * 8.0)))) if norm > 0.125 else 0
    a = m / (2.0 ** k)
    out = np.eye(m.shape[0])
    term = np.eye(m.shape[0])
    for i in range(1, 20):
        term = term @ a / i
        out = out + term
    for _ in range(k):
        out = out @ out
    return out


def _zoh(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{A h}, int_0^h e^{A s} ds B) for x' = A x + B v, v constant."""
    n = a.shape[0]
    big = np.zeros((n + 1, n + 1))
    big[:n, :n] = a
    big[:n, n] = b
    e = expm(big * h)
    return e[:n, :n], e[:n, n]


def loop_matrix(a_1_s: float, dt_s: float, omega2: float, lag_s: float = 0.0,
                delay_s: float = 0.0, through_actuator: bool = False) -> np.ndarray:
    """One tick of the linearised adaptation loop, X_k = M X_{k-1} (module docstring).

    Parameters
    ----------
    a_1_s : float
        The predictor's pole a = K0 A0 + L, 1/s (< 0).
    dt_s : float
        Tick period, s.
    omega2 : float
        The loop gain: the bandwidth squared, (rad/s)^2 (lam omega^2 for the MRAC).
    lag_s, delay_s : float
        The actuator G(s) between u and e, s (``through_actuator`` only).
    through_actuator : bool
        False: the L1 form (u_{k-1} acts on e over the step directly); True: the MRAC form
        (u reaches e through the delay and the lag).

    Returns
    -------
    numpy.ndarray
        L1: 2 x 2 on (e, u). MRAC: on (e, g [if lag_s > 0], u_k, u_{k-1}, ..., u_{k-n-1}),
        t_d = (n + f) dt.
    """
    if not through_actuator:
        phi = math.exp(a_1_s * dt_s)
        psi = (phi - 1.0) / a_1_s
        k = dt_s * omega2
        return np.array([[phi, psi], [-k * phi, 1.0 - k * psi]])
    if lag_s > 0.0:
        ac = np.array([[a_1_s, 1.0], [0.0, -1.0 / lag_s]])
        bc = np.array([0.0, 1.0 / lag_s])
    else:
        ac = np.array([[a_1_s]])
        bc = np.array([1.0])
    m = ac.shape[0]
    steps = delay_s / dt_s
    n = int(math.floor(steps + 1e-9))
    f = steps - n
    if f < 1e-9:
        f = 0.0
    # over one tick: u_{k-n-2} for the first f dt, then u_{k-n-1} for the rest
    phi_rest, g_rest = _zoh(ac, bc, (1.0 - f) * dt_s)
    phi_first, g_first = _zoh(ac, bc, f * dt_s)
    phi = phi_rest @ phi_first
    g_early = phi_rest @ g_first
    nh = n + 2                       # history u_{k-1} ... u_{k-n-2} before the tick
    size = m + nh
    big = np.zeros((size, size))
    # q_k = phi q_{k-1} + g_early u_{k-n-2} + g_rest u_{k-n-1}
    big[:m, :m] = phi
    big[:m, m + n + 1] += g_early
    big[:m, m + n] += g_rest
    # u_k = u_{k-1} - dt omega2 e_k
    k = dt_s * omega2
    big[m, :] = -k * big[0, :]
    big[m, m] += 1.0
    # the delay line shifts: the new u_{k-1-i} is the old u_{k-i}... held at m + 1 + i
    for i in range(1, nh):
        big[m + i, m + i - 1] = 1.0
    return big


def spectral_radius(mat: np.ndarray) -> float:
    """max |eigenvalue|.

    Parameters
    ----------
    mat : numpy.ndarray, shape (n, n)
        The matrix.

    Returns
    -------
    float
        The spectral radius (< 1: the iteration converges).
    """
    return float(np.max(np.abs(np.linalg.eigvals(mat))))


def limit_omega2(a_1_s: float, dt_s: float, lag_s: float = 0.0, delay_s: float = 0.0,
                 through_actuator: bool = False) -> float:
    """The smallest loop gain omega^2 ((rad/s)^2) at which the loop's spectral radius reaches 1
    (inf if none up to (1e3 / dt)^2).

    Parameters
    ----------
    a_1_s : float
        The predictor's pole a, 1/s.
    dt_s : float
        The tick period, s.
    lag_s, delay_s : float
        The actuator G(s) between u and e, s (``through_actuator`` only).
    through_actuator : bool
        False: the L1 form; True: the MRAC form (:func:`loop_matrix`).

    Returns
    -------
    float
        The limit omega^2, (rad/s)^2.
    """
    def rho(w2):
        return spectral_radius(loop_matrix(a_1_s, dt_s, w2, lag_s, delay_s, through_actuator))

    grid = np.geomspace(1e-2, 1e3 / dt_s, 241)
    lo = 0.0
    hi = None
    for w in grid:
        if rho(w * w) > _UNSTABLE:
            hi = w
            break
        lo = w
    if hi is None:
        return math.inf
    lo = max(lo, hi / 1.2)
    while hi / lo - 1.0 > 1e-9:
        mid = math.sqrt(lo * hi)
        if rho(mid * mid) > _UNSTABLE:
            hi = mid
        else:
            lo = mid
    return lo * lo


def l1_limit_omega2(a_1_s: float, dt_s: float) -> float:
    """The L1 loop's limit in closed form: omega^2 = 2 (1 + phi) / (dt psi).

    Parameters
    ----------
    a_1_s : float
        The predictor's pole a, 1/s (< 0).
    dt_s : float
        The tick period, s.

    Returns
    -------
    float
        The limit omega^2, (rad/s)^2.
    """
    phi = math.exp(a_1_s * dt_s)
    psi = (phi - 1.0) / a_1_s
    return 2.0 * (1.0 + phi) / (dt_s * psi)


@dataclass(frozen=True)
class EstimateCheck:
    """One adapted estimate on one axis (symbols and units in the module docstring)."""

    axis: int
    name: str
    gamma: float
    x_ref: float
    bandwidth_rad_s: float
    spectral_radius: float
    gamma_limit: float            # rho = 1
    gamma_max: float              # gamma_limit / gain_margin: the largest that passes
    bandwidth_limit_rad_s: float
    bandwidth_max_rad_s: float

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    @property
    def ok(self) -> bool:
        return self.gamma <= self.gamma_max

    def as_dict(self) -> dict:
        """The check as plain types (``--json``).

        Returns
        -------
        dict
            Every field, the axis by name, ``stable`` and ``ok``.
        """
        d = dict(self.__dict__)
        d.update(axis=AXES[self.axis], stable=self.stable, ok=self.ok)
        return d


@dataclass(frozen=True)
class AxisCheck:
    """Every adapted estimate of one axis together: omega^2 = sum omega_j^2."""

    axis: int
    names: tuple[str, ...]
    bandwidth_rad_s: float         # sqrt(sum omega_j^2)
    spectral_radius: float
    bandwidth_limit_rad_s: float
    scale_limit: float             # the largest common factor on every Gamma with rho < 1

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    def ok(self, gain_margin: float) -> bool:
        """Every Gamma of the axis may grow by ``gain_margin`` before the loop turns unstable.

        Parameters
        ----------
        gain_margin : float
            The factor asked for, -.

        Returns
        -------
        bool
            ``scale_limit >= gain_margin``.
        """
        return self.scale_limit >= gain_margin

    def as_dict(self) -> dict:
        """The check as plain types (``--json``).

        Returns
        -------
        dict
            Every field, the axis by name, the names as a list, and ``stable``.
        """
        d = dict(self.__dict__)
        d.update(axis=AXES[self.axis], names=list(self.names), stable=self.stable)
        return d


def adaptation_key(kind: str) -> str:
    """The law file's table of the adaptation bandwidths for the law ``kind`` ("l1", "mrac"):
    the field of the law's settings class whose name starts with "adaptation", as
    ``law.<field>`` ("law.adaptation" if there is none).

    Parameters
    ----------
    kind : str
        A law name.

    Returns
    -------
    str
        The dotted key.
    """
    import dataclasses

    from mavaug.laws.l1 import L1Law
    from mavaug.laws.mrac_observer import MracObserverLaw

    settings = getattr({"l1": L1Law, "mrac": MracObserverLaw}.get(kind), "settings", None)
    if settings is not None and dataclasses.is_dataclass(settings):
        for f in dataclasses.fields(settings):
            if f.name.startswith("adaptation"):
                return f"law.{f.name}"
    return "law.adaptation"


@dataclass(frozen=True)
class DiscreteCheck:
    """The result of :func:`adaptation_stability`."""

    law: str                      # "l1" or "mrac"
    dt_s: float
    gain_margin: float
    lam: float
    nominal_dt_s: float           # the tick the law's settings were converted at, s
    actuator_time_s: float        # tau_act = lag + delay + nominal_dt / 2 of the law's G(s), s
    estimates: tuple[EstimateCheck, ...]
    axes: tuple[AxisCheck, ...]

    @property
    def ok(self) -> bool:
        """Every estimate and every axis within the gain margin."""
        return all(e.ok for e in self.estimates) and all(a.ok(self.gain_margin)
                                                         for a in self.axes)

    def estimate(self, name: str, axis: int) -> EstimateCheck:
        """The check of estimate ``name`` on ``axis`` (KeyError if it is not adapted).

        Parameters
        ----------
        name : str
            The estimate.
        axis : int
            0, 1, 2: roll, pitch, yaw.

        Returns
        -------
        EstimateCheck
            Its check.

        Raises
        ------
        KeyError
            It is not adapted on ``axis``.
        """
        for e in self.estimates:
            if e.name == name and e.axis == axis:
                return e
        raise KeyError(f"{name} on {AXES[axis]} is not adapted (Gamma = 0)")

    def in_file_units(self, key: str, omega_rad_s: float) -> str:
        """A bandwidth as the law file states it under ``key``: omega dt for ``*_x_tick``,
        omega tau_act for ``*_x_act`` (both at the nominal tick the file was converted at),
        else rad/s.

        Parameters
        ----------
        key : str
            The law file's key.
        omega_rad_s : float
            The bandwidth, rad/s.

        Returns
        -------
        str
            The number with its unit.
        """
        if key.endswith("_x_tick"):
            return f"{omega_rad_s * self.nominal_dt_s:.4g} (omega dt)"
        if key.endswith("_x_act"):
            return f"{omega_rad_s * self.actuator_time_s:.4g} (omega tau_act)"
        return f"{omega_rad_s:.4g} rad/s"

    def messages(self, key: str | None = None) -> list[str]:
        """One line per estimate or axis that fails, empty if all pass. ``key`` is the law
        file's table of the bandwidths (default :func:`adaptation_key` of the law).

        Parameters
        ----------
        key : str, optional
            The law file's table of the bandwidths.

        Returns
        -------
        list of str
            Each line names the key, the bandwidth, Gamma and the largest that passes.
        """
        key = adaptation_key(self.law) if key is None else key
        out = []
        ms = f"{self.dt_s * 1e3:g} ms"
        for e in self.estimates:
            if e.ok:
                continue
            what = (f"is unstable at dt = {ms} on {AXES[e.axis]} (spectral radius "
                    f"{e.spectral_radius:.3g})" if not e.stable else
                    f"is stable at dt = {ms} on {AXES[e.axis]} but within the gain margin "
                    f"{self.gain_margin:g} of its limit {e.bandwidth_limit_rad_s:.4g} rad/s")
            out.append(f"{key}.{e.name} = {self.in_file_units(key, e.bandwidth_rad_s)} = "
                       f"{e.bandwidth_rad_s:.4g} rad/s (Gamma = {e.gamma:.4g}) {what}; at most "
                       f"{self.in_file_units(key, e.bandwidth_max_rad_s)} (Gamma = "
                       f"{e.gamma_max:.4g}) passes")
        for a in self.axes:
            if a.ok(self.gain_margin) or len(a.names) < 2:   # one estimate: its line says it
                continue
            state = (f"unstable (spectral radius {a.spectral_radius:.3g})" if not a.stable
                     else f"within the gain margin {self.gain_margin:g}")
            scale = math.sqrt(a.scale_limit / self.gain_margin)
            out.append(f"{key}.{{{', '.join(a.names)}}} together on {AXES[a.axis]}: "
                       f"{a.bandwidth_rad_s:.4g} rad/s combined (root sum of squares) at dt = "
                       f"{ms} is {state} (limit {a.bandwidth_limit_rad_s:.4g} rad/s); scale "
                       f"every bandwidth by at most {scale:.3g}")
        return out

    def as_dict(self) -> dict:
        """The check as plain types (``--json``).

        Returns
        -------
        dict
            The law, dt (s), the gain margin, lam, the nominal tick and actuator time (s),
            ``ok``, every estimate's and axis's check and the messages.
        """
        return {"law": self.law, "dt_s": self.dt_s, "gain_margin": self.gain_margin,
                "lam": self.lam, "nominal_dt_s": self.nominal_dt_s,
                "actuator_time_s": self.actuator_time_s, "ok": self.ok,
                "estimates": [e.as_dict() for e in self.estimates],
                "axes": [a.as_dict() for a in self.axes], "messages": self.messages()}


def _per_axis(g, axis: int) -> float:
    """Gamma of one estimate on ``axis``: a float (every axis) or a 3-tuple."""
    if isinstance(g, (int, float)):
        return float(g)
    return float(g[axis])


def reference_regressors(params) -> tuple[tuple[float, float, float], ...]:
    """x_ref per estimate (the law's order) and axis: 1, u_max, 1, u_max, 1 for L1; 1, u_max,
    1, 1 for the MRAC (module docstring), u_max the law's torque limit ``u_limit_nm``.

    Parameters
    ----------
    params : L1Params or MracParams
        The law's parameters.

    Returns
    -------
    tuple of Vec3
        x_ref per estimate: dimensionless or N m.
    """
    one = (1.0, 1.0, 1.0)
    u = tuple(params.u_limit_nm)
    if isinstance(params, MracParams):
        return (one, u, one, one)
    return (one, u, one, u, one)


def adaptation_stability(law_params, dt_s: float, *, x_ref=None, lam: float = 1.0,
                         gain_margin: float = GAIN_MARGIN,
                         axes: tuple[int, ...] = (0, 1, 2),
                         nominal_dt_s: float | None = None) -> DiscreteCheck:
    """Check that the law's discrete adaptation is stable at the tick period ``dt_s``.

    Parameters
    ----------
    law_params : L1Params or MracParams
        The law's parameters in SI units (``make_law(settings, vehicle).p``, or
        :func:`mavaug.laws.l1_params` / :func:`mavaug.laws.mrac_params`); each Gamma a float
        (every axis) or a 3-tuple per axis.
    dt_s : float
        The tick period, s (> 0).
    x_ref : sequence, optional
        The regressor reference per estimate (the law's order), a float or a 3-tuple each;
        default :func:`reference_regressors`.
    lam : float
        The true input gain lambda the MRAC loop is evaluated at (L1's loop does not depend
        on it).
    gain_margin : float
        The factor on Gamma that must remain to the limit (>= 1).
    axes : tuple of int
        The axes to check (0 roll, 1 pitch, 2 yaw).
    nominal_dt_s : float, optional
        The tick the law's settings were converted into ``law_params`` at (the vehicle's
        ``control_dt_s``; default ``dt_s``): only the messages' values in the file's units
        (omega dt, omega tau_act) use it.

    Returns
    -------
    DiscreteCheck
        Per axis and adapted estimate (Gamma > 0): its spectral radius, its limit and the largest
        Gamma (and bandwidth) that passes; per axis, the estimates together.

    Raises
    ------
    TypeError
        ``law_params`` is neither an L1Params nor an MracParams.
    ValueError
        ``dt_s`` or ``gain_margin`` out of range, or a predictor pole a >= 0.
    """
    if isinstance(law_params, L1Params):
        kind, names, mrac = "l1", ESTIMATES, False
    elif isinstance(law_params, MracParams):
        kind, names, mrac = "mrac", GAINS, True
    else:
        raise TypeError(f"adaptation_stability: law_params must be an L1Params or an MracParams, "
                        f"not {type(law_params).__name__}")
    if not (dt_s > 0.0 and math.isfinite(dt_s)):
        raise ValueError(f"adaptation_stability: dt_s = {dt_s!r}: must be a finite period > 0")
    if not gain_margin >= 1.0:
        raise ValueError(f"adaptation_stability: gain_margin = {gain_margin!r}: must be >= 1")
    ndt = dt_s if nominal_dt_s is None else float(nominal_dt_s)
    refs = reference_regressors(law_params) if x_ref is None else x_ref
    p = law_params
    gain = lam if mrac else 1.0
    ests, axchecks = [], []
    for i in axes:
        e, ax = _axis_check(p, i, names, refs, dt_s, gain, mrac, gain_margin)
        ests.extend(e)
        if ax is not None:
            axchecks.append(ax)
    return DiscreteCheck(law=kind, dt_s=dt_s, gain_margin=gain_margin, lam=lam,
                         nominal_dt_s=ndt,
                         actuator_time_s=p.actuator_lag_s + p.actuator_delay_s + 0.5 * ndt,
                         estimates=tuple(ests), axes=tuple(axchecks))


def _axis_check(p, i: int, names, refs, dt_s: float, gain: float, mrac: bool,
                gain_margin: float) -> tuple[list[EstimateCheck], AxisCheck | None]:
    """:func:`adaptation_stability` on axis ``i`` of the law's parameters ``p``: each adapted
    estimate's check, then theirs together (None when none adapts). ``gain`` is lam for the
    MRAC, 1 for L1; ``dt_s`` the tick (s)."""
    k0 = p.k0[i]
    a = k0 * p.a0[i] + p.l_gain_1_s
    if not a < 0.0:
        raise ValueError(f"adaptation_stability: the predictor pole K0 A0 + L = {a!r} 1/s on "
                         f"{AXES[i]} must be negative")
    pb = k0 / (2.0 * -a)
    lim2 = limit_omega2(a, dt_s, p.actuator_lag_s, p.actuator_delay_s, mrac) / gain

    def rho(w2):
        return spectral_radius(loop_matrix(a, dt_s, gain * w2, p.actuator_lag_s,
                                           p.actuator_delay_s, mrac))

    ests = []
    total2, adapted = 0.0, []
    for j, name in enumerate(names):
        g = _per_axis(p.gamma[j], i)
        if g <= 0.0:
            continue
        x = _per_axis(refs[j], i)
        per = x * x * k0 * pb           # omega^2 = Gamma per
        w2 = g * per
        total2 += w2
        adapted.append(name)
        ests.append(EstimateCheck(
            axis=i, name=name, gamma=g, x_ref=x, bandwidth_rad_s=math.sqrt(w2),
            spectral_radius=rho(w2), gamma_limit=lim2 / per,
            gamma_max=lim2 / per / gain_margin, bandwidth_limit_rad_s=math.sqrt(lim2),
            bandwidth_max_rad_s=math.sqrt(lim2 / gain_margin)))
    if not adapted:
        return ests, None
    return ests, AxisCheck(
        axis=i, names=tuple(adapted), bandwidth_rad_s=math.sqrt(total2),
        spectral_radius=rho(total2), bandwidth_limit_rad_s=math.sqrt(lim2),
        scale_limit=lim2 / total2)
