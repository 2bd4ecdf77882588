"""Monte Carlo of random faults on the pitch test-bed: the baseline alone against the adaptive laws.

Each episode is one random draw of faults, flown once per law ("off" = the
baseline alone, and the adaptive laws: by default every law in the registry, "l1" and "mrac"
among them) with exactly the same faults, noise sequence and delay.

Episode (drawn by :func:`make_episodes` from a seeded ``numpy.random.Generator``; no global
random state):

- vehicle: the ``paper-load`` vehicle (pitch test-bed, plus frame, 500 Hz control);
- reference: a 30 deg pulse wave on pitch, high on [1, 3) s and [5, 7) s (period 4 s, duty 0.5),
  so every episode holds reference edges, and faults hit both level segments;
- sensor noise from t = 0: gyro and attitude noise levels drawn uniformly, with a fresh noise seed
  per episode (``dataclasses.replace`` on ``vehicle.sensors``);
- timed events, each at a time drawn uniformly in the event window, so their order is random:
  1 or 2 thrust losses (d uniform in [-20, 0] % on distinct random motors), 1 or 2 load steps
  (uniform in [0, 0.6] kg on distinct random arms), and the onset of an extra input delay (uniform
  in [0, 6] ms, well inside the delay margins: about 10 ms for L1 and 15 ms for the baseline).
  Motors and arms are drawn from those that act on pitch (2 front and 3 rear of the plus frame):
  1 and 4 sit on the roll axis, which the test-bed does not have, so a fault there is a no-op.

Checks on every control tick ("sample") of every run (:func:`check_run`):

- bounds: each of the 15 estimates (alpha1, alpha2, alpha3, lam, sigma on 3 axes) lies inside its
  projection bound [lo, hi] of :func:`mavaug.laws.l1_params`, compared exactly (no tolerance),
  for every law that records them (L1 and MRAC; a law without these estimates has nothing to
  check);
- limit: |u_a| <= min(u_a_limit_nm, torque_limit_nm) per axis, exactly; and the command sent to
  the mixer stays inside the torque limit;
- finite: no NaN or inf in any recorded signal (attitude, reference, rate, u_b, u_a, u_cmd and every
  estimate, omega_hat and e included).

Loss of control: |theta - theta_ref| > 45 deg at any tick of the episode, or a non-finite theta.

Average error: mean |theta - theta_desired| over [t_first, end of episode], deg, where t_first is
the first timed event of the episode (the first fault) and theta_desired is the desired response
of docs/DESIGN.md §6: the same reference flown by the baseline alone on the nominal vehicle (no
faults, no noise, no extra delay). theta is the true (noise-free) attitude. The same mean against
the raw reference is kept beside it.

:func:`run_episode` is :func:`mavaug.engine.run` with the extra input delay switched on at its
event time (``extra_delay_onset_s``) instead of at t = 0.
"""

from __future__ import annotations

import dataclasses
import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from collections.abc import Callable, Sequence

import numpy as np

from mavaug import engine
from mavaug.config import (EventConfig, LawFile, ReferenceConfig, Scenario, VehicleConfig,
                           law_for, load_scenario)
from mavaug.laws import DEFAULT_LAW, ESTIMATES, OFF_LAW, l1_params, law_names

RAD2DEG = 180.0 / math.pi


class _RegisteredLaws(Sequence):
    """The registered law names, the baseline ("off") first: a live view of the registry."""

    def _now(self) -> tuple[str, ...]:
        return (OFF_LAW,) + tuple(n for n in law_names() if n != OFF_LAW)

    def __getitem__(self, i):
        return self._now()[i]

    def __len__(self) -> int:
        return len(self._now())

    def __repr__(self) -> str:
        return repr(self._now())


#: the laws an episode is flown with by default: off, then every other registered law
LAWS: Sequence[str] = _RegisteredLaws()


@dataclass(frozen=True)
class MonteCarloSpec:
    """The ranges episodes are drawn from (uniform unless said otherwise)."""

    scenario: str = "paper-load"
    duration_s: float = 8.0
    reference: ReferenceConfig = ReferenceConfig(kind="pulse", axis="pitch", amplitude_deg=30.0,
                                                 start_s=1.0, period_s=4.0, duty=0.5)
    #: every timed event (thrust loss, load, delay onset) falls in this window, s
    event_window_s: tuple[float, float] = (1.5, 6.0)
    #: how many thrust losses / loads per episode, inclusive range (distinct motors / arms)
    thrust_losses: tuple[int, int] = (1, 2)
    loads: tuple[int, int] = (1, 2)
    d_pct: tuple[float, float] = (-20.0, 0.0)
    mass_kg: tuple[float, float] = (0.0, 0.6)
    #: motors and arms drawn from (plus frame: 2 front, 3 rear act on pitch)
    motors: tuple[int, ...] = (2, 3)
    arms: tuple[int, ...] = (2, 3)
    gyro_noise_rad_s: tuple[float, float] = (0.0, 0.02)
    attitude_noise_rad: tuple[float, float] = (0.0, 0.004)
    extra_delay_s: tuple[float, float] = (0.0, 0.006)
    #: loss of control: |theta - theta_ref| above this at any time, deg
    loss_error_deg: float = 45.0


@dataclass(frozen=True)
class Episode:
    """One random draw of faults (all laws fly the same episode)."""

    index: int
    sensor_seed: int
    gyro_noise_rad_s: float
    attitude_noise_rad: float
    extra_delay_s: float
    delay_onset_s: float
    #: thrust losses and loads, sorted by time
    events: tuple[EventConfig, ...]

    @property
    def first_fault_s(self) -> float:
        """Time of the first timed event (thrust loss, load or delay onset), s."""
        return min([self.delay_onset_s] + [e.t_s for e in self.events])

    @property
    def order(self) -> str:
        """The kinds of the timed events in time order, e.g. ``load>delay>thrust_loss``."""
        items = [(e.t_s, e.kind) for e in self.events] + [(self.delay_onset_s, "delay")]
        return ">".join(k for _, k in sorted(items))


def make_episodes(n: int, rng: np.random.Generator,
                  spec: MonteCarloSpec = MonteCarloSpec()) -> list[Episode]:
    """Draw ``n`` episodes from ``spec`` with ``rng`` (the only source of randomness).

    Parameters
    ----------
    n : int
        Number of episodes.
    rng : numpy.random.Generator
        Seeded generator; the same seed gives the same episodes.
    spec : MonteCarloSpec
        The ranges.

    Returns
    -------
    list of Episode
    """
    lo_t, hi_t = spec.event_window_s
    out = []
    for i in range(n):
        events = []
        n_thrust = int(rng.integers(spec.thrust_losses[0], spec.thrust_losses[1] + 1))
        for m in rng.choice(spec.motors, size=min(n_thrust, len(spec.motors)), replace=False):
            events.append(EventConfig(t_s=float(rng.uniform(lo_t, hi_t)), kind="thrust_loss",
                                      motor=int(m), d_pct=float(rng.uniform(*spec.d_pct))))
        n_load = int(rng.integers(spec.loads[0], spec.loads[1] + 1))
        for a in rng.choice(spec.arms, size=min(n_load, len(spec.arms)), replace=False):
            events.append(EventConfig(t_s=float(rng.uniform(lo_t, hi_t)), kind="load",
                                      arm=int(a), mass_kg=float(rng.uniform(*spec.mass_kg))))
        events.sort(key=lambda e: e.t_s)
        out.append(Episode(
            index=i, sensor_seed=int(rng.integers(0, 2**31 - 1)),
            gyro_noise_rad_s=float(rng.uniform(*spec.gyro_noise_rad_s)),
            attitude_noise_rad=float(rng.uniform(*spec.attitude_noise_rad)),
            extra_delay_s=float(rng.uniform(*spec.extra_delay_s)),
            delay_onset_s=float(rng.uniform(lo_t, hi_t)),
            events=tuple(events)))
    return out


def base_scenario(spec: MonteCarloSpec = MonteCarloSpec()) -> Scenario:
    """The spec's scenario with its reference and duration, and no events."""
    sc = load_scenario(spec.scenario)
    cfg = dataclasses.replace(sc.config, name=f"{sc.config.name}-montecarlo",
                              duration_s=spec.duration_s, reference=spec.reference, events=(),
                              t0_s=-1.0)
    return dataclasses.replace(sc, config=cfg)


def episode_setup(base: Scenario, episode: Episode) -> tuple[Scenario, VehicleConfig]:
    """The episode's scenario (its events) and vehicle (its sensor noise and noise seed)."""
    cfg = dataclasses.replace(base.config, events=episode.events)
    veh = base.vehicle
    veh = dataclasses.replace(veh, sensors=dataclasses.replace(
        veh.sensors, gyro_noise_rad_s=episode.gyro_noise_rad_s,
        attitude_noise_rad=episode.attitude_noise_rad, seed=episode.sensor_seed))
    return dataclasses.replace(base, config=cfg), veh


def run_episode(scenario: Scenario, law_file: LawFile, vehicle: VehicleConfig,
                extra_delay_s: float, delay_onset_s: float) -> engine.RunResult:
    """Fly one episode with :func:`mavaug.engine.run`, the extra delay switched on at its onset.

    Parameters
    ----------
    scenario : Scenario
        The episode's scenario (reference, events, duration).
    law_file : LawFile
        The law; ``off`` flies the baseline alone.
    vehicle : VehicleConfig
        The episode's vehicle (sensor noise and seed).
    extra_delay_s : float
        Extra input delay, s, applied from the first tick at or after ``delay_onset_s``.
    delay_onset_s : float
        When the extra delay starts, s.

    Returns
    -------
    engine.RunResult
        Every signal per tick, estimates included.
    """
    return engine.run(scenario, law_file, vehicle=vehicle, extra_delay_s=extra_delay_s,
                      extra_delay_onset_s=delay_onset_s)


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
              loss_error_deg: float = MonteCarloSpec.loss_error_deg) -> Outcome:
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
    """
    n = len(result.t_s)
    aug_cfg = law_file.augmenter
    lim = np.minimum(np.asarray(aug_cfg.u_a_limit_nm, float), np.asarray(vehicle.torque_limit_nm,
                                                                         float))
    tl = np.asarray(vehicle.torque_limit_nm, float)
    ua = result.u_a_nm
    limit_ok = int(np.sum(np.all(np.abs(ua) <= lim, axis=1)))
    at_limit = int(np.sum(np.any(np.abs(ua) == lim, axis=1)))
    cmd_ok = int(np.sum(np.all(np.abs(result.u_cmd_nm) <= tl, axis=1)))
    bound_ok = n
    worst = 0.0
    at_bound = 0
    if all(name in result.estimates for name in ESTIMATES):
        p = l1_params(law_file.law, vehicle)
        tick_ok = np.ones(n, dtype=bool)
        on_bound = np.zeros(n, dtype=bool)
        for j, name in enumerate(ESTIMATES):
            x = result.estimates[name]
            lo = np.asarray(p.lo[j], float)
            hi = np.asarray(p.hi[j], float)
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


def desired_response(spec: MonteCarloSpec = MonteCarloSpec()) -> np.ndarray:
    """theta_desired (n,): the spec's reference, baseline alone, nominal vehicle, no faults."""
    sc = base_scenario(spec)
    r = engine.run(sc, law_for(OFF_LAW, sc), events=False, record=False)
    return r.theta_rad.copy()


# ------------------------------------------------------------------------------------------------
# The runner: one job = one episode flown by every law.

_CTX: dict = {}


def _init_worker(spec: MonteCarloSpec, laws: tuple[str, ...], theta_des: np.ndarray) -> None:
    base = base_scenario(spec)
    _CTX.clear()
    _CTX.update(spec=spec, base=base, theta_des=theta_des,
                law_files={k: law_for(k, base) for k in laws})


def _episode_job(episode: Episode) -> list[Outcome]:
    spec, base, theta_des = _CTX["spec"], _CTX["base"], _CTX["theta_des"]
    sc, veh = episode_setup(base, episode)
    out = []
    for kind, lf in _CTX["law_files"].items():
        r = run_episode(sc, lf, veh, episode.extra_delay_s, episode.delay_onset_s)
        out.append(check_run(r, lf, veh, theta_des, episode.first_fault_s, episode.index,
                             spec.loss_error_deg))
    return out


@dataclass
class MonteCarloResult:
    """Every episode and, per law, its outcomes (in episode order)."""

    spec: MonteCarloSpec
    seed: int
    laws: tuple[str, ...]
    episodes: list[Episode]
    outcomes: dict[str, list[Outcome]] = field(default_factory=dict)
    wall_s: float = 0.0
    workers: int = 1
    #: the augmenter's |u_a| limit per axis, N m (min(u_a_limit_nm, torque_limit_nm))
    u_a_limit_nm: tuple = ()


def run_monte_carlo(n_episodes: int, seed: int, laws: Sequence[str] = LAWS, workers: int = 2,
                    spec: MonteCarloSpec = MonteCarloSpec(),
                    progress: Callable[[int], None] | None = None) -> MonteCarloResult:
    """Draw ``n_episodes`` with ``default_rng(seed)`` and fly each with every law in ``laws``.

    Parameters
    ----------
    n_episodes : int
        Number of episodes.
    seed : int
        Seed of the episode generator (the results do not depend on ``workers``).
    laws : sequence of str
        Law kinds (registered names; default: all of them); ``"off"`` must be among them (it
        is the comparison).
    workers : int
        Processes; 1 runs in this process.
    progress : callable, optional
        Called with 1 after each episode.
    """
    import time

    laws = tuple(laws)
    if OFF_LAW not in laws:
        raise ValueError(f"laws {laws!r}: {OFF_LAW!r} (the baseline alone) must be among them")
    t0 = time.perf_counter()
    episodes = make_episodes(n_episodes, np.random.default_rng(seed), spec)
    theta_des = desired_response(spec)
    per_episode: list[list[Outcome]] = []
    if workers <= 1:
        _init_worker(spec, laws, theta_des)
        for ep in episodes:
            per_episode.append(_episode_job(ep))
            if progress:
                progress(1)
    else:
        chunk = max(1, min(16, n_episodes // (4 * workers)))
        with ProcessPoolExecutor(workers, initializer=_init_worker,
                                 initargs=(spec, laws, theta_des)) as ex:
            for res in ex.map(_episode_job, episodes, chunksize=chunk):
                per_episode.append(res)
                if progress:
                    progress(1)
    outcomes = {k: [row[i] for row in per_episode] for i, k in enumerate(laws)}
    base = base_scenario(spec)
    aug = law_for(DEFAULT_LAW, base).augmenter
    lim = tuple(min(a, b) for a, b in zip(aug.u_a_limit_nm, base.vehicle.torque_limit_nm))
    return MonteCarloResult(spec=spec, seed=seed, laws=laws, episodes=episodes,
                            outcomes=outcomes, wall_s=time.perf_counter() - t0,
                            workers=max(1, workers), u_a_limit_nm=lim)


# ------------------------------------------------------------------------------------------------
# Summary

PERCENTILES = (5, 25, 50, 75, 95)


def _dist(x: np.ndarray) -> dict:
    x = np.asarray(x, float)
    d = {f"p{p}": float(np.percentile(x, p)) for p in PERCENTILES}
    d["mean"] = float(np.mean(x))
    return d


def summarise(res: MonteCarloResult) -> dict:
    """Per law: the invariants (counts and shares), loss of control, the average-error distribution
    and, for the adaptive laws, the paired comparison with "off" on the same episodes."""
    out: dict = {"episodes": len(res.episodes), "seed": res.seed, "wall_s": res.wall_s,
                 "workers": res.workers, "u_a_limit_nm": list(res.u_a_limit_nm), "laws": {}}
    off = res.outcomes[OFF_LAW]
    off_avg = np.array([o.avg_error_deg for o in off])
    off_lost = np.array([o.lost_control for o in off])
    for kind in res.laws:
        oc = res.outcomes[kind]
        ticks = sum(o.ticks for o in oc)
        avg = np.array([o.avg_error_deg for o in oc])
        lost = np.array([o.lost_control for o in oc])
        row = {
            "runs": len(oc), "samples": ticks,
            "bounds_ok_share": sum(o.bound_ok_ticks for o in oc) / ticks,
            "limit_ok_share": sum(o.limit_ok_ticks for o in oc) / ticks,
            "cmd_ok_share": sum(o.cmd_ok_ticks for o in oc) / ticks,
            "nonfinite_values": sum(o.nonfinite_values for o in oc),
            "faults_latched": sum(o.fault_latched for o in oc),
            "worst_bound_excess": max(o.worst_bound_excess for o in oc),
            "at_bound_share": sum(o.at_bound_ticks for o in oc) / ticks,
            "at_limit_share": sum(o.at_limit_ticks for o in oc) / ticks,
            "max_abs_u_a_nm": max(o.max_abs_u_a_nm for o in oc),
            "lost_control": int(lost.sum()), "lost_control_share": float(lost.mean()),
            "avg_error_deg": _dist(avg),
            "avg_error_ref_deg": _dist([o.avg_error_ref_deg for o in oc]),
        }
        if kind != OFF_LAW:
            row["better_than_off_share"] = float(np.mean(avg < off_avg))
            row["diff_vs_off_deg"] = _dist(avg - off_avg)
            both = ~lost & ~off_lost
            row["ratio_vs_off_median"] = float(np.median(avg[both] / off_avg[both])) \
                if both.any() else math.nan
            row["lost_only_with_law"] = int(np.sum(lost & ~off_lost))
            row["lost_only_with_off"] = int(np.sum(off_lost & ~lost))
            #: episodes where the two disagree: (episode, max |theta - theta_ref| law, off), deg
            row["disagree"] = [(o.episode, o.max_error_ref_deg, f.max_error_ref_deg)
                               for o, f in zip(oc, off) if o.lost_control != f.lost_control]
        out["laws"][kind] = row
    kinds = {}
    for ep in res.episodes:
        first = ep.order.split(">")[0]
        kinds[first] = kinds.get(first, 0) + 1
    out["first_event_kind"] = kinds
    out["orders"] = len({ep.order for ep in res.episodes})
    out["n_thrust_losses_mean"] = float(np.mean([sum(e.kind == "thrust_loss" for e in ep.events)
                                                 for ep in res.episodes]))
    out["n_loads_mean"] = float(np.mean([sum(e.kind == "load" for e in ep.events)
                                         for ep in res.episodes]))
    return out


def format_summary(s: dict, spec: MonteCarloSpec = MonteCarloSpec()) -> str:
    """The summary as the text the benchmark prints."""
    L = []
    w0, w1 = spec.event_window_s
    L.append(f"Monte Carlo: {s['episodes']} episodes, seed {s['seed']}, "
             f"laws {', '.join(s['laws'])}")
    L.append(f"  vehicle {spec.scenario} (pitch test-bed), {spec.duration_s:g} s at 500 Hz; reference "
             f"pulse {spec.reference.amplitude_deg:g} deg, period {spec.reference.period_s:g} s, "
             f"from {spec.reference.start_s:g} s")
    L.append(f"  per episode: {spec.thrust_losses[0]}-{spec.thrust_losses[1]} thrust losses "
             f"(d in [{spec.d_pct[0]:g}, {spec.d_pct[1]:g}] % on motors {spec.motors}), "
             f"{spec.loads[0]}-{spec.loads[1]} loads ([{spec.mass_kg[0]:g}, {spec.mass_kg[1]:g}] kg "
             f"on arms {spec.arms}), extra delay [{spec.extra_delay_s[0]*1e3:g}, "
             f"{spec.extra_delay_s[1]*1e3:g}] ms, each at a uniform time in [{w0:g}, {w1:g}] s; "
             f"gyro noise [0, {spec.gyro_noise_rad_s[1]:g}] rad/s and attitude noise "
             f"[0, {spec.attitude_noise_rad[1]:g}] rad from t = 0, a noise seed per episode")
    L.append(f"  drawn: {s['n_thrust_losses_mean']:.2f} thrust losses and {s['n_loads_mean']:.2f} "
             f"loads per episode on average; {s['orders']} distinct event orders; first event "
             + ", ".join(f"{k} {v}" for k, v in sorted(s["first_event_kind"].items())))
    L.append("")
    L.append("Invariants, every control tick of every run (a sample = one tick: 15 estimates, "
             "3 axes of u_a and u):")
    L.append("  bounds: lo <= estimate <= hi exactly; u_a limit = min(u_a_limit_nm, torque_limit_nm)"
             f" = {s.get('u_a_limit_nm')} N m; u: |u_b + u_a| after saturation <= torque limit")
    L.append(f"  {'law':<5} {'runs':>5} {'samples':>9} {'bounds ok':>10} {'|u_a|<=lim':>10} "
             f"{'|u|<=lim':>9} {'non-finite':>10} {'latched':>7} {'max|u_a|':>9} "
             f"{'on bound':>9} {'at limit':>9}")
    for k, r in s["laws"].items():
        b = "n/a" if k == OFF_LAW else f"{100 * r['bounds_ok_share']:.3f}%"
        ob = "n/a" if k == OFF_LAW else f"{100 * r['at_bound_share']:.2f}%"
        L.append(f"  {k:<5} {r['runs']:>5} {r['samples']:>9} {b:>10} "
                 f"{100 * r['limit_ok_share']:>9.3f}% {100 * r['cmd_ok_share']:>8.3f}% "
                 f"{r['nonfinite_values']:>10} {r['faults_latched']:>7} "
                 f"{r['max_abs_u_a_nm']:>7.3f}Nm {ob:>9} {100 * r['at_limit_share']:>8.2f}%")
    L.append("  (on bound / at limit: share of samples with an estimate exactly on its bound / "
             "|u_a| exactly at the limit)")
    L.append("")
    L.append(f"Loss of control (|theta - theta_ref| > {spec.loss_error_deg:g} deg at any tick, or "
             "non-finite theta):")
    for k, r in s["laws"].items():
        extra = ""
        if k != OFF_LAW:
            extra = (f"   (lost only with {k}: {r['lost_only_with_law']}, "
                     f"only with off: {r['lost_only_with_off']})")
        L.append(f"  {k:<5} {r['lost_control']:>5} / {r['runs']}  = "
                 f"{100 * r['lost_control_share']:.2f} %{extra}")
        if r.get("disagree"):
            L.append("        where they disagree (episode: peak |theta - theta_ref| with "
                     f"{k} / off, deg): " + ", ".join(f"{e}: {a:.1f} / {b:.1f}"
                                                     for e, a, b in r["disagree"]))
    L.append("")
    L.append("Average error after the first fault, deg: mean |theta - theta_desired| over "
             "[t_first_fault, end]")
    L.append("  (theta_desired = the same reference flown by the baseline alone on the nominal "
             "vehicle, no faults/noise/delay)")
    hdr = "".join(f"{'p' + str(p):>8}" for p in PERCENTILES)
    L.append(f"  {'law':<5}{hdr}{'mean':>8}  better than off  median ratio to off")
    for k, r in s["laws"].items():
        d = r["avg_error_deg"]
        vals = "".join(f"{d['p' + str(p)]:>8.3f}" for p in PERCENTILES)
        extra = ""
        if k != OFF_LAW:
            extra = (f"  {100 * r['better_than_off_share']:>13.1f} %  "
                     f"{r['ratio_vs_off_median']:>10.3f}")
        L.append(f"  {k:<5}{vals}{d['mean']:>8.3f}{extra}")
    for k, r in s["laws"].items():
        if k == OFF_LAW:
            continue
        d = r["diff_vs_off_deg"]
        vals = "".join(f"{d['p' + str(p)]:>8.3f}" for p in PERCENTILES)
        L.append(f"  {'diff':<5}{vals}{d['mean']:>8.3f}  {k} - off, paired on the same episode")
    L.append("")
    L.append("The same mean against the raw reference, mean |theta - theta_ref| after the first "
             "fault, deg:")
    for k, r in s["laws"].items():
        d = r["avg_error_ref_deg"]
        vals = "".join(f"{d['p' + str(p)]:>8.3f}" for p in PERCENTILES)
        L.append(f"  {k:<5}{vals}{d['mean']:>8.3f}")
    return "\n".join(L)


def default_workers() -> int:
    """2, or 1 on a one-CPU machine."""
    return 2 if (os.cpu_count() or 1) >= 2 else 1


def criteria(s: dict) -> list[tuple[str, bool]]:
    """The Monte Carlo pass criteria on a :func:`summarise` dict, as (statement, holds)."""
    laws = s["laws"]
    off = laws[OFF_LAW]
    out = []
    for k, r in laws.items():
        if k != OFF_LAW:
            out.append((f"{k}: every estimate inside its projection bound in 100 % of samples",
                        r["bounds_ok_share"] == 1.0))
        out.append((f"{k}: |u_a| <= limit in 100 % of samples", r["limit_ok_share"] == 1.0))
        out.append((f"{k}: 0 non-finite values", r["nonfinite_values"] == 0))
    for k, r in laws.items():
        if k == OFF_LAW:
            continue
        out.append((f"{k}: loss-of-control share {100 * r['lost_control_share']:.2f} % <= off "
                    f"{100 * off['lost_control_share']:.2f} %",
                    r["lost_control_share"] <= off["lost_control_share"]))
        out.append((f"{k}: median average error {r['avg_error_deg']['p50']:.3f} deg < off "
                    f"{off['avg_error_deg']['p50']:.3f} deg",
                    r["avg_error_deg"]["p50"] < off["avg_error_deg"]["p50"]))
    return out
