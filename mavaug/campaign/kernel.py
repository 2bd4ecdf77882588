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
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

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
def fly(P, M, tlim, ref, noise, ev_ptr, ev_step, ev_f, ev_m, tick, aug, law_kind, LP, LA,
        guard, rec, est, redo):
    """Fly every episode b of the batch; fill ``rec`` (6, B, n, 3), ``est`` (7, B, n, 3) and
    ``redo`` (B,) (True: the episode left the common path, to be flown by the scalar engine).

    P (B, P_MOTORS + 3 nm) per-episode scalars (the ``P_*`` columns), M (B, 6, nm) per-motor
    rows (k_pitch, the mixer's inverse rows, the FIFO fill), tlim (B, 3), ref (B, n),
    noise (B, n, 2), the
    events (ev_ptr (B + 1,), ev_step (E,), ev_f (E, 3): I_yy, pendulum, load moment; ev_m
    (E, 2, nm): d, mul, the state after the events due at that physics step), tick (n, 13)
    per-tick values shared by all episodes (t, dt, gain, dt_out, the actuator model's phi, n,
    frac, the predictor's phi x3 and psi x3), aug (12,) the augmenter's u_a limit x3, rate
    x3, torque limit x3, substeps, physics dt, explode limit; LP and LA the law's
    (:func:`_law_step`); guard (7,) the chatter guard's settings (:func:`guard_trips`; on when
    guard[0] > 0: an episode whose guard trips leaves the common path, the scalar augmenter
    latches its fault).
    """
    B, n = ref.shape
    nm = M.shape[2]
    subs = int(aug[9])
    phys_dt = aug[10]
    for b in range(B):
        (a_s, asg, gs, k_att, rmax, bkp, ki_dt, kd_dt, i_max, u_max, d_gain, ayy, thrust,
         k_inv, m_q, m_slope, t_lo, t_hi, m_gain, iyy, pend, loadm) = P[b, :P_FIFO0]
        n_fifo0, n_new, k_delay = int(P[b, P_FIFO0]), int(P[b, P_FIFO_NEW]), int(P[b, P_K_DELAY])
        kp, inv_a, inv_b, inv_c, inv_d, fill = M[b, 0], M[b, 1], M[b, 2], M[b, 3], M[b, 4], M[b, 5]
        d_pct = np.zeros(nm)
        mul = np.ones(nm)
        for m in range(nm):
            d_pct[m] = P[b, P_MOTORS + m]
            mul[m] = P[b, P_MOTORS + nm + m]
        om = np.empty(nm)
        for m in range(nm):
            om[m] = P[b, P_MOTORS + 2 * nm + m]
        R = 1
        while R < n_fifo0 + n_new + subs + 4:
            R *= 2
        ring = np.empty((R, nm))
        for r in range(R):
            ring[r] = fill
        wp, rp = n_fifo0, 0
        th = q = me = mo = 0.0
        integ = omf = 0.0
        sat = 0
        ptr, ptr_end = ev_ptr[b], ev_ptr[b + 1]
        # law state
        theta = LP[4].copy()          # init (5, 3)
        wh = np.zeros(3)
        sua = np.zeros(3)
        wprev = np.zeros(3)
        ubprev_l = np.zeros(3)
        gb = np.zeros(3)
        ga = np.zeros(3)
        fprev = np.zeros(3)
        ee = np.zeros(3)
        hist = np.zeros((32, 6))
        head = 0
        xa = np.zeros(6)
        # augmenter state
        ua = np.zeros(3)
        ubp = np.zeros(3)
        trans = True
        ub = np.zeros(3)
        w = np.zeros(3)
        raw = np.zeros(3)
        thr = np.empty(nm)
        use_guard = law_kind != 0 and guard[0] > 0.0
        every = max(1, int(guard[6]))
        gh = np.zeros((n if use_guard else 1, 3))
        for k in range(n):
            if k == k_delay:
                cur = wp - rp
                if n_new > cur:
                    src = ring[rp % R].copy() if cur > 0 else fill.copy()
                    for _ in range(n_new - cur):
                        rp -= 1
                        ring[rp % R] = src
                elif n_new < cur:
                    rp += cur - n_new
            # sense
            me += a_s * (th - me)
            mo += a_s * (q - mo)
            th_m, q_m = me, mo
            if gs > 0.0 or asg > 0.0:
                th_m += asg * noise[b, k, 0]
                q_m += gs * noise[b, k, 1]
            # baseline (pitch axis)
            err = ref[b, k] - th_m
            sp = _clamp(k_att * err, rmax)
            e = sp - q_m
            wf_old = q_m if k == 0 else omf
            wf = wf_old + d_gain * (q_m - wf_old)
            omf = wf
            d_term = -kd_dt * (wf - wf_old)
            if not (sat > 0 and e > 0.0) and not (sat < 0 and e < 0.0):
                integ += ki_dt * e
                integ = _clamp(integ, i_max)
            u = bkp * e + integ + d_term
            if u > u_max:
                u, sat = u_max, 1
            elif u < -u_max:
                u, sat = -u_max, -1
            else:
                sat = 0
            ub[0], ub[1], ub[2] = 0.0, u, 0.0
            w[0], w[1], w[2] = 0.0, q_m, 0.0
            if q_m - q_m != 0.0 or u - u != 0.0:
                redo[b] = True
                break
            # augmenter.step
            dt = tick[k, 1]
            applied = np.empty(3)
            for i in range(3):
                v = _clamp(ubp[i] + ua[i], aug[6 + i])
                applied[i] = v - ubp[i]
            for i in range(3):
                ubp[i] = ub[i]
            if law_kind == 1:
                _law_step(k, w, ub, applied, dt, tick, LP, LA, theta, wh, sua, wprev, ubprev_l,
                          gb, ga, fprev, ee, hist, head, xa, raw)
            elif law_kind == 2:
                _obs_step(k, w, ub, applied, dt, tick, LP, LA, theta, wh, sua, wprev, ubprev_l,
                          gb, ga, ee, hist, head, xa, raw)
            if law_kind != 0:
                head = (head + 1) % 32
                lim_e = aug[11]
                ok = True
                for i in range(3):
                    if raw[i] - raw[i] != 0.0 or not (-lim_e <= wh[i] <= lim_e):
                        ok = False
                if not ok:
                    redo[b] = True
                    break
            if use_guard:
                for i in range(3):
                    gh[k, i] = _clamp(raw[i], aug[i])
                if (k + 1) % every == 0 and guard_trips(gh, k, aug, guard):
                    redo[b] = True
                    break
            gain, dt_out = tick[k, 2], tick[k, 3]
            done = gain == 1.0
            for i in range(3):
                tgt = gain * _clamp(raw[i], aug[i])
                if trans:
                    d_max = aug[3 + i] * dt_out
                    prev = ua[i]
                    if tgt > prev + d_max:
                        tgt, done = prev + d_max, False
                    elif tgt < prev - d_max:
                        tgt, done = prev - d_max, False
                if tgt - tgt != 0.0:
                    tgt = 0.0
                ua[i] = tgt
            if done:
                trans = False
            # record
            rec[0, b, k, 1] = th
            rec[1, b, k, 1] = ref[b, k]
            for i in range(3):
                rec[2, b, k, i] = w[i]
                rec[3, b, k, i] = ub[i]
                rec[4, b, k, i] = ua[i]
            if law_kind != 0:
                ne = est.shape[0] - 2
                for j in range(ne):
                    est[j, b, k] = theta[j]
                est[ne, b, k] = wh
                est[ne + 1, b, k] = ee
            # advance
            for i in range(3):
                rec[5, b, k, i] = _clamp(ub[i] + ua[i], tlim[b, i])
            p_cmd = rec[5, b, k, 1]
            for m in range(nm):
                f = thrust * inv_a[m] + 0.0 * inv_b[m] + p_cmd * inv_c[m] + 0.0 * inv_d[m]
                t = (math.sqrt(f * k_inv) - m_q) * (1.0 / m_slope) if f > 0.0 else t_lo
                thr[m] = t_lo if t < t_lo else (t_hi if t > t_hi else t)
            j0 = k * subs
            for s in range(subs):
                while ptr < ptr_end and ev_step[ptr] <= j0 + s:
                    iyy, pend, loadm = ev_f[ptr, 0], ev_f[ptr, 1], ev_f[ptr, 2]
                    for m in range(nm):
                        d_pct[m] = ev_m[ptr, 0, m]
                        mul[m] = ev_m[ptr, 1, m]
                    ptr += 1
                ring[wp % R] = thr
                wp += 1
                cmd = ring[rp % R]
                rp += 1
                tau = 0.0
                for m in range(nm):
                    t = mul[m] * cmd[m] + d_pct[m]
                    t = t_lo if t < t_lo else (t_hi if t > t_hi else t)
                    wm = om[m]
                    om[m] = wm + m_gain * (m_slope * t + m_q - wm)
                for m in range(nm):
                    wm = om[m]
                    tau += kp[m] * wm * wm
                tau = tau + (-pend * math.sin(th) + loadm * math.cos(th))
                q = q + phys_dt * (ayy * q + tau) / iyy
                th = th + phys_dt * q
