"""The batch core's packing for the 3-DOF vehicle: :mod:`mavaug.campaign.kernel3`'s inputs from
the scalar objects, and its records back into :class:`mavaug.engine.RunResult`.

Every constant is read from the plant's public fields (``Plant.attitude_constants``, its mixer,
motors and baseline, ``Plant.fire_due`` for the events) as :mod:`mavaug.campaign.batch` reads
``pitch_constants`` for the test-bed; the augmenter's and the law's come from
:mod:`mavaug.campaign.batch` itself. Shapes: (B, .) per episode, (B, n, 3) per tick and axis;
units as in the scalar code (rad, rad/s, N m, %, s).
"""

from __future__ import annotations

import math

import numpy as np

from mavaug import engine
from sitl_plant.baseline import Baseline
from sitl_plant.baseline_geometric import GeometricBaseline

#: the baselines :mod:`mavaug.campaign.kernel3` mirrors (``BaselineConfig.kind``)
COMPILED_BASELINES = ("pid", "pd", "geometric")
#: the plant's noise block (sitl_plant/sim.py draws standard normals 4096 at a time)
NOISE_BLOCK = 4096


def why_not(vehicle) -> str | None:
    """Why :mod:`mavaug.campaign.kernel3` does not fly ``vehicle``.

    Parameters
    ----------
    vehicle : mavaug.config.VehicleConfig
        A 3-DOF vehicle (``mode = "attitude"``).

    Returns
    -------
    str or None
        One phrase naming its baseline, or None when kernel3 flies it (pid, pd, geometric:
        every baseline a vehicle file may name today).
    """
    kind = vehicle.baseline.kind
    if kind not in COMPILED_BASELINES:
        return (f"the {vehicle.mode!r} vehicle's {kind!r} baseline is not compiled (the 3-DOF "
                f"batch core flies {', '.join(map(repr, COMPILED_BASELINES))})")
    return None


def usable(plant) -> bool:
    """Whether :mod:`mavaug.campaign.kernel3` flies ``plant`` exactly.

    Parameters
    ----------
    plant : sitl_plant.sim.Plant
        One episode's plant from ``engine.setup``.

    Returns
    -------
    bool
        True for a 3-DOF plant with the cascade or the geometric baseline.
    """
    return not plant.pitch_mode and type(plant.baseline) in (Baseline, GeometricBaseline)


def fifo_after(plant, fired) -> float:
    """The torque FIFO's length after events ``fired`` at one physics step, or -1.0 when none
    of them is a delay event (the last column of both kernels' event rows).

    Parameters
    ----------
    plant : sitl_plant.sim.Plant
        The scalar plant the packer fires the events on.
    fired : list of EventConfig
        What ``plant.fire_due`` returned for that step.

    Returns
    -------
    float
        ``plant.input_delay_steps`` (physics steps) after a delay event, else -1.0.
    """
    return float(plant.input_delay_steps) if any(e.kind == "delay" for e in fired) else -1.0


def _plant_row(p, kernel3) -> np.ndarray:
    """One episode's row of P (kernel3's ``Q_*`` layout), from the plant's public fields
    before any event."""
    c, bl, m, nm = p.attitude_constants, p.baseline, p.motor, p.n_motors
    geo = isinstance(bl, GeometricBaseline)
    row = np.zeros(kernel3.Q_MOTORS + 3 * nm)
    row[:kernel3.Q_FIFO_NEW] = (
        c.sense_gain, c.attitude_sigma_rad, c.gyro_sigma_rad_s, 0.0 if geo else bl.d_gain,
        p.thrust_total_n, p.mixer.k_thrust_inv, m.offset_rad_s, m.slope_rad_s_pct,
        m.throttle_min_pct, m.throttle_max_pct, p.motors.gain, c.k_thrust_n_s2,
        p.input_delay_steps)
    row[kernel3.Q_GEOMETRIC] = 1.0 if geo else 0.0
    rows = np.zeros((kernel3.B_ROWS, 3))
    if geo:
        rows[kernel3.B_K_R], rows[kernel3.B_K_OMEGA], rows[kernel3.B_J] = (
            bl.k_r, bl.k_omega, bl.inertia)
    else:
        rows[:kernel3.B_U_MAX] = (bl.k_att, bl.rate_max, bl.kp, bl.ki_dt, bl.kd_dt, bl.i_max)
    rows[kernel3.B_U_MAX], rows[kernel3.B_INERTIA] = bl.u_max, c.inertia_kg_m2
    rows[kernel3.B_DAMPING] = c.damping_nm_s_rad
    row[kernel3.Q_AXES:kernel3.Q_MOTORS] = rows.ravel()
    row[kernel3.Q_MOTORS:kernel3.Q_MOTORS + nm] = p.motors.d_pct
    row[kernel3.Q_MOTORS + nm:kernel3.Q_MOTORS + 2 * nm] = p.motors.mul
    row[kernel3.Q_MOTORS + 2 * nm:] = p.motors.omega_rad_s
    return row


def _motor_rows(p) -> np.ndarray:
    """(8, nm): per motor the roll, pitch, yaw moments per Omega^2, the mixer's inverse rows
    (thrust, roll, pitch, yaw) and the FIFO's fill."""
    c, mx = p.attitude_constants, p.mixer
    return np.array([c.k_roll_nm_s2, c.k_pitch_nm_s2, c.k_yaw_nm_s2, mx.inv_thrust, mx.inv_roll,
                     mx.inv_pitch, mx.inv_yaw, c.fifo_fill_pct], dtype=float)


def _events(plants, kernel3):
    """The events of every episode, fired on its scalar plant: (ev_ptr (B + 1,), ev_step (E,),
    ev (E, 22 + 2 nm): loaded, c, J, J^-1, then d and mul per motor, and the FIFO's length
    after a delay event (-1: none)), the state after those due at each physics step."""
    nm = plants[0].n_motors
    ev_ptr, ev_step, ev = [0], [], []
    for p in plants:
        for j in sorted(set(p.timeline.steps)):
            fired = p.fire_due(j)
            c = p.attitude_constants
            loaded = c.inertia_matrix is not None
            ev_step.append(j)
            ev.append((1.0 if loaded else 0.0, *c.com_xy_m,
                       *(c.inertia_matrix if loaded else (0.0,) * 9),
                       *(c.inertia_inv if loaded else (0.0,) * 9), *p.motors.d_pct,
                       *p.motors.mul, fifo_after(p, fired)))
        ev_ptr.append(len(ev_step))
    return (np.array(ev_ptr, dtype=np.int64), np.array(ev_step, dtype=np.int64),
            np.array(ev, float).reshape(-1, kernel3.EV_MOTORS + 2 * nm + 1))


def _reference_and_noise(plants, n, cache):
    """ref (B, n, 3) the reference per tick (the scalar Reference), rad; noise (B, n, 6) the
    plant's generator's draws, six a tick in its blocks of 4096 (the last 4 of a block unused,
    as Plant.sense refills when fewer than 6 are left)."""
    B = len(plants)
    ref = np.empty((B, n, 3))
    for b, p in enumerate(plants):
        key = ("ref3", p.reference.cfg, n, p.dt_s)
        if key not in cache:
            cache[key] = np.array([p.reference.euler_rad(k * p.dt_s) for k in range(n)])
        ref[b] = cache[key]
    noise = np.zeros((B, n, 6))
    per = NOISE_BLOCK // 6
    for b, p in enumerate(plants):
        c = p.attitude_constants
        if c.gyro_sigma_rad_s > 0.0 or c.attitude_sigma_rad > 0.0:
            blocks = -(-n // per)
            noise[b] = np.concatenate([p.rng.standard_normal(NOISE_BLOCK)[:6 * per].reshape(
                per, 6) for _ in range(blocks)])[:n]
    return ref, noise


def compiled(scenarios, plants, augs, mod, extra_delay_s, delay_onset_s, shared):
    """Fly one chunk of 3-DOF episodes with :func:`mavaug.campaign.kernel3.fly`; None for an
    episode to redo.

    Parameters
    ----------
    scenarios, plants, augs : list
        Each episode's scenario, its plant and augmenter from ``engine.setup``.
    mod : module
        The law's kernel module (``mavaug/laws/*_kernel.py``).
    extra_delay_s, delay_onset_s : list of float
        Each episode's extra input delay and its onset, s.
    shared : callable
        ``shared(n, dt_s) -> (tick, aug, LP, LA, guard, cache)``: what
        :mod:`mavaug.campaign.batch` prepares for both kernels (per-tick values, the
        augmenter's limits, the law's packed parameters, the chatter guard's settings, its
        per-process cache).

    Returns
    -------
    list of engine.RunResult or None
        One per episode, None where the scalar engine must fly it.
    """
    from mavaug.campaign import kernel3

    B, p0, a0 = len(plants), plants[0], augs[0]
    dt_ctl = p0.dt_s
    n = int(round(scenarios[0].config.duration_s / dt_ctl))
    tick, aug, LP, LA, guard, cache = shared(n, dt_ctl)
    P = np.stack([_plant_row(p, kernel3) for p in plants])
    P[:, kernel3.Q_K_DELAY] = [max(0, int(math.ceil(o / dt_ctl - 1e-9))) for o in delay_onset_s]
    M = np.stack([_motor_rows(p) for p in plants])
    tlim = np.array([p.torque_limit_nm for p in plants], dtype=float)
    ref, noise = _reference_and_noise(plants, n, cache)
    events = _events(plants, kernel3)
    for b, (p, x) in enumerate(zip(plants, extra_delay_s)):
        p.extra_input_delay_s = x
        P[b, kernel3.Q_FIFO_NEW] = p.input_delay_steps
    rec = np.zeros((6, B, n, 3))
    names = mod.estimate_names(a0.law)
    est = np.zeros((max(1, len(names)), B, n, 3))
    redo = np.zeros(B, dtype=np.bool_)
    kernel3.fly(P, M, tlim, ref, noise, *events, tick, aug, mod.CODE, LP, LA, guard, rec, est,
                redo)
    axis = [engine.AXIS_INDEX[sc.config.reference.axis] for sc in scenarios]
    return [None if redo[b] else engine.RunResult(
        scenario=scenarios[b].config.name, law=augs[b].kind, dt_s=dt_ctl, axis=axis[b],
        t_s=tick[:, 0].copy(), euler_rad=rec[0, b], ref_rad=rec[1, b], omega_rad_s=rec[2, b],
        u_b_nm=rec[3, b], u_a_nm=rec[4, b], u_cmd_nm=rec[5, b],
        estimates={k: est[j, b] for j, k in enumerate(names)}, fault_latched=False)
        for b in range(B)]
