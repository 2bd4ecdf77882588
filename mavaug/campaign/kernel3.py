"""The batch core's compiled loop for the 3-DOF vehicle (``mode = "attitude"``, numba).

:func:`fly` is ``mavaug.engine.run``'s loop for a 3-DOF vehicle with any of its baselines
(``pid``, ``pd``, ``geometric``) written once more in plain scalar code, beside the pitch test-bed's
:mod:`mavaug.campaign.kernel`, whose augmenter, motor, FIFO and chatter-guard steps it shares.
What it adds is the plant of ``sitl_plant/sim.py``'s 3-DOF branch: the true attitude
(quaternion to ZYX Euler), the sensor lag and noise on three axes (six draws a tick), either
baseline of a 3-DOF vehicle (the cascade on three axes with the yaw error wrapped to [-pi, pi),
or the geometric controller on SO(3) of ``sitl_plant/baseline_geometric.py``), the delay
events that resize the torque FIFO at their physics step, the four-axis mixer, the
rotors' roll, pitch and yaw moments, the shift of the centre of mass under loads, and the
semi-implicit quaternion step of ``sitl_plant/dynamics.py`` (principal inertia unloaded, the
full J and J^-1 with loads). No fastmath: the same IEEE operations in the same order, so
tests/unit/test_campaign_batch3.py pins it to the scalar engine to 1e-9. Symbols and units:
``sitl_plant/dynamics.py``, ``sitl_plant/baseline.py``, ``sitl_plant/baseline_geometric.py``,
``sitl_plant/sim.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mavaug.campaign.kernel import (
    _delay_switch,
    _fifo,
    _motor,
    _ramp,
    _throttle,
    fifo_most,
    guard_trips,
)
from mavaug.laws.l1_kernel import step as _law_step
from mavaug.laws.mrac_kernel import step as _obs_step
from mavaug.laws.proj_kernel import clamp as _clamp

#: P's columns, per episode (filled by mavaug.campaign.batch3._plant_row): the sensor lag's
#: gain, attitude and gyro noise sigma (rad, rad/s), the D-filter gain, the total thrust (N),
#: 1 / k_T (s^2/N), the throttle map's offset (rad/s), slope (rad/s/%), limits (%), the motors'
#: lag gain, k_T (N s^2), the FIFO's length at the start and after the extra delay, the tick
#: the extra delay starts and the baseline's kind (1.0 geometric, 0.0 the cascade); from Q_AXES
#: rows of three (roll, pitch, yaw), the B_* rows; from Q_MOTORS, per motor d (%), multiplier,
#: speed (rad/s)
(Q_SENSE_GAIN, Q_ATT_SIGMA, Q_GYRO_SIGMA, Q_D_GAIN, Q_THRUST, Q_K_T_INV, Q_M_OFFSET, Q_M_SLOPE,
 Q_T_MIN, Q_T_MAX, Q_M_GAIN, Q_K_THRUST, Q_FIFO0, Q_FIFO_NEW, Q_K_DELAY, Q_GEOMETRIC) = range(16)
#: the per-axis rows: the cascade's k_att (1/s), rate limit (rad/s), kp, ki dt, kd / dt (zero for
#: the geometric baseline), the integrator's limit and the output limit (N m, both baselines),
#: the plant's principal inertia (kg m^2) and damping (N m s/rad), the geometric baseline's k_R
#: (N m/rad), k_Omega (N m s/rad) and its J (kg m^2, zero for the cascade)
(B_K_ATT, B_RATE_MAX, B_KP, B_KI_DT, B_KD_DT, B_I_MAX, B_U_MAX, B_INERTIA, B_DAMPING, B_K_R,
 B_K_OMEGA, B_J) = range(12)
B_ROWS = 12
Q_AXES = 16
Q_MOTORS = Q_AXES + 3 * B_ROWS
#: the rows of the per-motor table M: the roll, pitch, yaw moments per Omega^2 (N m s^2), the
#: mixer's inverse rows (thrust, roll, pitch, yaw) and the FIFO's fill (%)
M_ROWS = 8
#: an event row: loaded (1.0 or 0.0), c (m, 2), J (9), J^-1 (9), then d (%) and mul per motor,
#: and last the FIFO's length after a delay event at that physics step (-1: none)
EV_MOTORS = 21
_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def fly(P, M, tlim, ref, noise, ev_ptr, ev_step, ev, tick, aug, law_kind, LP, LA, guard, rec,
        est, redo):
    """Fly every episode b of the batch; fill ``rec`` (6, B, n, 3), ``est`` (ne, B, n, 3) and
    ``redo`` (B,) (True: the episode left the common path, to be flown by the scalar engine).

    P (B, Q_MOTORS + 3 nm) per-episode scalars (the ``Q_*`` columns), M (B, 8, nm) per-motor
    rows (M_ROWS), tlim (B, 3) torque limit (N m), ref (B, n, 3) the reference (rad),
    noise (B, n, 6) the plant's draws (attitude x3, gyro x3), the events (ev_ptr (B + 1,),
    ev_step (E,), ev (E, 22 + 2 nm), the state after the events due at that physics step),
    tick, aug, law_kind, LP, LA and guard as :func:`mavaug.campaign.kernel.fly` reads them.
    """
    for b in range(ref.shape[0]):
        e0, e1 = ev_ptr[b], ev_ptr[b + 1]
        redo[b] = not _episode(b, P[b], M[b], tlim[b], ref[b], noise[b], ev_step[e0:e1],
                               ev[e0:e1], tick, aug, law_kind, LP, LA, guard, rec, est)


@njit(cache=True)
def _episode(b, c, mrow, tlim, ref, noise, ev_step, ev, tick, aug, law_kind, LP, LA, guard,
             rec, est):
    """Episode ``b`` (c its P row, mrow its M rows); False when it leaves the common path."""
    n, nm, subs = ref.shape[0], mrow.shape[1], int(aug[9])
    n_fifo0, n_new, k_delay = int(c[Q_FIFO0]), int(c[Q_FIFO_NEW]), int(c[Q_K_DELAY])
    bl, geo = c[Q_AXES:Q_MOTORS].copy().reshape((B_ROWS, 3)), c[Q_GEOMETRIC] > 0.0
    mot = _motor_state(c, mrow)
    ring = _fifo(mrow[7], fifo_most(n_fifo0, n_new, ev) + subs + 4)
    wp, rp, ptr, head, trans = n_fifo0, 0, 0, 0, True
    quat, body = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(EV_MOTORS)  # body: loaded, c, J, J^-1
    om, eul, bs = np.zeros(3), np.zeros(3), np.zeros((6, 3))  # me, mo, integ, omf, sat, meas
    theta, hist, xa = LP[4].copy(), np.zeros((32, 6)), np.zeros(6)    # the law's state
    wh, sua, wprev, ubprev = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
    gb, ga, fprev, ee = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
    ua, ubp, applied = np.zeros(3), np.zeros(3), np.zeros(3)   # the augmenter's, N m
    ub, w, raw = np.zeros(3), np.zeros(3), np.zeros(3)
    use_guard = law_kind != 0 and guard[0] > 0.0
    gh, R = np.zeros((n if use_guard else 1, 3)), ring.shape[0]
    for k in range(n):
        if k == k_delay:
            rp = _delay_switch(ring, wp, rp, n_new, mrow[7])
        _quat_to_euler(quat, eul)
        if not _sense_baseline(k, eul, om, bs, ref[k], noise[k], c, bl, geo, w, ub):
            return False
        for i in range(3):
            applied[i] = _clamp(ubp[i] + ua[i], aug[6 + i]) - ubp[i]
            ubp[i] = ub[i]
        if law_kind == 1:
            _law_step(k, w, ub, applied, tick[k, 1], tick, LP, LA, theta, wh, sua, wprev,
                      ubprev, gb, ga, fprev, ee, hist, head, xa, raw)
        elif law_kind == 2:
            _obs_step(k, w, ub, applied, tick[k, 1], tick, LP, LA, theta, wh, sua, wprev,
                      ubprev, gb, ga, ee, hist, head, xa, raw)
        if law_kind != 0:
            head = (head + 1) % 32
            for i in range(3):
                if raw[i] - raw[i] != 0.0 or not (-aug[11] <= wh[i] <= aug[11]):
                    return False
        if use_guard:
            for i in range(3):
                gh[k, i] = _clamp(raw[i], aug[i])
            if (k + 1) % max(1, int(guard[6])) == 0 and guard_trips(gh, k, aug, guard):
                return False
        done = tick[k, 2] == 1.0
        for i in range(3):
            ua[i], ok = _ramp(raw[i], aug[i], aug[3 + i] * tick[k, 3], tick[k, 2], ua[i], trans)
            done = done and ok
        trans = trans and not done
        for i in range(3):
            rec[0, b, k, i], rec[1, b, k, i], rec[2, b, k, i] = eul[i], ref[k, i], w[i]
            rec[3, b, k, i], rec[4, b, k, i] = ub[i], ua[i]
            rec[5, b, k, i] = _clamp(ub[i] + ua[i], tlim[i])
        if law_kind != 0:
            ne = est.shape[0] - 2
            est[:ne, b, k], est[ne, b, k], est[ne + 1, b, k] = theta[:ne], wh, ee
        for m in range(nm):
            mot[3, m] = _throttle(c[Q_THRUST] * mrow[3, m] + rec[5, b, k, 0] * mrow[4, m]
                                  + rec[5, b, k, 1] * mrow[5, m] + rec[5, b, k, 2] * mrow[6, m],
                                  c[Q_K_T_INV], c[Q_M_OFFSET], c[Q_M_SLOPE], c[Q_T_MIN],
                                  c[Q_T_MAX])
        for j in range(k * subs, (k + 1) * subs):
            while ptr < ev_step.shape[0] and ev_step[ptr] <= j:
                _event(ev[ptr], mot, body)
                if ev[ptr, -1] >= 0.0:
                    rp = _delay_switch(ring, wp, rp, int(ev[ptr, -1]), mrow[7])
                ptr += 1
            wi, ri = wp % R, rp % R
            wp, rp = wp + 1, rp + 1
            for m in range(nm):
                ring[wi, m] = mot[3, m]
            _physics_step(ring[ri], mot, mrow, c, bl, body, quat, om, aug[10])
    return True


@njit(cache=True)
def _motor_state(c, mrow):
    """(4, nm) per motor: d (%), multiplier, speed (rad/s) from the P row, and this tick's
    throttle (%, set by the mixer)."""
    nm = mrow.shape[1]
    mot = np.zeros((4, nm))
    for m in range(nm):
        for r in range(3):
            mot[r, m] = c[Q_MOTORS + r * nm + m]
    return mot


@njit(cache=True)
def _quat_to_euler(qt, out):
    """dyn.quat_to_euler: the ZYX Euler angles (roll, pitch, yaw) of ``qt`` (w, x, y, z) into
    ``out``, rad."""
    w, x, y, z = qt[0], qt[1], qt[2], qt[3]
    out[0] = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    out[1] = math.asin(1.0 if s > 1.0 else (-1.0 if s < -1.0 else s))
    out[2] = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@njit(cache=True)
def _sense_baseline(k, eul, om, bs, ref_k, nz, c, bl, geo, w, ub):
    """Plant.sense and the baseline at tick ``k`` on three axes: from the true Euler angles
    ``eul`` (rad) and rates ``om`` (rad/s), the lagged measurements and the cascade's state
    ``bs`` (me, mo, integrator (N m), D-filter (rad/s), saturation side, the measured angles
    (rad)), the noise draws ``nz`` (6,) and the reference (rad); writes the measured rates ``w``
    (rad/s) and u_b ``ub`` (N m), the geometric baseline's when ``geo``. False when either is
    not finite (the augmenter's NaN guard)."""
    a_s, asg, gs = c[Q_SENSE_GAIN], c[Q_ATT_SIGMA], c[Q_GYRO_SIGMA]
    for ax in range(3):
        bs[0, ax] += a_s * (eul[ax] - bs[0, ax])
        bs[1, ax] += a_s * (om[ax] - bs[1, ax])
        th_m, q_m = bs[0, ax], bs[1, ax]
        if gs > 0.0 or asg > 0.0:
            th_m += asg * nz[ax]
            q_m += gs * nz[3 + ax]
        bs[5, ax], w[ax] = th_m, q_m
    if geo:
        _geometric(bs[5], w, ref_k, bl, ub)
    else:
        for ax in range(3):
            ub[ax] = _cascade(k, ax, bs, ref_k[ax] - bs[5, ax], w[ax], c[Q_D_GAIN], bl)
    ok = True
    for ax in range(3):
        ok = ok and w[ax] - w[ax] == 0.0 and ub[ax] - ub[ax] == 0.0
    return ok


@njit(cache=True)
def _cascade(k, ax, bs, err, q_m, d_gain, bl):
    """Baseline.step on axis ``ax``: the attitude error ``err`` (rad; yaw wrapped here), the
    measured rate ``q_m`` (rad/s), the state ``bs``; returns u_b, N m."""
    if ax == 2:
        err = (err + math.pi) % _TWO_PI - math.pi
    e = _clamp(bl[B_K_ATT, ax] * err, bl[B_RATE_MAX, ax]) - q_m
    wf_old = q_m if k == 0 else bs[3, ax]
    wf = wf_old + d_gain * (q_m - wf_old)
    bs[3, ax] = wf
    d_term = -bl[B_KD_DT, ax] * (wf - wf_old)
    s = bs[4, ax]
    if not (s > 0 and e > 0.0) and not (s < 0 and e < 0.0):
        bs[2, ax] = _clamp(bs[2, ax] + bl[B_KI_DT, ax] * e, bl[B_I_MAX, ax])
    u = bl[B_KP, ax] * e + bs[2, ax] + d_term
    u_max = bl[B_U_MAX, ax]
    if u > u_max:
        u, bs[4, ax] = u_max, 1.0
    elif u < -u_max:
        u, bs[4, ax] = -u_max, -1.0
    else:
        bs[4, ax] = 0.0
    return u


@njit(cache=True)
def _rotation_zyx(roll, pitch, yaw):
    """sitl_plant.baseline_geometric.rotation_zyx: R = Rz Ry Rx, body to world, row-major."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return (cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy,
            cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy,
            -sp, sr * cp, cr * cp)


@njit(cache=True)
def _geometric(em, w, ref_k, bl, ub):
    """GeometricBaseline.step: u_b (N m) into ``ub`` from the measured angles ``em`` (rad), the
    rates ``w`` (rad/s) and the reference (rad): e_R = 1/2 vee(R_d^T R - R^T R_d), then
    -k_R e_R - k_Omega Omega + Omega x (J Omega), clipped per axis."""
    r = _rotation_zyx(em[0], em[1], em[2])
    d = _rotation_zyx(ref_k[0], ref_k[1], ref_k[2])
    m21 = d[2] * r[1] + d[5] * r[4] + d[8] * r[7]       # M = R_d^T R, M_ij = sum_l d_li r_lj
    m12 = d[1] * r[2] + d[4] * r[5] + d[7] * r[8]
    m02 = d[0] * r[2] + d[3] * r[5] + d[6] * r[8]
    m20 = d[2] * r[0] + d[5] * r[3] + d[8] * r[6]
    m10 = d[1] * r[0] + d[4] * r[3] + d[7] * r[6]
    m01 = d[0] * r[1] + d[3] * r[4] + d[6] * r[7]
    e = (0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01))
    p, q, rr = w[0], w[1], w[2]
    jx, jy, jz = bl[B_J, 0], bl[B_J, 1], bl[B_J, 2]
    gyro = ((jz - jy) * q * rr, (jx - jz) * rr * p, (jy - jx) * p * q)
    for ax in range(3):
        ub[ax] = _clamp(-bl[B_K_R, ax] * e[ax] - bl[B_K_OMEGA, ax] * w[ax] + gyro[ax],
                        bl[B_U_MAX, ax])


@njit(cache=True)
def _event(row, mot, body):
    """The state after the events due at a physics step: ``row`` (22 + 2 nm,) loaded, c, J,
    J^-1 into ``body``, then d (%) and mul per motor into ``mot`` (the FIFO's length, last, is
    the episode loop's)."""
    nm = mot.shape[1]
    for r in range(EV_MOTORS):
        body[r] = row[r]
    for m in range(nm):
        mot[0, m] = row[EV_MOTORS + m]
        mot[1, m] = row[EV_MOTORS + nm + m]


@njit(cache=True)
def _physics_step(thr, mot, mrow, c, bl, body, quat, om, dt_s):
    """One physics step of Plant.advance's 3-DOF branch: the motors under the FIFO's throttles
    ``thr`` (%), the rotors' moments (N m, shifted to the centre of mass under loads) and
    dyn.attitude_step on ``quat`` and ``om`` (rad/s) over dt_s (s)."""
    tr = tp = ty = w2_sum = 0.0
    for m in range(mot.shape[1]):
        mot[2, m] = _motor(mot[2, m], mot[1, m] * thr[m] + mot[0, m], c[Q_T_MIN], c[Q_T_MAX],
                           c[Q_M_GAIN], c[Q_M_SLOPE], c[Q_M_OFFSET])
    for m in range(mot.shape[1]):
        w2 = mot[2, m] * mot[2, m]
        tr += mrow[0, m] * w2
        tp += mrow[1, m] * w2
        ty += mrow[2, m] * w2
        w2_sum += w2
    if body[0] > 0.0:
        f = c[Q_K_THRUST] * w2_sum
        tr, tp = tr + body[2] * f, tp + -body[1] * f
        a0, a1, a2 = _omega_dot_matrix(om, tr, tp, ty, body, bl)
    else:
        p, q, r = om[0], om[1], om[2]
        ix, iy, iz = bl[B_INERTIA, 0], bl[B_INERTIA, 1], bl[B_INERTIA, 2]
        ax, ay, az = bl[B_DAMPING, 0], bl[B_DAMPING, 1], bl[B_DAMPING, 2]
        a0 = (ax * p + tr - (iz - iy) * q * r) / ix
        a1 = (ay * q + tp - (ix - iz) * p * r) / iy
        a2 = (az * r + ty - (iy - ix) * p * q) / iz
    om[0], om[1], om[2] = om[0] + dt_s * a0, om[1] + dt_s * a1, om[2] + dt_s * a2
    _quat_integrate(quat, om, dt_s)


@njit(cache=True)
def _omega_dot_matrix(om, tr, tp, ty, body, bl):
    """dyn.euler_omega_dot_matrix: J^-1 (A omega + tau - omega x (J omega)), rad/s^2, J and
    J^-1 in ``body[3:12]`` and ``body[12:21]``."""
    p, q, r = om[0], om[1], om[2]
    j, v = body[3:12], body[12:21]
    hx = j[0] * p + j[1] * q + j[2] * r
    hy = j[3] * p + j[4] * q + j[5] * r
    hz = j[6] * p + j[7] * q + j[8] * r
    mx = bl[B_DAMPING, 0] * p + tr - (q * hz - r * hy)
    my = bl[B_DAMPING, 1] * q + tp - (r * hx - p * hz)
    mz = bl[B_DAMPING, 2] * r + ty - (p * hy - q * hx)
    return (v[0] * mx + v[1] * my + v[2] * mz, v[3] * mx + v[4] * my + v[5] * mz,
            v[6] * mx + v[7] * my + v[8] * mz)


@njit(cache=True)
def _quat_integrate(qt, om, dt_s):
    """dyn.quat_integrate in place: ``qt`` advanced by the body rates ``om`` over dt_s and
    normalised."""
    w, x, y, z = qt[0], qt[1], qt[2], qt[3]
    p, q, r = om[0], om[1], om[2]
    h = 0.5 * dt_s
    w, x, y, z = (w + h * (-x * p - y * q - z * r), x + h * (w * p + y * r - z * q),
                  y + h * (w * q - x * r + z * p), z + h * (w * r + x * q - y * p))
    nn = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    qt[0], qt[1], qt[2], qt[3] = w * nn, x * nn, y * nn, z * nn
