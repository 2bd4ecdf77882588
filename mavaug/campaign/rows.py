"""One batch of episodes flown by every law, as table rows (one row per episode and law).

Columns (units in the names): the seed and the episode index, every drawn parameter (up to
``count[1]`` thrust losses and loads, NaN / 0 where an episode has fewer), two fault-size
summaries, the indicators and checks of :func:`mavaug.campaign.checks.check_run`, the attitude
columns of :func:`attitude_columns` (the peak error against the desired response, the peak
attitude, when it left the attitude limit, and the loss-of-control flag), whether the bounds and
the u_a limit held on every tick, the flags of :func:`flag_columns` (the words and thresholds of
:mod:`mavaug.flags`), and the run time.

The indicators are measured against the desired response theta_desired (the reference flown by
the baseline alone on the nominal vehicle, no faults: :meth:`Context.desired
<mavaug.campaign.episodes.Context.desired>`), the trajectory a step or pulse reference asks a
real vehicle for. ``max_error_ref_deg`` (against the reference itself) is kept as a column, but
on a step it is the step's own height at the step's tick whatever the law does.

``core="scalar"`` flies each run with :func:`mavaug.campaign.draws.run_episode` (the engine of
:mod:`mavaug.engine`); ``core="batch"`` flies the whole batch at once with
:mod:`mavaug.campaign.batch` (a compiled loop; pinned to the scalar engine by a test).
Both check every run with the same :func:`mavaug.campaign.checks.check_run`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from mavaug import flags
from mavaug.campaign.episodes import CampaignEpisode, context, draw
from mavaug.campaign.spec import CampaignSpec
from mavaug.campaign.checks import check_run, projected_estimates
from mavaug.campaign.draws import run_episode

GRAVITY_M_S2 = 9.80665
RAD2DEG = 180.0 / math.pi
CORES = ("batch", "scalar")
#: how the chatter guard's fault line starts (mavaug/chatter.py)
CHATTER_GUARD = "chatter guard:"


def drawn(spec: CampaignSpec, ep: CampaignEpisode, vehicle) -> dict:
    """The drawn parameters of ``ep`` as flat columns.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    ep : CampaignEpisode
        The episode.
    vehicle : mavaug.config.VehicleConfig
        The episode's vehicle before its mismatch: its arm (m) for the loads' moment, and in a
        campaign over vehicles its roll and pitch torque limits (N m).

    Returns
    -------
    dict
        The seeds, reference, mismatch, delay, noise, each thrust loss and load (unused slots
        0 or NaN), their counts, the summed d (%) and the loads' moment (N m); in a campaign over
        vehicles also its vehicle and baseline, and ``load_moment_share``, the loads' moment over
        the smaller of the vehicle's roll and pitch torque limits (-).
    """
    arm_length_m = vehicle.arm_length_m
    mc = ep.mc
    fleet = {}
    if spec.campaign.vehicles or spec.campaign.baselines:
        fleet = {"vehicle": ep.vehicle or "(scenario's)", "baseline": ep.baseline or "(file's)"}
    row = {**fleet, "seed": spec.campaign.seed, "episode": ep.index, "sensor_seed": mc.sensor_seed,
           "ref_kind": ep.ref_kind, "ref_amplitude_deg": ep.ref_amplitude_deg,
           "inertia_scale": ep.inertia_scale, "motor_lag_s": ep.motor_lag_s,
           "extra_delay_s": mc.extra_delay_s, "delay_onset_s": mc.delay_onset_s,
           "gyro_noise_rad_s": mc.gyro_noise_rad_s, "attitude_noise_rad": mc.attitude_noise_rad,
           "first_fault_s": mc.first_fault_s}
    thrust = [e for e in mc.events if e.kind == "thrust_loss"]
    loads = [e for e in mc.events if e.kind == "load"]
    for i in range(int(spec.thrust_loss.count[1])):
        e = thrust[i] if i < len(thrust) else None
        row[f"thrust_motor_{i + 1}"] = e.motor if e else 0
        row[f"thrust_d_pct_{i + 1}"] = e.d_pct if e else math.nan
        row[f"thrust_t_s_{i + 1}"] = e.t_s if e else math.nan
    for i in range(int(spec.load.count[1])):
        e = loads[i] if i < len(loads) else None
        row[f"load_arm_{i + 1}"] = e.arm if e else 0
        row[f"load_mass_kg_{i + 1}"] = e.mass_kg if e else math.nan
        row[f"load_t_s_{i + 1}"] = e.t_s if e else math.nan
    row["n_thrust_losses"] = len(thrust)
    row["n_loads"] = len(loads)
    row["thrust_loss_pct"] = float(sum(abs(e.d_pct) for e in thrust))
    row["load_moment_nm"] = float(sum(GRAVITY_M_S2 * e.mass_kg * arm_length_m for e in loads))
    if fleet:
        row["load_moment_share"] = row["load_moment_nm"] / min(vehicle.torque_limit_nm[:2])
    return row


def attitude_columns(run, theta_desired_rad: np.ndarray, spec: CampaignSpec) -> dict:
    """The attitude of one run over its whole length (not only a window).

    ``max_abs_theta_deg``: peak abs(theta), deg; ``max_error_deg``: peak abs(theta -
    theta_desired), deg; ``left_attitude_s``: the first time abs(theta) exceeded
    ``campaign.loss_attitude_deg``, s (NaN if never); ``lost_control``: theta not finite, or
    abs(theta) above ``loss_attitude_deg`` at any tick, or abs(theta - theta_desired) above
    ``loss_error_deg`` at any tick.

    Parameters
    ----------
    run : engine.RunResult
        A run.
    theta_desired_rad : numpy.ndarray, shape (n,)
        The desired response, rad.
    spec : CampaignSpec
        The campaign (its loss thresholds, deg).

    Returns
    -------
    dict
        The four columns.
    """
    theta = np.asarray(run.theta_rad, float)
    t_s = np.asarray(run.t_s, float)
    if not np.all(np.isfinite(theta)):
        bad = np.flatnonzero(~np.isfinite(theta))
        return {"max_abs_theta_deg": math.inf, "max_error_deg": math.inf,
                "left_attitude_s": float(t_s[bad[0]]), "lost_control": True}
    abs_deg = np.abs(theta) * RAD2DEG
    err_deg = np.abs(theta - np.asarray(theta_desired_rad, float)) * RAD2DEG
    out = np.flatnonzero(abs_deg > spec.campaign.loss_attitude_deg)
    max_err = float(np.max(err_deg))
    return {"max_abs_theta_deg": float(np.max(abs_deg)), "max_error_deg": max_err,
            "left_attitude_s": float(t_s[out[0]]) if len(out) else math.nan,
            "lost_control": bool(len(out)) or max_err > spec.campaign.loss_error_deg}


def flag_columns(run, law_file, vehicle, first_fault_s: float) -> dict:
    """The flags of :mod:`mavaug.flags` on one run, over the window [first fault, end of run].

    Parameters
    ----------
    run : mavaug.engine.RunResult
        The run (its u_a, its estimates, its fault latch).
    law_file : mavaug.config.LawFile
        The law flown (its projection bounds, its u_a limit, its chatter guard's settings).
    vehicle : mavaug.config.VehicleConfig
        The plant's vehicle (its torque limit), as for :func:`mavaug.campaign.checks.check_run`.
    first_fault_s : float
        Start of the window, s.

    Returns
    -------
    dict
        ``bound_share``: the largest share of the window any estimate spent within
        ``flags.BOUND_TOL`` of its bound, on any axis (0 for a law without bounds);
        ``bound_estimate``: that estimate and axis, e.g. ``"sigma (pitch)"`` ("" when none);
        ``ua_saturated_share``: the share with the applied u_a at its limit on some axis;
        ``chatter``: the chatter guard tripped and latched the run's fault (any latched fault
        is named in ``flag_text`` by its line, the guard's or another); ``flag_text``: the
        flags' lines of :meth:`mavaug.flags.RunFlags.lines` joined by "; " ("" when none). A
        share above ``flags.SHARE_MAX`` is flagged. (Not ``flags``: pandas' DataFrame has an
        attribute of that name.)
    """
    mask = flags.window_mask(run.t_s, first_fault_s, math.inf)
    bounds = {name: (lo, hi) for name, lo, hi in projected_estimates(law_file, vehicle,
                                                                     run.estimates)}
    shares = flags.on_bound_shares(run, bounds, mask)
    worst = max(shares, key=shares.get, default="")
    worst = worst if shares.get(worst, 0.0) > 0.0 else ""
    lim = np.asarray(law_file.augmenter.u_a_limit_frac, float) * np.asarray(
        vehicle.torque_limit_nm, float)
    sat = flags.saturated(run.u_a_nm[mask], lim)
    why = (run.fault_reason or flags.FAULT_LATCHED) if run.fault_latched else ""
    f = flags.RunFlags(law=law_file.law.kind,
                       on_bound={k: v for k, v in shares.items() if v > flags.SHARE_MAX},
                       ua_saturated_share=float(sat.mean()), chatter=why)
    return {"bound_share": shares.get(worst, 0.0), "bound_estimate": worst,
            "ua_saturated_share": f.ua_saturated_share,
            "chatter": why.startswith(CHATTER_GUARD),
            "flag_text": "; ".join(f.lines()) if f.any else ""}


def outcome_columns(o, run_s: float, attitude: dict) -> dict:
    """The checks and indicators of one run (an :class:`mavaug.campaign.checks.Outcome`) and its
    :func:`attitude_columns`.

    Parameters
    ----------
    o : Outcome
        The run's checks and indicators.
    run_s : float
        The run's wall time, s.
    attitude : dict
        Its :func:`attitude_columns`.

    Returns
    -------
    dict
        The table's per-run columns (docs/CAMPAIGNS.md).
    """
    return {"law": o.law, "ticks": o.ticks, "lost_control": attitude["lost_control"],
            "max_abs_theta_deg": attitude["max_abs_theta_deg"],
            "max_error_deg": attitude["max_error_deg"],
            "left_attitude_s": attitude["left_attitude_s"],
            "bounds_held": o.bound_ok_ticks == o.ticks,
            "limit_held": o.limit_ok_ticks == o.ticks and o.cmd_ok_ticks == o.ticks,
            "bound_ok_ticks": o.bound_ok_ticks, "limit_ok_ticks": o.limit_ok_ticks,
            "cmd_ok_ticks": o.cmd_ok_ticks, "nonfinite_values": o.nonfinite_values,
            "fault_latched": o.fault_latched, "max_error_ref_deg": o.max_error_ref_deg,
            "avg_error_deg": o.avg_error_deg, "avg_error_ref_deg": o.avg_error_ref_deg,
            "max_abs_u_a_nm": o.max_abs_u_a_nm, "worst_bound_excess": o.worst_bound_excess,
            "at_bound_ticks": o.at_bound_ticks, "at_limit_ticks": o.at_limit_ticks,
            "run_s": run_s}


def batch_rows(spec: CampaignSpec, lo: int, hi: int, core: str = "batch") -> list[dict]:
    """Episodes ``lo`` .. ``hi - 1`` of ``spec``, each with every law: the rows, in episode then
    law order (the laws of ``spec.laws``).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    lo, hi : int
        The episodes [lo, hi).
    core : {"batch", "scalar"}
        The compiled batch core (the scalar engine where it does not apply), or the scalar
        engine throughout.

    Returns
    -------
    list of dict
        One row per episode and law.

    Raises
    ------
    ValueError
        An unknown ``core``.
    """
    ctx = context(spec)
    eps = [draw(spec, i) for i in range(lo, hi)]
    setups = [ctx.setup(ep) for ep in eps]
    rows = []
    if core == "batch":
        per_law = {law: _batch_columns(law, eps, setups, ctx, spec) for law in spec.laws}
        for j, (ep, st) in enumerate(zip(eps, setups)):
            base = drawn(spec, ep, st.scenario.vehicle)
            rows += [{**base, **per_law[law][j]} for law in spec.laws]
        return rows
    if core != "scalar":
        raise ValueError(f"core {core!r}: allowed one of {CORES}")
    for ep, st in zip(eps, setups):
        base = drawn(spec, ep, st.scenario.vehicle)
        for law in spec.laws:
            lf = st.law_files[law]
            t0 = time.perf_counter()
            r = run_episode(st.scenario, lf, st.vehicle, ep.mc.extra_delay_s, ep.mc.delay_onset_s)
            rows.append({**base, **_columns(r, lf, st, ep, ctx, spec, time.perf_counter() - t0)})
    return rows


def _batch_columns(law: str, eps, setups, ctx, spec: CampaignSpec) -> list[dict]:
    """The columns of ``law``'s runs of the episodes ``eps`` (their ``setups``), flown by the
    batch core one vehicle and baseline at a time (a batch flies one law file), checked law by
    law so that only one law's runs are in memory at once."""
    from mavaug.campaign import batch

    groups: dict = {}
    for j, ep in enumerate(eps):
        groups.setdefault((ep.vehicle, ep.baseline), []).append(j)
    out: list = [None] * len(eps)
    for idx in groups.values():
        sub = [setups[j] for j in idx]
        lf = sub[0].law_files[law]
        t0 = time.perf_counter()
        runs = batch.run_batch([s.scenario for s in sub], lf, [s.vehicle for s in sub],
                               [eps[j].mc.extra_delay_s for j in idx],
                               [eps[j].mc.delay_onset_s for j in idx])
        run_s = (time.perf_counter() - t0) / max(1, len(idx))
        for j, r in zip(idx, runs):
            out[j] = _columns(r, lf, setups[j], eps[j], ctx, spec, run_s)
    return out


def _columns(run, lf, st, ep: CampaignEpisode, ctx, spec: CampaignSpec, run_s: float) -> dict:
    """One run's columns: its checks, indicators and attitude, its flags and ``run_s``."""
    des = ctx.desired(st.scenario.config.reference, ep)
    o = check_run(run, lf, st.vehicle, des, ep.first_fault_s, ep.index,
                  spec.campaign.loss_error_deg)
    cols = outcome_columns(o, run_s, attitude_columns(run, des, spec))
    run_s = cols.pop("run_s")
    return {**cols, **flag_columns(run, lf, st.vehicle, ep.first_fault_s), "run_s": run_s}
