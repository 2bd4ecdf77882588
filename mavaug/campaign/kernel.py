"""The compiled per-tick loop of the batch core (numba): plant, augmenter and law, one episode
after another, each exactly as the scalar code steps it.

:func:`fly` is ``mavaug.engine.run``'s loop for the pitch test-bed written once more in plain
scalar code that numba compiles (no fastmath: the same IEEE operations in the same order, and
``math.exp`` / ``sin`` / ``cos`` from the same libm), with every constant prepared by
:mod:`mavaug.campaign.batch` from the scalar objects. What depends only on the time step (the
augmenter's dt, ramp gain and output dt, the predictor's exp((K0 A0 + L) dt), the actuator
model's coefficients) is the same for every episode and is computed before, in Python, per tick.
The law steps are beside their laws (:mod:`mavaug.laws.l1_kernel`,
:mod:`mavaug.laws.mrac_kernel`). Symbols and units: ``sitl_plant/sim.py``,
``mavaug/augmenter.py``, ``mavaug/laws/l1.py``.

The steps of an episode are named functions, and arrays cross a call only where they must: a
step on scalars costs nothing once compiled, each array argument of a call in the per-tick loop
about 30 ns (the record of the estimates as a function of four arrays cost 20 % of the L1
episode, the physics steps as one function of four 25 % of the off law's), so the steps take
and return scalars and those two stay in the loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# An episode's steps (_episode): per tick the extra delay's switch (_delay_switch), the sensors
# and the baseline (_sense_baseline), the augmenter (the u_a applied, the law's step and its
# checks, the chatter guard, the ramp and limits of _ramp), the record, the mixer (_throttle)
# and the physics steps (the events due, _event, and a delay event's _delay_switch; the torque
# FIFO; _motor; _rigid_body).

from mavaug.laws.l1_kernel import step as _law_step
from mavaug.laws.mrac_kernel import step as _obs_step
from mavaug.laws.proj_kernel import clamp as _clamp

#: P's columns, per episode (filled by mavaug.campaign.batch._plant_row): the sensor lag's gain,
#: attitude and gyro noise sigma (rad, rad/s); the pitch baseline's k_att (1/s), rate limit
#: (rad/s), kp, ki dt, kd / dt, integrator and output limits (N m) and D-filter gain; the pitch
#: damping (N m s/rad); the total thrust (N); 1 / k_T (s^2/N); the throttle map's offset
#: (rad/s), slope (rad/s/%), limits (%); the motors' lag gain (-); I_yy (kg m^2), the pendulum
#: and the loads' moments (N m); the FIFO's length at the start and after the extra delay, and
#: the tick the extra delay starts; from P_MOTORS, per motor d (%), multiplier, speed (rad/s)
(P_SENSE_GAIN, P_ATT_SIGMA, P_GYRO_SIGMA, P_K_ATT, P_RATE_MAX, P_KP, P_KI_DT, P_KD_DT, P_I_MAX,
 P_U_MAX, P_D_GAIN, P_DAMPING, P_THRUST, P_K_T_INV, P_M_OFFSET, P_M_SLOPE, P_T_MIN, P_T_MAX,
 P_M_GAIN, P_IYY, P_PENDULUM, P_LOAD, P_FIFO0, P_FIFO_NEW, P_K_DELAY) = range(25)
P_MOTORS = 25


@njit(cache=True)
def guard_trips(gh, k, lim_nm, G):
    """The chatter guard's check at tick ``k`` (:meth:`mavaug.chatter.ChatterGuard._check` on
    every axis, the same sums in the same order): True when it would trip.

    gh (n, 3) the guard's inputs, the law's u clamped to the u_a limit, N m, ticks 0 .. k;
    lim_nm (3,) the u_a limit per axis, N m (an axis at 0 is not watched); G (7,) on,
    window_ticks, autocorr_max, min_step_frac, swing_ticks, swing_switches, check_every.
    """
    W, amax, msf, S, sw = int(G[1]), G[2], G[3], int(G[4]), int(G[5])
    m = min(max(W, S), k + 1)
    if m < min(W, S):
        return False
    for i in range(3):
        lim = lim_nm[i]
        if not lim > 0.0:
            continue
        hi = lo = gh[k - m + 1, i]
        for j in range(k - m + 2, k + 1):
            v = gh[j, i]
            hi = v if v > hi else hi
            lo = v if v < lo else lo
        edge = 0.98 * lim
        if hi - lo >= msf * lim and m >= W and _chatters(gh, k - W + 1, W, i, lim, amax, msf):
            return True
        if hi >= edge and lo <= -edge and m >= S and _swings(gh, k - S + 1, S, i, edge, sw):
            return True
    return False


@njit(cache=True)
def _chatters(gh, j0, n, i, lim, amax, msf):
    """ChatterGuard._chatter on gh[j0:j0 + n, i]: lag-1 autocorrelation below ``amax`` and
    RMS step at least ``msf`` of ``lim``."""
    s = 0.0
    for j in range(j0, j0 + n):
        s += gh[j, i]
    mean = s / n
    var = 0.0
    for j in range(j0, j0 + n):
        d = gh[j, i] - mean
        var += d * d
    if var <= 0.0:
        return False
    c = 0.0
    st = 0.0
    for j in range(j0 + 1, j0 + n):
        c += (gh[j, i] - mean) * (gh[j - 1, i] - mean)
        dd = gh[j, i] - gh[j - 1, i]
        st += dd * dd
    return c / var < amax and math.sqrt(st / (n - 1)) >= msf * lim


@njit(cache=True)
def _swings(gh, j0, n, i, edge, sw):
    """ChatterGuard._swing on gh[j0:j0 + n, i]: on +-edge on half the ticks or more, with at
    least ``sw`` switches of side."""
    ns = 0
    switches = 0
    prev = 0
    for j in range(j0, j0 + n):
        v = gh[j, i]
        if abs(v) >= edge:
            side = 1 if v >= edge else -1
            if ns > 0 and side != prev:
                switches += 1
            prev = side
            ns += 1
    return 2 * ns >= n and switches >= sw


@njit(cache=True)
def fly(P, M, tlim, ref, noise, ev_ptr, ev_step, ev, tick, aug, law_kind, LP, LA, guard, rec,
        est, redo):
    """Fly every episode b of the batch; fill ``rec`` (6, B, n, 3), ``est`` (7, B, n, 3) and
    ``redo`` (B,) (True: the episode left the common path, to be flown by the scalar engine).

    P (B, P_MOTORS + 3 nm) per-episode scalars (the ``P_*`` columns), M (B, 6, nm) per-motor
    rows (k_pitch, the mixer's inverse rows, the FIFO fill), tlim (B, 3), ref (B, n),
    noise (B, n, 2), the events (ev_ptr (B + 1,), ev_step (E,), ev (E, 4 + 2 nm): I_yy, the
    pendulum and load moments, then d and mul per motor, the state after the events due at
    that physics step, and last the FIFO's length after a delay event there (-1: none)),
    tick (n, 13) per-tick values shared by all episodes (t, dt, gain, dt_out, the actuator
    model's phi, n, frac, the predictor's phi x3 and psi x3), aug (12,)
    the augmenter's u_a limit x3, rate x3, torque limit x3, substeps, physics dt, explode
    limit; law_kind the law step's CODE (0 none, 1 L1, 2 MRAC) and LP, LA its packed
    parameters (mavaug/laws/l1_kernel.py); guard (7,) the chatter guard's settings
    (:func:`guard_trips`; on when guard[0] > 0: an episode whose guard trips leaves the common
    path, the scalar augmenter latches its fault).
    """
    for b in range(ref.shape[0]):
        e0, e1 = ev_ptr[b], ev_ptr[b + 1]
        redo[b] = not _episode(b, P[b], M[b], tlim[b], ref[b], noise[b], ev_step[e0:e1],
                               ev[e0:e1], tick, aug, law_kind, LP, LA, guard, rec, est)


@njit(cache=True)
def _episode(b, c, mrow, tlim, ref, noise, ev_step, ev, tick, aug, law_kind, LP, LA, guard,
             rec, est):
    """Episode ``b`` (c its P row, mrow its M rows; its steps: the comment at the top of this
    module); False when it leaves the common path."""
    n, nm, subs = ref.shape[0], mrow.shape[1], int(aug[9])
    (a_s, asg, gs, k_att, rmax, bkp, ki_dt, kd_dt, i_max, u_max, d_gain, ayy, thrust, k_inv,
     m_q, m_slope, t_lo, t_hi, m_gain, iyy, pend, loadm) = c[:P_FIFO0]
    n_fifo0, n_new, k_delay = int(c[P_FIFO0]), int(c[P_FIFO_NEW]), int(c[P_K_DELAY])
    mot, ring = _motor_state(c, mrow), _fifo(mrow[5], fifo_most(n_fifo0, n_new, ev) + subs + 4)
    wp, rp, ptr, head, trans = n_fifo0, 0, 0, 0, True
    th = q = me = mo = integ = omf = sat = 0.0
    theta, hist, xa = LP[4].copy(), np.zeros((32, 6)), np.zeros(6)    # the law's state
    wh, sua, wprev, ubprev = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
    gb, ga, fprev, ee = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
    ua, ubp, applied = np.zeros(3), np.zeros(3), np.zeros(3)   # the augmenter's, N m
    ub, w, raw = np.zeros(3), np.zeros(3), np.zeros(3)
    use_guard = law_kind != 0 and guard[0] > 0.0
    gh, R = np.zeros((n if use_guard else 1, 3)), ring.shape[0]
    for k in range(n):
        if k == k_delay:
            rp = _delay_switch(ring, wp, rp, n_new, mrow[5])
        me, mo, integ, omf, sat, q_m, u = _sense_baseline(
            k, th, q, me, mo, integ, omf, sat, ref[k], noise[k, 0], noise[k, 1], a_s, asg, gs,
            k_att, rmax, d_gain, kd_dt, ki_dt, i_max, bkp, u_max)
        ub[1], w[1] = u, q_m
        if q_m - q_m != 0.0 or u - u != 0.0:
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
        rec[0, b, k, 1], rec[1, b, k, 1] = th, ref[k]
        for i in range(3):
            rec[2, b, k, i], rec[3, b, k, i], rec[4, b, k, i] = w[i], ub[i], ua[i]
            rec[5, b, k, i] = _clamp(ub[i] + ua[i], tlim[i])
        if law_kind != 0:
            ne = est.shape[0] - 2
            est[:ne, b, k], est[ne, b, k], est[ne + 1, b, k] = theta[:ne], wh, ee
        for m in range(nm):
            mot[4, m] = _throttle(thrust * mrow[1, m] + 0.0 * mrow[2, m] + rec[5, b, k, 1]
                                  * mrow[3, m] + 0.0 * mrow[4, m], k_inv, m_q, m_slope, t_lo,
                                  t_hi)
        for j in range(k * subs, (k + 1) * subs):
            while ptr < ev_step.shape[0] and ev_step[ptr] <= j:
                iyy, pend, loadm = _event(ev[ptr], mot)
                if ev[ptr, -1] >= 0.0:
                    rp = _delay_switch(ring, wp, rp, int(ev[ptr, -1]), mrow[5])
                ptr += 1
            wi, ri = wp % R, rp % R
            wp, rp, tau = wp + 1, rp + 1, 0.0
            for m in range(nm):
                ring[wi, m] = mot[4, m]
            for m in range(nm):
                mot[2, m] = _motor(mot[2, m], mot[1, m] * ring[ri, m] + mot[0, m], t_lo, t_hi,
                                   m_gain, m_slope, m_q)
            for m in range(nm):
                tau += mot[3, m] * mot[2, m] * mot[2, m]
            th, q = _rigid_body(th, q, tau, pend, loadm, ayy, iyy, aug[10])
    return True


@njit(cache=True)
def _motor_state(c, mrow):
    """(5, nm) per motor: d (%), multiplier, speed (rad/s) from the P row, the pitch moment
    per Omega^2 (N m s^2) from the M rows, and this tick's throttle (%, set by the mixer)."""
    nm = mrow.shape[1]
    mot = np.zeros((5, nm))
    for m in range(nm):
        for r in range(3):
            mot[r, m] = c[P_MOTORS + r * nm + m]
        mot[3, m] = mrow[0, m]
    return mot


@njit(cache=True)
def _fifo(fill, at_least):
    """The torque FIFO's ring (R, nm), R a power of 2 >= ``at_least``, every entry ``fill``."""
    R = 1
    while R < at_least:
        R *= 2
    ring = np.empty((R, fill.shape[0]))
    for r in range(R):
        ring[r] = fill
    return ring


@njit(cache=True)
def fifo_most(n_fifo0, n_new, ev):
    """The FIFO's greatest length in an episode, physics steps: at the start (``n_fifo0``),
    after the extra delay (``n_new``) and after each delay event (``ev[:, -1]``, -1: none)."""
    most = max(n_fifo0, n_new)
    for r in range(ev.shape[0]):
        most = max(most, int(ev[r, -1]))
    return most


@njit(cache=True)
def _delay_switch(ring, wp, rp, n_new, fill):
    """Plant.extra_input_delay_s set: the FIFO (``ring``, counters wp, rp) holds ``n_new``
    entries from now, grown by repeating its oldest (or ``fill`` when empty); returns rp."""
    R = ring.shape[0]
    cur = wp - rp
    if n_new > cur:
        src = ring[rp % R].copy() if cur > 0 else fill.copy()
        for _ in range(n_new - cur):
            rp -= 1
            ring[rp % R] = src
    elif n_new < cur:
        rp += cur - n_new
    return rp


@njit(cache=True)
def _sense_baseline(k, th, q, me, mo, integ, omf, sat, ref_k, n_att, n_gyro, a_s, asg, gs,
                    k_att, rmax, d_gain, kd_dt, ki_dt, i_max, bkp, u_max):
    """Plant.sense and the pitch baseline at tick ``k``: from the true theta (rad) and q
    (rad/s), the lagged measurements me, mo, the integrator (N m), the D-filter state (rad/s),
    the saturation side (-1, 0, 1), the noise draws and the ``P_*`` constants; returns those
    five updated, the measured q (rad/s) and u_b (N m) on pitch."""
    me += a_s * (th - me)
    mo += a_s * (q - mo)
    th_m, q_m = me, mo
    if gs > 0.0 or asg > 0.0:
        th_m += asg * n_att
        q_m += gs * n_gyro
    e = _clamp(k_att * (ref_k - th_m), rmax) - q_m
    wf_old = q_m if k == 0 else omf
    wf = wf_old + d_gain * (q_m - wf_old)
    d_term = -kd_dt * (wf - wf_old)
    if not (sat > 0 and e > 0.0) and not (sat < 0 and e < 0.0):
        integ = _clamp(integ + ki_dt * e, i_max)
    u = bkp * e + integ + d_term
    if u > u_max:
        u, sat = u_max, 1.0
    elif u < -u_max:
        u, sat = -u_max, -1.0
    else:
        sat = 0.0
    return me, mo, integ, wf, sat, q_m, u


@njit(cache=True)
def _ramp(raw, lim, d_max, gain, prev, trans):
    """Augmenter.step's output on one axis: the law's ``raw`` clamped to ``lim``, times the
    engage ramp's gain, moved at most ``d_max`` from ``prev`` while ``trans``, NaN to 0 (N m);
    returns it and False when the rate limit held it."""
    tgt = gain * _clamp(raw, lim)
    ok = True
    if trans:
        if tgt > prev + d_max:
            tgt, ok = prev + d_max, False
        elif tgt < prev - d_max:
            tgt, ok = prev - d_max, False
    if tgt - tgt != 0.0:
        tgt = 0.0
    return tgt, ok


@njit(cache=True)
def _throttle(f, k_inv, m_q, m_slope, t_lo, t_hi):
    """Mixer.throttle_pct for one motor's thrust ``f`` (N): the throttle (%) within limits."""
    t = (math.sqrt(f * k_inv) - m_q) * (1.0 / m_slope) if f > 0.0 else t_lo
    return t_lo if t < t_lo else (t_hi if t > t_hi else t)


@njit(cache=True)
def _event(row, mot):
    """The state after the events due at a physics step: ``row`` (4 + 2 nm,) I_yy (kg m^2),
    the pendulum and load moments (N m), then d (%) and mul per motor, into ``mot`` (d, mul);
    returns I_yy, pendulum, load (the FIFO's length, last, is the episode loop's)."""
    nm = mot.shape[1]
    for m in range(nm):
        mot[0, m] = row[3 + m]
        mot[1, m] = row[3 + nm + m]
    return row[0], row[1], row[2]


@njit(cache=True)
def _motor(w_rad_s, t_pct, t_lo, t_hi, m_gain, m_slope, m_q):
    """MotorBank.step for one motor: the throttle ``t_pct`` (after the fault's multiplier and d)
    within its limits, Omega = m T + q, through the lag gain; returns the speed, rad/s."""
    t = t_lo if t_pct < t_lo else (t_hi if t_pct > t_hi else t_pct)
    return w_rad_s + m_gain * (m_slope * t + m_q - w_rad_s)


@njit(cache=True)
def _rigid_body(th, q, tau, pend, loadm, ayy, iyy, dt_s):
    """dyn.pitch_step as Plant.advance inlines it: the rotors' moment ``tau`` plus the
    pendulum's and the loads' (N m), damping ``ayy`` (N m s/rad), I_yy (kg m^2), over dt_s
    (s); returns theta (rad) and q (rad/s)."""
    tau = tau + (-pend * math.sin(th) + loadm * math.cos(th))
    q = q + dt_s * (ayy * q + tau) / iyy
    return th + dt_s * q, q
