"""The batch core: many episodes of one law, flown one after the other by a compiled loop.

It flies exactly what :func:`mavaug.engine.run` flies, tick for tick, for the pitch test-bed:
the plant of ``sitl_plant/sim.py`` (sensor lag and noise, the reference, the baseline, the
saturation, the mixer, the torque-delay FIFO, the motors, the events, the rigid body with the
loads' weight and inertia), the safety wrapper of ``mavaug/augmenter.py`` (dt clamp, ramp, rate
limit, u_a limit, NaN guard, fault latch) and the law, through the compiled step registered
with it (mavaug/laws/registry.py: ``l1``, ``mrac`` and ``off`` have theirs beside them,
``mavaug/laws/*_kernel.py``). The same operations in the same order, so a test pins it to the
scalar engine to 1e-9 (tests/unit/test_campaign_batch.py).

One source of truth for the numbers: every parameter is read from public, named fields of the
scalar objects (``engine.setup``'s Plant (``pitch_constants``, ``fire_due``), its mixer, motors
and baseline, the Augmenter, the law's params packed by its kernel's ``pack``, ``Reference``,
``ActuatorModel.coefficients``) into the ``P_*`` columns of :mod:`mavaug.campaign.kernel`, and
whatever leaves the common path (a non-finite sample, a law state the augmenter would reset and
latch, a chatter guard that trips) is flown again by the scalar engine for that episode. A 3-DOF
vehicle (``mode = "attitude"``) with any of its baselines (the pid and pd cascade, the
geometric controller) flies the same way through :mod:`mavaug.campaign.batch3` and
:mod:`mavaug.campaign.kernel3`. A delay event of the scenario resizes both kernels' FIFO at its
physics step. A law without a kernel, or a 3-DOF vehicle with a baseline kind kernel3 does not
list, is flown by the scalar engine as a whole (:func:`scalar_reason` says why; the campaign's
log prints it). Shapes: (B, .) per
episode, (B, n, 3) per tick and axis; units as in the scalar code (rad, rad/s, N m, %, s).
"""

from __future__ import annotations

import math

import numpy as np

from mavaug import engine
from mavaug.campaign import batch3
from mavaug.config import LawFile, Scenario, VehicleConfig
from mavaug.laws import registry
from mavaug.laws.actuator import ActuatorModel


#: episodes flown so far in this process by the compiled kernel and by the scalar engine
FLOWN = {"compiled": 0, "scalar": 0}
#: what depends on the time step or the reference alone, per process (small: a few keys)
_CACHE: dict = {}
#: episodes flown per kernel call (bounds the memory of the per-tick records)
CHUNK = 32


def _kernel(law, name: str | None = None):
    """(the kernel module, None) of ``law``, registered under ``name`` (default: its kind), or
    (None, why): no kernel registered, it does not import, or its step is not the law's."""
    name = law.kind if name is None else name
    mod, why = registry.kernel(name)
    if mod is None:
        return None, why
    why = mod.usable(law)
    return (None, f"law {name!r}: {why}") if why else (mod, None)


def _known(law, name: str | None = None) -> str | None:
    """The name of the kernel module that flies ``law`` ('l1', 'mrac', 'off': the law's name
    in the registry), None when the scalar engine must (:func:`_kernel`)."""
    mod, _ = _kernel(law, name)
    return None if mod is None else mod.__name__.rsplit(".", 1)[1].removesuffix("_kernel")


def _scalar(scenario, law_file, vehicle, extra_s, onset_s):
    FLOWN["scalar"] += 1
    return engine.run(scenario, law_file, vehicle=vehicle, extra_delay_s=extra_s,
                      extra_delay_onset_s=onset_s)


def scalar_reason(law_file: LawFile, vehicle: VehicleConfig) -> str | None:
    """Why the batch core flies ``law_file``'s law on ``vehicle`` with the scalar engine.

    Parameters
    ----------
    law_file : mavaug.config.LawFile
        The law's file; ``law_file.law.kind`` names it in the registry.
    vehicle : mavaug.config.VehicleConfig
        The vehicle the campaign flies.

    Returns
    -------
    str or None
        One phrase naming the law (or the vehicle's mode) and the reason; None when the
        law's kernel flies it (:func:`_kernel`).
    """
    name = law_file.law.kind
    why = None if vehicle.mode == "pitch" else batch3.why_not(vehicle)
    if why:
        return f"law {name!r}: {why}"
    return _kernel(registry.make_law(law_file.law, vehicle), name)[1]


def run_batch(scenarios: list[Scenario], law_file: LawFile, vehicles: list[VehicleConfig],
              extra_delay_s: list[float], delay_onset_s: list[float]) -> list[engine.RunResult]:
    """Fly episode b = (scenarios[b], vehicles[b], extra_delay_s[b] from delay_onset_s[b]) with
    ``law_file``, for every b at once; the same results as :func:`mavaug.engine.run` with
    ``vehicle=vehicles[b], extra_delay_s=..., extra_delay_onset_s=...``.

    Parameters
    ----------
    scenarios : list of Scenario
        Each episode's scenario.
    law_file : LawFile
        The law all of them fly.
    vehicles : list of VehicleConfig
        Each episode's plant vehicle.
    extra_delay_s, delay_onset_s : list of float
        Each episode's extra input delay and its onset, s.

    Returns
    -------
    list of engine.RunResult
        One run per episode, in order (the scalar engine's where the compiled step does not
        apply).
    """
    B = len(scenarios)
    setups = [engine.setup(sc, law_file, sc.config, v) for sc, v in zip(scenarios, vehicles)]
    plants = [p for p, _ in setups]
    augs = [a for _, a in setups]
    p0, a0 = plants[0], augs[0]
    name = law_file.law.kind
    mod, _ = _kernel(a0.law, name)
    same = all((p.pitch_mode or batch3.usable(p)) and p.pitch_mode == p0.pitch_mode
               and p.dt_s == p0.dt_s and p.substeps == p0.substeps
               and p.n_motors == p0.n_motors and sc.config.duration_s ==
               scenarios[0].config.duration_s for p, sc in zip(plants, scenarios))
    if mod is not None and mod.CODE != 0:
        same = same and all(_kernel(a.law, name)[0] is mod and a.law.p == a0.law.p
                            for a in augs)
    if mod is None or not same or not a0.engaged:
        return [_scalar(*x) for x in zip(scenarios, [law_file] * B, vehicles, extra_delay_s,
                                         delay_onset_s)]
    res = []
    for lo in range(0, B, CHUNK):
        hi = min(B, lo + CHUNK)
        res += (_compiled if p0.pitch_mode else _compiled3)(
            scenarios[lo:hi], plants[lo:hi], augs[lo:hi], mod, extra_delay_s[lo:hi],
            delay_onset_s[lo:hi])
    redo = [b for b, r in enumerate(res) if r is None]
    FLOWN["compiled"] += B - len(redo)
    for b in redo:
        res[b] = _scalar(scenarios[b], law_file, vehicles[b], extra_delay_s[b], delay_onset_s[b])
    return res


def _ticks(n: int, dt_ctl: float, aug, law) -> np.ndarray:
    """Per tick, what the augmenter and the law compute from the time step alone (the same for
    every episode): t, dt, the ramp gain, the output dt, the actuator model's coefficients and
    the predictor's exp(pole dt) and (exp(pole dt) - 1) / pole, pole = K0 A0 + L (1/s)."""
    cfg = aug.config
    out = np.zeros((n, 13))
    act = ActuatorModel(law.p.actuator_lag_s, law.p.actuator_delay_s, n=1) if law else None
    poles = law.p.pole_1_s if law else ()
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
            out[k, 4:7] = act.coefficients(dt)
            out[k, 7:10] = [math.exp(a * dt) for a in poles]
            out[k, 10:13] = [(math.exp(a * dt) - 1.0) / a for a in poles]
    return out


def _guard(cfg) -> np.ndarray:
    """The chatter guard's settings for :func:`mavaug.campaign.kernel.guard_trips` (7,): on,
    window_ticks, autocorr_max, min_step_frac, swing_ticks, swing_switches, check_every."""
    g = cfg.chatter()
    return np.array([1.0 if cfg.chatter_guard else 0.0, g.window_ticks, g.autocorr_max,
                     g.min_step_frac, g.swing_ticks, g.swing_switches, g.check_every])


def _plant_row(p, kernel) -> np.ndarray:
    """One episode's row of P (mavaug.campaign.kernel's ``P_*`` layout), from the plant's
    public fields before any event: the sensors, the pitch baseline, the motors and mixer,
    the rigid body, the FIFO's length now and the motors' d, multiplier and speed."""
    c, bl, m, nm = p.pitch_constants, p.baseline, p.motor, p.n_motors
    row = np.zeros(kernel.P_MOTORS + 3 * nm)
    row[kernel.P_SENSE_GAIN], row[kernel.P_ATT_SIGMA] = c.sense_gain, c.attitude_sigma_rad
    row[kernel.P_GYRO_SIGMA], row[kernel.P_K_ATT], row[kernel.P_RATE_MAX] = (
        c.gyro_sigma_rad_s, bl.k_att[1], bl.rate_max[1])
    row[kernel.P_KP], row[kernel.P_KI_DT], row[kernel.P_KD_DT] = bl.kp[1], bl.ki_dt[1], bl.kd_dt[1]
    row[kernel.P_I_MAX], row[kernel.P_U_MAX], row[kernel.P_D_GAIN] = (
        bl.i_max[1], bl.u_max[1], bl.d_gain)
    row[kernel.P_DAMPING], row[kernel.P_THRUST] = c.damping_nm_s_rad[1], p.thrust_total_n
    row[kernel.P_K_T_INV], row[kernel.P_M_OFFSET] = p.mixer.k_thrust_inv, m.offset_rad_s
    row[kernel.P_M_SLOPE], row[kernel.P_T_MIN], row[kernel.P_T_MAX] = (
        m.slope_rad_s_pct, m.throttle_min_pct, m.throttle_max_pct)
    row[kernel.P_M_GAIN], row[kernel.P_IYY] = p.motors.gain, c.iyy_kg_m2
    row[kernel.P_PENDULUM], row[kernel.P_LOAD] = c.pendulum_nm, c.load_pitch_nm
    row[kernel.P_FIFO0] = p.input_delay_steps
    row[kernel.P_MOTORS:kernel.P_MOTORS + nm] = p.motors.d_pct
    row[kernel.P_MOTORS + nm:kernel.P_MOTORS + 2 * nm] = p.motors.mul
    row[kernel.P_MOTORS + 2 * nm:] = p.motors.omega_rad_s
    return row


def _motor_rows(p) -> np.ndarray:
    """(6, nm): per motor the pitch moment per Omega^2, the mixer's inverse rows (thrust, roll,
    pitch, yaw) and the FIFO's fill (mavaug.campaign.kernel.fly's M)."""
    c, mx = p.pitch_constants, p.mixer
    return np.array([c.k_pitch_nm_s2, mx.inv_thrust, mx.inv_roll, mx.inv_pitch, mx.inv_yaw,
                     c.fifo_fill_pct], dtype=float)


def _events(plants):
    """The events of every episode, fired on its scalar plant: (ev_ptr (B + 1,), ev_step (E,),
    ev (E, 4 + 2 nm): I_yy, the pendulum and load moments, then d and mul per motor, and the
    FIFO's length after a delay event (-1: none)), the state after those due at each physics
    step."""
    nm = plants[0].n_motors
    ev_ptr, ev_step, ev = [0], [], []
    for p in plants:
        for j in sorted(set(p.timeline.steps)):
            fired = p.fire_due(j)
            c = p.pitch_constants
            ev_step.append(j)
            ev.append((c.iyy_kg_m2, c.pendulum_nm, c.load_pitch_nm, *p.motors.d_pct,
                       *p.motors.mul, batch3.fifo_after(p, fired)))
        ev_ptr.append(len(ev_step))
    return (np.array(ev_ptr, dtype=np.int64), np.array(ev_step, dtype=np.int64),
            np.array(ev, float).reshape(-1, 4 + 2 * nm))


def _reference_and_noise(plants, n):
    """ref (B, n) the pitch reference per tick (the scalar Reference), rad; noise (B, n, 2)
    the plant's generator's draws, in its blocks of 4096."""
    B = len(plants)
    ref = np.empty((B, n))
    for b, p in enumerate(plants):
        key = ("ref", p.reference.cfg, n, p.dt_s)
        if key not in _CACHE:
            _CACHE[key] = np.array([p.reference.euler_rad(k * p.dt_s)[1] for k in range(n)])
        ref[b] = _CACHE[key]
    noise = np.zeros((B, n, 2))
    for b, p in enumerate(plants):
        c = p.pitch_constants
        if c.gyro_sigma_rad_s > 0.0 or c.attitude_sigma_rad > 0.0:
            blocks = -(-2 * n // 4096)
            noise[b] = np.concatenate([p.rng.standard_normal(4096) for _ in range(blocks)]
                                      )[:2 * n].reshape(n, 2)
    return ref, noise


def _compiled(scenarios, plants, augs, mod, extra_delay_s, delay_onset_s):
    """Fly one chunk with :func:`mavaug.campaign.kernel.fly`; None for an episode to redo."""
    from mavaug.campaign import kernel

    B = len(plants)
    p0, a0 = plants[0], augs[0]
    dt_ctl, subs = p0.dt_s, p0.substeps
    n = int(round(scenarios[0].config.duration_s / dt_ctl))
    law = a0.law if mod.CODE != 0 else None
    P = np.stack([_plant_row(p, kernel) for p in plants])
    P[:, kernel.P_K_DELAY] = [max(0, int(math.ceil(o / dt_ctl - 1e-9))) for o in delay_onset_s]
    M = np.stack([_motor_rows(p) for p in plants])
    tlim = np.array([p.torque_limit_nm for p in plants], dtype=float)
    ref, noise = _reference_and_noise(plants, n)
    events = _events(plants)
    for b, (p, x) in enumerate(zip(plants, extra_delay_s)):
        p.extra_input_delay_s = x
        P[b, kernel.P_FIFO_NEW] = p.input_delay_steps
    aug = np.array([*a0.limit_nm, *a0.rate_nm_s, *a0.torque_limit_nm, subs, p0.physics_dt_s,
                    a0.config.explode_limit])
    LP, LA = mod.pack(a0.law)
    key = ("tick", n, dt_ctl, a0.nominal_dt_s, a0.config, mod.CODE, law.p if law else None)
    if key not in _CACHE:
        _CACHE[key] = _ticks(n, dt_ctl, a0, law)
    tick = _CACHE[key]
    rec = np.zeros((6, B, n, 3))
    names = mod.estimate_names(a0.law)
    est = np.zeros((max(1, len(names)), B, n, 3))
    redo = np.zeros(B, dtype=np.bool_)
    kernel.fly(P, M, tlim, ref, noise, *events, tick, aug, mod.CODE, LP, LA, _guard(a0.config),
               rec, est, redo)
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


def _compiled3(scenarios, plants, augs, mod, extra_delay_s, delay_onset_s):
    """Fly one chunk of 3-DOF episodes with :func:`mavaug.campaign.batch3.compiled` (the
    augmenter's and the law's inputs prepared here, as :func:`_compiled` does)."""
    a0, p0 = augs[0], plants[0]
    law = a0.law if mod.CODE != 0 else None

    def shared(n, dt_ctl):
        aug = np.array([*a0.limit_nm, *a0.rate_nm_s, *a0.torque_limit_nm, p0.substeps,
                        p0.physics_dt_s, a0.config.explode_limit])
        key = ("tick", n, dt_ctl, a0.nominal_dt_s, a0.config, mod.CODE, law.p if law else None)
        if key not in _CACHE:
            _CACHE[key] = _ticks(n, dt_ctl, a0, law)
        return (_CACHE[key], aug, *mod.pack(a0.law), _guard(a0.config), _CACHE)

    return batch3.compiled(scenarios, plants, augs, mod, extra_delay_s, delay_onset_s, shared)
