"""A run's checks on every control tick ("sample") and its indicators (:func:`check_run`).

- bounds: each projected estimate lies inside its bound [lo, hi], compared exactly (no
  tolerance): L1's 15 (alpha1, alpha2, alpha3, lam, sigma on 3 axes, bounds of
  :func:`mavaug.laws.l1_params`), the observer MRAC's 12 gains (theta_omega, theta_ub, theta_f,
  theta_sigma, bounds of :func:`mavaug.laws.mrac_observer.mrac_params`); a law without such
  estimates (off) has nothing to check (:func:`projected_estimates`);
- limit: |u_a| <= u_a_limit_frac * torque_limit_nm per axis, exactly; and the command sent to
  the mixer stays inside the torque limit;
- finite: no NaN or inf in any recorded signal (attitude, reference, rate, u_b, u_a, u_cmd and
  every estimate, omega_hat and e included).

``Outcome.lost_control`` here is abs(theta - theta_ref) above ``loss_error_deg`` at any tick,
or a non-finite theta; a campaign's row takes its own (:func:`mavaug.campaign.rows.
attitude_columns`).

Average error: mean abs(theta - theta_desired) over [t_first, end of episode], deg, where
t_first is the first timed event of the episode (the first fault) and theta_desired is the
desired response of docs/DESIGN.md §6: the same reference flown by the baseline alone on the
nominal vehicle (no faults, no noise, no extra delay). theta is the true (noise-free) attitude.
The same mean against the raw reference is kept beside it. Angles in deg where the name says
so, torques in N m.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from mavaug import engine
from mavaug.config import LawFile, Scenario, VehicleConfig, law_for
from mavaug.laws import ESTIMATES, OFF_LAW, l1_params
from mavaug.laws.mrac_observer import GAINS as MRAC_GAINS
from mavaug.laws.mrac_observer import mrac_params
from mavaug.campaign.draws import DEFAULT_SPEC, DrawSpec, base_scenario

RAD2DEG = 180.0 / math.pi


@dataclass(frozen=True)
class Outcome:
    """The checks and indicators of one law on one episode."""

    law: str
    episode: int
    ticks: int
    #: ticks at which all 15 estimates lie inside their bounds (= ticks for a law without them,
    #: such as "off": nothing to check)
    bound_ok_ticks: int
    #: ticks at which |u_a| <= limit on all axes
    limit_ok_ticks: int
    #: ticks at which |u_cmd| <= torque limit on all axes
    cmd_ok_ticks: int
    nonfinite_values: int
    fault_latched: bool
    lost_control: bool
    max_error_ref_deg: float
    avg_error_deg: float          # against the desired response, after the first fault
    avg_error_ref_deg: float      # against the reference, after the first fault
    max_abs_u_a_nm: float
    #: the largest excursion of any estimate past its bound, in bound half-widths (0 = inside)
    worst_bound_excess: float = 0.0
    #: ticks with some estimate exactly on its bound (the projection's clamp at work)
    at_bound_ticks: int = 0
    #: ticks with |u_a| exactly at the limit on some axis (the limit at work)
    at_limit_ticks: int = 0


def check_run(result: engine.RunResult, law_file: LawFile, vehicle: VehicleConfig,
              theta_desired_rad: np.ndarray, first_fault_s: float, episode: int = -1,
              loss_error_deg: float = DrawSpec.loss_error_deg) -> Outcome:
    """Check every sample of ``result`` and compute its indicators (see the module docstring).

    Parameters
    ----------
    result : engine.RunResult
        A run (from :func:`run_episode` or :func:`mavaug.engine.run`).
    law_file : LawFile
        The law it flew (for the projection bounds of L1 / MRAC and the u_a limit).
    vehicle : VehicleConfig
        The vehicle it flew (torque limit).
    theta_desired_rad : array (n,)
        The desired response on the run's axis.
    first_fault_s : float
        Start of the average-error window, s.
    episode : int
        The episode's number, carried into the outcome (-1: none).
    loss_error_deg : float
        The error against the reference beyond which control counts as lost, deg.

    Returns
    -------
    Outcome
        The checks (ticks within each bound, non-finite values) and the indicators (errors in
        deg, the largest |u_a| in N m) of the run.
    """
    n = len(result.t_s)
    aug_cfg = law_file.augmenter
    tl = np.asarray(vehicle.torque_limit_nm, float)
    lim = np.asarray(aug_cfg.u_a_limit_frac, float) * tl
    ua = result.u_a_nm
    limit_ok = int(np.sum(np.all(np.abs(ua) <= lim, axis=1)))
    at_limit = int(np.sum(np.any(np.abs(ua) == lim, axis=1)))
    cmd_ok = int(np.sum(np.all(np.abs(result.u_cmd_nm) <= tl, axis=1)))
    bound_ok = n
    worst = 0.0
    at_bound = 0
    bounded = projected_estimates(law_file, vehicle, result.estimates)
    if bounded:
        tick_ok = np.ones(n, dtype=bool)
        on_bound = np.zeros(n, dtype=bool)
        for name, lo, hi in bounded:
            x = result.estimates[name]
            lo = np.asarray(lo, float)
            hi = np.asarray(hi, float)
            ok = (x >= lo) & (x <= hi)          # NaN compares False: counts as outside
            tick_ok &= np.all(ok, axis=1)
            on_bound |= np.any((x == lo) | (x == hi), axis=1)
            half = 0.5 * (hi - lo)
            with np.errstate(invalid="ignore"):
                exc = np.maximum(lo - x, x - hi) / half
            exc = np.where(np.isfinite(exc), exc, np.inf)
            worst = max(worst, float(np.max(exc, initial=0.0)))
        bound_ok = int(np.sum(tick_ok))
        at_bound = int(np.sum(on_bound))
    arrays = [result.euler_rad, result.ref_rad, result.omega_rad_s, result.u_b_nm, ua,
              result.u_cmd_nm, *result.estimates.values()]
    nonfinite = int(sum(np.size(a) - np.count_nonzero(np.isfinite(a)) for a in arrays))
    theta = result.theta_rad
    with np.errstate(invalid="ignore"):
        err_ref = np.abs(theta - result.theta_ref_rad) * RAD2DEG
        err_des = np.abs(theta - theta_desired_rad) * RAD2DEG
    finite_theta = bool(np.all(np.isfinite(theta)))
    max_err_ref = float(np.max(err_ref)) if finite_theta else math.inf
    mask = result.t_s >= first_fault_s
    return Outcome(
        law=result.law, episode=episode, ticks=n, bound_ok_ticks=bound_ok,
        limit_ok_ticks=limit_ok, cmd_ok_ticks=cmd_ok, nonfinite_values=nonfinite,
        fault_latched=bool(result.fault_latched),
        lost_control=(not finite_theta) or max_err_ref > loss_error_deg,
        max_error_ref_deg=max_err_ref,
        avg_error_deg=float(np.mean(err_des[mask])) if finite_theta else math.inf,
        avg_error_ref_deg=float(np.mean(err_ref[mask])) if finite_theta else math.inf,
        max_abs_u_a_nm=float(np.max(np.abs(ua))) if np.all(np.isfinite(ua)) else math.inf,
        worst_bound_excess=worst, at_bound_ticks=at_bound, at_limit_ticks=at_limit)


def projected_estimates(law_file: LawFile, vehicle: VehicleConfig, estimates) -> list:
    """``[(name, lo, hi), ...]``: the recorded estimates that a projection keeps inside
    [lo, hi] (per axis), for the laws that have them: L1's alpha1, alpha2, alpha3, lam, sigma
    (:func:`mavaug.laws.l1_params`), the observer MRAC's gains theta_* (:func:`mrac_params`);
    [] for a law with none (off, or one whose estimates were not recorded).

    Parameters
    ----------
    law_file : LawFile
        The law flown.
    vehicle : VehicleConfig
        The law's nominal vehicle.
    estimates : collection of str
        The names the run recorded.

    Returns
    -------
    list of (str, Vec3, Vec3)
        Each projected estimate's name and bound, SI units.
    """
    if all(name in estimates for name in ESTIMATES):
        p = l1_params(law_file.law, vehicle)
        return [(name, p.lo[j], p.hi[j]) for j, name in enumerate(ESTIMATES)]
    if all(name in estimates for name in MRAC_GAINS):
        p = mrac_params(law_file.law, vehicle)
        return [(name, p.lo[j], p.hi[j]) for j, name in enumerate(MRAC_GAINS)]
    return []


def desired_response(spec: DrawSpec = DEFAULT_SPEC, base: Scenario | None = None) -> np.ndarray:
    """theta_desired (n,): the spec's reference, baseline alone, nominal vehicle, no faults.

    Parameters
    ----------
    spec : DrawSpec
        The draw (its scenario, reference and duration).
    base : Scenario, optional
        The scenario to fly instead of the spec's (a campaign's vehicle of its fleet), with the
        spec's reference.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The attitude on the scenario's axis per tick, rad.
    """
    if base is None:
        sc = base_scenario(spec)
    else:
        sc = dataclasses.replace(base, config=dataclasses.replace(base.config,
                                                                  reference=spec.reference))
    r = engine.run(sc, law_for(OFF_LAW, sc), events=False, record=False)
    return r.theta_rad.copy()
