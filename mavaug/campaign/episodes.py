"""A campaign's episodes: the draw, one generator per episode, and what each flies.

Episode i is drawn from its own generator,
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))`` (the i-th child of
``SeedSequence(seed).spawn``), so it is the same whatever batch, worker or order runs it. The
draw is :func:`mavaug.campaign.draws.draw_episode` (the thrust losses, loads, sensor noise and noise
seed, extra delay and its onset), followed by what a campaign adds: the reference kind and
amplitude, the inertia scale and the plant's motor lag. A campaign over vehicles
(``campaign.vehicles``, ``campaign.baselines``) draws the episode's vehicle and baseline first,
from the same generator; its loads may be shares of that vehicle's mass
(``load.mass_share``), its thrust losses shares of a motor's hover thrust
(``thrust_loss.share_pct``, turned into d by the vehicle's throttle map) and its motor lag a
multiple of the vehicle's (``mismatch.motor_lag_scale``). A spec without those keys draws
exactly as before.

Mismatch: the plant flies inertia I0 * inertia_scale and its motors lag ``motor_lag_s``; the laws
keep the episode's vehicle's nominal inertia I0 and their own actuator model (their law files).
Times in s, angles in deg, masses in kg, inertia in kg m^2.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

from mavaug.campaign.spec import CampaignSpec, fleet_vehicle
from mavaug.config import LawFile, ReferenceConfig, Scenario, VehicleConfig, law_for
from mavaug.campaign.checks import desired_response
from mavaug.campaign.draws import Episode, base_scenario, draw_episode, episode_setup
from sitl_plant.faults import resolved_event
from sitl_plant.motors import motor_params


@dataclass(frozen=True)
class CampaignEpisode:
    """One drawn episode: the Monte Carlo draw and the campaign's own parameters."""

    index: int
    mc: Episode
    ref_kind: str
    ref_amplitude_deg: float
    inertia_scale: float
    motor_lag_s: float
    #: the vehicle drawn from ``campaign.vehicles`` ("" = the base scenario's) and the baseline
    #: drawn from ``campaign.baselines`` ("" = the vehicle file's own)
    vehicle: str = ""
    baseline: str = ""

    @property
    def first_fault_s(self) -> float:
        """Start of the average-error window: the first timed event, s."""
        return self.mc.first_fault_s


def episode_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of episode ``index``: child ``index`` of ``SeedSequence(seed).spawn``.

    Parameters
    ----------
    seed : int
        The campaign's seed.
    index : int
        The episode's number, from 0.

    Returns
    -------
    numpy.random.Generator
        The episode's own generator.
    """
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def _uniform(rng: np.random.Generator, pair) -> float:
    return float(rng.uniform(pair[0], pair[1]))


def draw(spec: CampaignSpec, index: int) -> CampaignEpisode:
    """Draw episode ``index`` of ``spec`` (deterministic in the spec's seed and ``index``).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    index : int
        The episode's number, from 0.

    Returns
    -------
    CampaignEpisode
        The vehicle and baseline (a campaign over vehicles), the faults (loads in kg, thrust
        losses as d in %), the reference (kind, amplitude deg) and the mismatch (inertia
        factor, motor lag s).
    """
    rng = episode_rng(spec.campaign.seed, index)
    c = spec.campaign
    vehicle = c.vehicles[int(rng.integers(0, len(c.vehicles)))] if c.vehicles else ""
    baseline = c.baselines[int(rng.integers(0, len(c.baselines)))] if c.baselines else ""
    veh = fleet_vehicle(spec, vehicle, baseline)
    mc = draw_episode(index, rng, _mc_spec(spec, veh.mass_kg))
    if spec.thrust_loss.share_pct is not None:
        motor = motor_params(veh)
        mc = dataclasses.replace(mc, events=tuple(resolved_event(e, motor) for e in mc.events))
    r = spec.reference
    kind = r.kinds[int(rng.integers(0, len(r.kinds)))]
    amp = float(r.amplitudes_deg[int(rng.integers(0, len(r.amplitudes_deg)))])
    if kind == "zero":
        amp = 0.0
    inertia_scale = _uniform(rng, spec.mismatch.inertia_scale)
    m = spec.mismatch
    lag_s = (_uniform(rng, m.motor_lag_s) if m.motor_lag_scale is None
             else _uniform(rng, m.motor_lag_scale) * veh.motors.lag_s)
    return CampaignEpisode(index=index, mc=mc, ref_kind=kind, ref_amplitude_deg=amp,
                           inertia_scale=inertia_scale, motor_lag_s=lag_s, vehicle=vehicle,
                           baseline=baseline)


@functools.lru_cache(maxsize=64)
def _mc_spec(spec: CampaignSpec, mass_kg: float):
    """The draw's ranges for a vehicle of ``mass_kg`` (the loads' shares turned into kg)."""
    d = spec.draw_spec()
    share = spec.load.mass_share
    if share is None:
        return d
    return dataclasses.replace(d, mass_kg=(share[0] * mass_kg, share[1] * mass_kg))


def reference(spec: CampaignSpec, ep: CampaignEpisode) -> ReferenceConfig:
    """The episode's attitude reference.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    ep : CampaignEpisode
        The episode.

    Returns
    -------
    ReferenceConfig
        Its kind and amplitude (deg) with the spec's axis, start (s), period (s) and duty.
    """
    r = spec.reference
    return ReferenceConfig(kind=ep.ref_kind, axis=r.axis, amplitude_deg=ep.ref_amplitude_deg,
                           start_s=r.start_s, period_s=r.period_s, duty=r.duty)


@dataclass(frozen=True)
class Setup:
    """What one episode flies: its scenario, the plant's vehicle and each law's file."""

    scenario: Scenario
    vehicle: VehicleConfig
    law_files: dict


class Context:
    """What every episode of one spec shares (loaded once per process): the base scenario, the
    laws' files with the nominal inertia pinned, and the desired responses per reference; for a
    campaign over vehicles, the same per vehicle and baseline (:meth:`fleet`)."""

    def __init__(self, spec: CampaignSpec):
        self.spec = spec
        self.mc = spec.draw_spec()
        self.base = base_scenario(self.mc)
        self.law_files = self._law_files(self.base)
        self._fleet: dict = {}
        self._desired: dict = {}

    def _law_files(self, base: Scenario) -> dict[str, LawFile]:
        """Each law's file for ``base``, the nominal inertia pinned to its vehicle's."""
        nominal = tuple(base.vehicle.inertia_kg_m2)
        out: dict[str, LawFile] = {}
        for k in self.spec.laws:
            lf = law_for(k, base)
            law = lf.law
            if not law.inertia_kg_m2:
                law = dataclasses.replace(law, inertia_kg_m2=nominal)
            out[k] = dataclasses.replace(lf, law=law)
        return out

    def fleet(self, vehicle: str = "", baseline: str = "") -> tuple[Scenario, dict]:
        """The base scenario and the laws' files of a vehicle and baseline of the spec.

        Parameters
        ----------
        vehicle, baseline : str
            An episode's ``vehicle`` and ``baseline`` (:class:`CampaignEpisode`; "" the base
            scenario's vehicle, the vehicle file's baseline).

        Returns
        -------
        tuple of (Scenario, dict)
            The scenario every episode on that vehicle starts from (its nominal model the
            vehicle itself) and each law's file, by law name.
        """
        key = (vehicle, baseline)
        if key == ("", ""):
            return self.base, self.law_files
        if key not in self._fleet:
            v = fleet_vehicle(self.spec, *key)
            base = dataclasses.replace(self.base, vehicle=v, nominal_vehicle=None)
            self._fleet[key] = (base, self._law_files(base))
        return self._fleet[key]

    def desired(self, ref: ReferenceConfig, ep: CampaignEpisode | None = None) -> np.ndarray:
        """theta_desired (n,), rad: ``ref`` flown by the baseline alone, nominal, no faults.

        Parameters
        ----------
        ref : ReferenceConfig
            The episode's reference.
        ep : CampaignEpisode, optional
            The episode, for its vehicle and baseline (default: the base scenario's).

        Returns
        -------
        numpy.ndarray, shape (n,)
            The attitude on the reference's axis per tick, rad (computed once per vehicle,
            baseline, kind and amplitude).
        """
        fleet = ("", "") if ep is None else (ep.vehicle, ep.baseline)
        key = (ref.kind, ref.amplitude_deg, *fleet)
        if key not in self._desired:
            base = None if fleet == ("", "") else self.fleet(*fleet)[0]
            self._desired[key] = desired_response(dataclasses.replace(self.mc, reference=ref),
                                                  base)
        return self._desired[key]

    def setup(self, ep: CampaignEpisode) -> Setup:
        """The episode's scenario (reference, events) and plant vehicle (noise, mismatch).

        Parameters
        ----------
        ep : CampaignEpisode
            The episode.

        Returns
        -------
        Setup
            The scenario, the plant's vehicle and the laws' files.
        """
        fleet, law_files = self.fleet(ep.vehicle, ep.baseline)
        base = dataclasses.replace(fleet, config=dataclasses.replace(
            fleet.config, reference=reference(self.spec, ep)))
        sc, veh = episode_setup(base, ep.mc)
        veh = dataclasses.replace(
            veh, inertia_kg_m2=tuple(i * ep.inertia_scale for i in veh.inertia_kg_m2),
            motors=dataclasses.replace(veh.motors, lag_s=ep.motor_lag_s))
        return Setup(scenario=sc, vehicle=veh, law_files=law_files)


@functools.lru_cache(maxsize=4)
def context(spec: CampaignSpec) -> Context:
    """The :class:`Context` of ``spec``, built once per process."""
    return Context(spec)
