"""The batch core: many episodes of one law stepped at once, numpy arrays over the episode axis.

It flies exactly what :func:`mavaug.engine.run` flies, tick for tick, for the pitch test-bed:
the plant of ``sitl_plant/sim.py`` (sensor lag and noise, the reference, the baseline, the
saturation, the mixer, the torque-delay FIFO, the motors, the events, the rigid body with the
loads' weight and inertia), the safety wrapper of ``mavaug/augmenter.py`` (dt clamp, ramp, rate
limit, u_a limit, NaN guard, fault latch) and the law (L1, MRAC: :class:`mavaug.laws.l1.L1Law`;
off). The same operations in the same order, elementwise over the episodes, so a test pins it
to the scalar engine to 1e-9 (tests/unit/test_campaign_batch.py).

One source of truth for the numbers: every parameter is read from the scalar objects
(``engine.setup``'s Plant and Augmenter, the law's own derived constants, ``Reference``,
``ActuatorModel._coeffs``, the events fired by ``Plant._fire``), the projection's slow path is
the scalar :func:`mavaug.laws.projection.proj_step`, and whatever leaves the common path (a
non-finite sample, a law state the augmenter would reset and latch, a law the batch form does not
know) is flown again by the scalar engine for that episode. Shapes: (B,) per episode, (B, 3)
per axis, (B, 4) per motor; units as in the scalar code (rad, rad/s, N m, %, s).
"""

from __future__ import annotations

import math

import numpy as np

from mavaug import engine
from mavaug.config import LawFile, Scenario, VehicleConfig
from mavaug.laws.actuator import ActuatorModel
from mavaug.laws.l1 import ESTIMATES, L1Law
from mavaug.laws.off import OffLaw


#: episodes flown so far in this process by the compiled kernel and by the scalar engine
FLOWN = {"compiled": 0, "scalar": 0}
#: what depends on the time step or the reference alone, per process (small: a few keys)
_CACHE: dict = {}
#: episodes flown per kernel call (bounds the memory of the per-tick records)
CHUNK = 32


def _observer():
    try:
        from mavaug.laws import mrac_observer
    except ImportError:
        return None
    return mrac_observer


def _known(law) -> str | None:
    """'l1' for the L1Law step (L1 and the MRAC built on it), 'obs' for the observer MRAC's
    step, 'off' for the off law: the steps the kernel mirrors (the paper's C(s) and the lead);
    None for any other (an order-2 C(s) is not in the kernel: the scalar engine flies it)."""
    if isinstance(law, L1Law) and type(law).step is L1Law.step and law.p.filter_order == 1:
        return "l1"
    obs = _observer()
    if obs is not None and type(law) is obs.MracObserverLaw:
        return "obs"
    if isinstance(law, OffLaw) and type(law).step is OffLaw.step:
        return "off"
    return None


def _scalar(scenario, law_file, vehicle, extra_s, onset_s):
    FLOWN["scalar"] += 1
    return engine.run(scenario, law_file, vehicle=vehicle, extra_delay_s=extra_s,
                      extra_delay_onset_s=onset_s)


def run_batch(scenarios: list[Scenario], law_file: LawFile, vehicles: list[VehicleConfig],
              extra_delay_s: list[float], delay_onset_s: list[float]) -> list[engine.RunResult]:
    """Fly episode b = (scenarios[b], vehicles[b], extra_delay_s[b] from delay_onset_s[b]) with
    ``law_file``, for every b at once; the same results as :func:`mavaug.engine.run` with
    ``vehicle=vehicles[b], extra_delay_s=..., extra_delay_onset_s=...``."""
    B = len(scenarios)
    setups = [engine.setup(sc, law_file, sc.config, v) for sc, v in zip(scenarios, vehicles)]
    plants = [p for p, _ in setups]
    augs = [a for _, a in setups]
    p0, a0 = plants[0], augs[0]
    kind = _known(a0.law)
    same = all(p.pitch_mode and p.dt_s == p0.dt_s and p.substeps == p0.substeps
               and p.n_motors == p0.n_motors and sc.config.duration_s ==
               scenarios[0].config.duration_s for p, sc in zip(plants, scenarios))
    if kind in ("l1", "obs"):
        same = same and all(_known(a.law) == kind and a.law.p == a0.law.p for a in augs)
    if kind is None or not same or not a0.engaged:
        return [_scalar(*x) for x in zip(scenarios, [law_file] * B, vehicles, extra_delay_s,
                                         delay_onset_s)]
    res = []
    for lo in range(0, B, CHUNK):
        hi = min(B, lo + CHUNK)
        res += _compiled(scenarios[lo:hi], plants[lo:hi], augs[lo:hi], kind,
                         extra_delay_s[lo:hi], delay_onset_s[lo:hi])
    redo = [b for b, r in enumerate(res) if r is None]
    FLOWN["compiled"] += B - len(redo)
    for b in redo:
        res[b] = _scalar(scenarios[b], law_file, vehicles[b], extra_delay_s[b], delay_onset_s[b])
    return res


def _arr(fn, items) -> np.ndarray:
    return np.array([fn(x) for x in items], dtype=float)


def _ticks(n: int, dt_ctl: float, aug, law) -> np.ndarray:
    """Per tick, what the augmenter and the law compute from the time step alone (the same for
    every episode): t, dt, the ramp gain, the output dt, the actuator model's coefficients and
    the predictor's exp((K0 A0 + L) dt) and (exp(...) - 1) / (K0 A0 + L)."""
    cfg = aug.config
    out = np.zeros((n, 13))
    act = ActuatorModel(law.p.actuator_lag_s, law.p.actuator_delay_s, n=1) if law else None
    t_last = t_out = None
    gain = 0.0
    for k in range(n):
        tk = k * dt_ctl
        dt = aug.nominal_dt_s if t_last is None else tk - t_last
        if dt < cfg.dt_min_s or dt > cfg.dt_max_s:
            dt = min(max(dt, cfg.dt_min_s), cfg.dt_max_s)
        t_last = tk
        step = dt / cfg.ramp_s if cfg.ramp_s > 0.0 else 1.0
        if gain < 1.0:
            gain = min(1.0, gain + step)
        dt_out = dt if t_out is None else min(dt, max(0.0, tk - t_out))
        if dt_out > aug.nominal_dt_s:
            dt_out = aug.nominal_dt_s
        t_out = tk
        out[k, :4] = tk, dt, gain, dt_out
        if law is not None:
            act._coeffs(dt)
            out[k, 4:7] = act._phi, act._n, act._frac
            out[k, 7:10] = [math.exp(a * dt) for a in law._a]
            out[k, 10:13] = [(math.exp(a * dt) - 1.0) / a for a in law._a]
    return out


def _law_arrays(law, kind):
    """The law's parameters for the compiled core: LP (6, 5, 3) per estimate j and axis i
    (rows hi, centre, inner radius^2, lo, init, Gamma; L1: (6, 7, 3), j = 5, 6 the lead
    filter's states, zeros) and LA (18,) (kernel_laws.py)."""
    if law is None:
        return np.zeros((6, 5, 3)), np.zeros(18)
    p = law.p
    LP = np.zeros((6, 5, 3))
    if kind == "obs":
        for j in range(4):
            LP[0, j], LP[3, j], LP[4, j], LP[5, j] = p.hi[j], p.lo[j], p.init[j], p.gamma[j]
        LA = np.array([p.l_gain_1_s, p.eps, 0.0, 0.0, *(0.0,) * 5, *p.k0, *law._pb,
                       *p.u_limit_nm])
        return LP, LA
    ax = law._axis
    LP = np.zeros((6, 7, 3))
    for i in range(3):
        for j in range(5):
            LP[0, j, i], LP[1, j, i], LP[2, j, i] = ax[i][6][j], ax[i][3][j], ax[i][4][j]
            LP[3, j, i], LP[4, j, i], LP[5, j, i] = ax[i][5][j], p.init[j][i], p.gamma[j][i]
    LA = np.array([p.l_gain_1_s, p.eps, p.k_filter_1_s, 1.0 if p.direct else 0.0, p.tau_f_s,
                   p.tau_lead_s, *(0.0,) * 3,
                   *(a[0] for a in ax), *(a[1] for a in ax), *(a[2] for a in ax)])
    return LP, LA


def _guard(cfg) -> np.ndarray:
    """The chatter guard's settings for :func:`mavaug.campaign.kernel.guard_trips` (7,): on,
    window_ticks, autocorr_max, min_step_frac, swing_ticks, swing_switches, check_every."""
    g = cfg.chatter()
    return np.array([1.0 if cfg.chatter_guard else 0.0, g.window_ticks, g.autocorr_max,
                     g.min_step_frac, g.swing_ticks, g.swing_switches, g.check_every])


def _compiled(scenarios, plants, augs, kind, extra_delay_s, delay_onset_s):
    """Fly one chunk with :func:`mavaug.campaign.kernel.fly`; None for an episode to redo."""
    from mavaug.campaign.kernel import fly

    B = len(plants)
    p0, a0 = plants[0], augs[0]
    dt_ctl, subs, nm = p0.dt_s, p0.substeps, p0.n_motors
    n = int(round(scenarios[0].config.duration_s / dt_ctl))
    law = a0.law if kind in ("l1", "obs") else None
    bl = [p.baseline for p in plants]
    k_delay = [max(0, int(math.ceil(o / dt_ctl - 1e-9))) for o in delay_onset_s]
    n_fifo0 = [p.input_delay_steps for p in plants]
    P = np.zeros((B, 25 + 3 * nm))
    cols = [_arr(lambda p: p._sense_gain, plants), _arr(lambda p: p._att_sigma, plants),
            _arr(lambda p: p._gyro_sigma, plants), _arr(lambda b: b.k_att[1], bl),
            _arr(lambda b: b.rate_max[1], bl), _arr(lambda b: b.kp[1], bl),
            _arr(lambda b: b.ki_dt[1], bl), _arr(lambda b: b.kd_dt[1], bl),
            _arr(lambda b: b.i_max[1], bl), _arr(lambda b: b.u_max[1], bl),
            _arr(lambda b: b.d_gain, bl), _arr(lambda p: p._damping[1], plants),
            _arr(lambda p: p.thrust_total_n, plants), _arr(lambda p: p.mixer._k_t_inv, plants),
            _arr(lambda p: p.motor.offset_rad_s, plants),
            _arr(lambda p: p.motor.slope_rad_s_pct, plants),
            _arr(lambda p: p.motor.throttle_min_pct, plants),
            _arr(lambda p: p.motor.throttle_max_pct, plants),
            _arr(lambda p: p.motors.gain, plants), _arr(lambda p: p._iyy, plants),
            _arr(lambda p: p._pendulum_nm, plants), _arr(lambda p: p._load_pitch_nm, plants)]
    for c, v in enumerate(cols):
        P[:, c] = v
    P[:, 22] = n_fifo0
    P[:, 24] = k_delay
    P[:, 25:25 + nm] = _arr(lambda p: p.motors.d_pct, plants)
    P[:, 25 + nm:25 + 2 * nm] = _arr(lambda p: p.motors.mul, plants)
    P[:, 25 + 2 * nm:] = _arr(lambda p: p.motors.omega_rad_s, plants)
    M = np.stack([_arr(lambda p: p._k_pitch, plants), _arr(lambda p: p.mixer.inv_thrust, plants),
                  _arr(lambda p: p.mixer.inv_roll, plants),
                  _arr(lambda p: p.mixer.inv_pitch, plants),
                  _arr(lambda p: p.mixer.inv_yaw, plants),
                  _arr(lambda p: p._fifo_fill, plants)], axis=1)
    tlim = _arr(lambda p: p.torque_limit_nm, plants)
    # the reference per tick (the scalar Reference), the noise (the plant's generator, in its
    # blocks), the events (fired on the scalar plant: the state after those due at a step)
    ref = np.empty((B, n))
    for b, p in enumerate(plants):
        key = ("ref", p.reference.cfg, n, p.dt_s)
        if key not in _CACHE:
            _CACHE[key] = np.array([p.reference.euler_rad(k * p.dt_s)[1] for k in range(n)])
        ref[b] = _CACHE[key]
    noise = np.zeros((B, n, 2))
    for b, p in enumerate(plants):
        if p._gyro_sigma > 0.0 or p._att_sigma > 0.0:
            blocks = -(-2 * n // 4096)
            noise[b] = np.concatenate([p.rng.standard_normal(4096) for _ in range(blocks)]
                                      )[:2 * n].reshape(n, 2)
    ev_ptr, ev_step, ev_f, ev_m = [0], [], [], []
    for p in plants:
        for j in sorted(set(p.timeline.steps)):
            p._fire(j)
            ev_step.append(j)
            ev_f.append((p._iyy, p._pendulum_nm, p._load_pitch_nm))
            ev_m.append((list(p.motors.d_pct), list(p.motors.mul)))
        ev_ptr.append(len(ev_step))
    for b, (p, x) in enumerate(zip(plants, extra_delay_s)):
        p.extra_input_delay_s = x
        P[b, 23] = p.input_delay_steps
    aug = np.array([*a0.limit_nm, *a0.rate_nm_s, *a0.torque_limit_nm, subs, p0.physics_dt_s,
                    a0.config.explode_limit])
    LP, LA = _law_arrays(law, kind)
    key = ("tick", n, dt_ctl, a0.nominal_dt_s, a0.config, kind, law.p if law else None)
    if key not in _CACHE:
        _CACHE[key] = _ticks(n, dt_ctl, a0, law)
    tick = _CACHE[key]
    rec = np.zeros((6, B, n, 3))
    names = ()
    if kind == "l1":
        names = (*ESTIMATES, "omega_hat", "e")
    elif kind == "obs":
        names = (*_observer().GAINS, "omega_hat", "e")
    est = np.zeros((max(1, len(names)), B, n, 3))
    redo = np.zeros(B, dtype=np.bool_)
    fly(P, M, tlim, ref, noise, np.array(ev_ptr, dtype=np.int64),
        np.array(ev_step, dtype=np.int64), np.array(ev_f, float).reshape(-1, 3),
        np.array(ev_m, float).reshape(-1, 2, nm), tick, aug, {"l1": 1, "obs": 2}.get(kind, 0),
        LP, LA, _guard(a0.config), rec, est, redo)
    out = []
    for b in range(B):
        if redo[b]:
            out.append(None)
            continue
        out.append(engine.RunResult(
            scenario=scenarios[b].config.name, law=augs[b].kind, dt_s=dt_ctl, axis=1,
            t_s=tick[:, 0].copy(), euler_rad=rec[0, b], ref_rad=rec[1, b], omega_rad_s=rec[2, b],
            u_b_nm=rec[3, b], u_a_nm=rec[4, b], u_cmd_nm=rec[5, b],
            estimates={k: est[j, b] for j, k in enumerate(names)}, fault_latched=False))
    return out
