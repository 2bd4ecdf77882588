"""A campaign's draw of faults: the ranges (:class:`DrawSpec`), the draw of one episode
(:func:`draw_episode`) and its flight (:func:`run_episode`).

What one draw holds (:class:`Episode`; each from the generator it is given, no global random
state; :mod:`mavaug.campaign.episodes` gives each episode its own generator):

- sensor noise from t = 0: gyro and attitude noise levels drawn uniformly, with a fresh noise
  seed per episode (``dataclasses.replace`` on ``vehicle.sensors``);
- timed events, each at a time drawn uniformly in its window, so their order is random: thrust
  losses (d uniform in its range, or the share of hover thrust lost uniform in
  ``thrust_loss_pct``, on distinct motors drawn from ``motors``), load steps (a mass
  uniform in its range, on distinct arms drawn from ``arms``) and the onset of an extra input
  delay (uniform in its range). On the plus frame, motors and arms 2 and 3 act on pitch; 1 and 4
  sit on the roll axis, which the test-bed does not have, so a fault there is a no-op.

:func:`run_episode` is :func:`mavaug.engine.run` with the extra input delay switched on at its
event time (``extra_delay_onset_s``) instead of at t = 0. Times in s, torques in N m, throttle
offsets d in %, masses in kg, noise in rad/s and rad. :data:`DEFAULT_SPEC` is the draw of the
earlier stand-alone Monte Carlo (paper-load, a 30 deg pulse wave on pitch, 8 s).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from mavaug import engine
from mavaug.config import (
    EventConfig,
    LawFile,
    ReferenceConfig,
    Scenario,
    VehicleConfig,
    load_scenario,
)


@dataclass(frozen=True)
class DrawSpec:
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
    #: a thrust loss as the share of the motor's hover thrust lost, % (None: d from d_pct)
    thrust_loss_pct: tuple[float, float] | None = None
    #: motors and arms drawn from (plus frame: 2 front, 3 rear act on pitch)
    motors: tuple[int, ...] = (2, 3)
    arms: tuple[int, ...] = (2, 3)
    gyro_noise_rad_s: tuple[float, float] = (0.0, 0.02)
    attitude_noise_rad: tuple[float, float] = (0.0, 0.004)
    extra_delay_s: tuple[float, float] = (0.0, 0.006)
    #: loss of control: |theta - theta_ref| above this at any time, deg
    loss_error_deg: float = 45.0
    #: own windows of the thrust losses, the loads and the delay onset, s (None = event_window_s)
    thrust_window_s: tuple[float, float] | None = None
    load_window_s: tuple[float, float] | None = None
    delay_window_s: tuple[float, float] | None = None


#: the spec every function here uses unless given another (frozen: shared safely)
DEFAULT_SPEC = DrawSpec()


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


def _window(spec: DrawSpec, own: tuple[float, float] | None) -> tuple[float, float]:
    return spec.event_window_s if own is None else own


def draw_episode(index: int, rng: np.random.Generator,
                 spec: DrawSpec = DEFAULT_SPEC) -> Episode:
    """Draw one episode (number ``index``) from ``spec`` with ``rng``.

    A campaign (:func:`mavaug.campaign.episodes.draw`) calls it on a generator of the
    episode's own. Times in s.

    Parameters
    ----------
    index : int
        The episode's number (kept in the episode).
    rng : numpy.random.Generator
        The episode's generator; every draw comes from it.
    spec : DrawSpec
        The ranges drawn from (times s, throttle offsets %, masses kg, noise rad/s and rad).

    Returns
    -------
    Episode
        The sensor noise levels and seed, the extra delay (s) and its onset (s), and the
        timed thrust losses and loads, sorted by time.
    """
    lo_t, hi_t = _window(spec, spec.thrust_window_s)
    events = []
    n_thrust = int(rng.integers(spec.thrust_losses[0], spec.thrust_losses[1] + 1))
    share = spec.thrust_loss_pct
    for m in rng.choice(spec.motors, size=min(n_thrust, len(spec.motors)), replace=False):
        t_s = float(rng.uniform(lo_t, hi_t))
        if share is None:
            ev = EventConfig(t_s=t_s, kind="thrust_loss", motor=int(m),
                             d_pct=float(rng.uniform(*spec.d_pct)))
        else:
            ev = EventConfig(t_s=t_s, kind="thrust_loss", motor=int(m),
                             thrust_loss_pct=float(rng.uniform(*share)))
        events.append(ev)
    lo_t, hi_t = _window(spec, spec.load_window_s)
    n_load = int(rng.integers(spec.loads[0], spec.loads[1] + 1))
    for a in rng.choice(spec.arms, size=min(n_load, len(spec.arms)), replace=False):
        events.append(EventConfig(t_s=float(rng.uniform(lo_t, hi_t)), kind="load",
                                  arm=int(a), mass_kg=float(rng.uniform(*spec.mass_kg))))
    events.sort(key=lambda e: e.t_s)
    lo_t, hi_t = _window(spec, spec.delay_window_s)
    return Episode(
        index=index, sensor_seed=int(rng.integers(0, 2**31 - 1)),
        gyro_noise_rad_s=float(rng.uniform(*spec.gyro_noise_rad_s)),
        attitude_noise_rad=float(rng.uniform(*spec.attitude_noise_rad)),
        extra_delay_s=float(rng.uniform(*spec.extra_delay_s)),
        delay_onset_s=float(rng.uniform(lo_t, hi_t)),
        events=tuple(events))


def base_scenario(spec: DrawSpec = DEFAULT_SPEC) -> Scenario:
    """The spec's scenario with its reference and duration, and no events.

    Parameters
    ----------
    spec : DrawSpec
        The draw's scenario, reference and duration (s).

    Returns
    -------
    Scenario
        The scenario every episode starts from.
    """
    sc = load_scenario(spec.scenario)
    cfg = dataclasses.replace(sc.config, name=f"{sc.config.name}-montecarlo",
                              duration_s=spec.duration_s, reference=spec.reference, events=(),
                              t0_s=-1.0)
    return dataclasses.replace(sc, config=cfg)


def episode_setup(base: Scenario, episode: Episode) -> tuple[Scenario, VehicleConfig]:
    """The episode's scenario (its events) and vehicle (its sensor noise and noise seed).

    Parameters
    ----------
    base : Scenario
        The scenario every episode starts from (:func:`base_scenario`).
    episode : Episode
        The draw.

    Returns
    -------
    scenario : Scenario
        ``base`` with the episode's events.
    vehicle : VehicleConfig
        The plant's vehicle with the episode's noise levels (rad/s, rad) and seed.
    """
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
