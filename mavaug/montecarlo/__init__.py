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

- bounds: each projected estimate lies inside its bound [lo, hi], compared exactly (no
  tolerance): L1's 15 (alpha1, alpha2, alpha3, lam, sigma on 3 axes, bounds of
  :func:`mavaug.laws.l1_params`), the observer MRAC's 12 gains (theta_omega, theta_ub, theta_f,
  theta_sigma, bounds of :func:`mavaug.laws.mrac_observer.mrac_params`); a law without such
  estimates (off) has nothing to check (:func:`~mavaug.montecarlo.checks.projected_estimates`);
- limit: |u_a| <= u_a_limit_frac * torque_limit_nm per axis, exactly; and the command sent to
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

Modules: :mod:`~mavaug.montecarlo.episodes` (the spec, the draw, one episode's flight),
:mod:`~mavaug.montecarlo.checks` (the per-sample checks and indicators),
:mod:`~mavaug.montecarlo.runner` (every episode with every law, in worker processes) and
:mod:`~mavaug.montecarlo.summary` (the summary, its text and the pass criteria); every public
name is re-exported here.
"""

from __future__ import annotations

from mavaug.montecarlo.checks import RAD2DEG, Outcome, check_run, desired_response
from mavaug.montecarlo.episodes import (
    DEFAULT_SPEC,
    Episode,
    MonteCarloSpec,
    base_scenario,
    draw_episode,
    episode_setup,
    make_episodes,
    run_episode,
)
from mavaug.montecarlo.runner import LAWS, MonteCarloResult, default_workers, run_monte_carlo
from mavaug.montecarlo.summary import PERCENTILES, criteria, format_summary, summarise

__all__ = ["DEFAULT_SPEC", "LAWS", "PERCENTILES", "RAD2DEG", "Episode", "MonteCarloResult",
           "MonteCarloSpec", "Outcome", "base_scenario", "check_run", "criteria",
           "default_workers", "desired_response", "draw_episode", "episode_setup", "format_summary",
           "make_episodes", "run_episode", "run_monte_carlo", "summarise"]
