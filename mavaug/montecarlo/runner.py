"""The Monte Carlo runner: one job = one episode flown by every law, in worker processes.

The results do not depend on the number of workers: the episodes are drawn up front from the
seed, and each job is one episode.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from mavaug.config import law_for
from mavaug.laws import DEFAULT_LAW, OFF_LAW, law_names
from mavaug.montecarlo.checks import Outcome, check_run, desired_response
from mavaug.montecarlo.episodes import (
    DEFAULT_SPEC,
    Episode,
    MonteCarloSpec,
    base_scenario,
    episode_setup,
    make_episodes,
    run_episode,
)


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
    for lf in _CTX["law_files"].values():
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
    #: the augmenter's |u_a| limit per axis, N m (u_a_limit_frac * torque_limit_nm)
    u_a_limit_nm: tuple = ()


def run_monte_carlo(n_episodes: int, seed: int, laws: Sequence[str] = LAWS, workers: int = 2,
                    spec: MonteCarloSpec = DEFAULT_SPEC,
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
    lim = tuple(f * t for f, t in zip(aug.u_a_limit_frac, base.vehicle.torque_limit_nm))
    return MonteCarloResult(spec=spec, seed=seed, laws=laws, episodes=episodes,
                            outcomes=outcomes, wall_s=time.perf_counter() - t0,
                            workers=max(1, workers), u_a_limit_nm=lim)


def default_workers() -> int:
    """2, or 1 on a one-CPU machine."""
    return 2 if (os.cpu_count() or 1) >= 2 else 1
