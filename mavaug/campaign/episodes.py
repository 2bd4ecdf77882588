"""A campaign's episodes: the draw, one generator per episode, and what each flies.

Episode i is drawn from its own generator,
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))`` (the i-th child of
``SeedSequence(seed).spawn``), so it is the same whatever batch, worker or order runs it. The
draw is :func:`mavaug.campaign.draws.draw_episode` (the thrust losses, loads, sensor noise and noise
seed, extra delay and its onset), followed by what a campaign adds: the reference kind and
amplitude, the inertia scale and the plant's motor lag.

Mismatch: the plant flies inertia I0 * inertia_scale and its motors lag ``motor_lag_s``; the laws
keep the base vehicle's nominal inertia I0 and their own actuator model (their law files). Times
in s, angles in deg, masses in kg, inertia in kg m^2.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

from mavaug.campaign.spec import CampaignSpec
from mavaug.config import LawFile, ReferenceConfig, Scenario, VehicleConfig, law_for
from mavaug.campaign.checks import desired_response
from mavaug.campaign.draws import Episode, base_scenario, draw_episode, episode_setup


@dataclass(frozen=True)
class CampaignEpisode:
    """One drawn episode: the Monte Carlo draw and the campaign's own parameters."""

    index: int
    mc: Episode
    ref_kind: str
    ref_amplitude_deg: float
    inertia_scale: float
    motor_lag_s: float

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
        The faults, the reference (kind, amplitude deg) and the mismatch (inertia factor, motor
        lag s).
    """
    rng = episode_rng(spec.campaign.seed, index)
    mc = draw_episode(index, rng, _mc_spec(spec))
    r = spec.reference
    kind = r.kinds[int(rng.integers(0, len(r.kinds)))]
    amp = float(r.amplitudes_deg[int(rng.integers(0, len(r.amplitudes_deg)))])
    if kind == "zero":
        amp = 0.0
    return CampaignEpisode(index=index, mc=mc, ref_kind=kind, ref_amplitude_deg=amp,
                           inertia_scale=_uniform(rng, spec.mismatch.inertia_scale),
                           motor_lag_s=_uniform(rng, spec.mismatch.motor_lag_s))


@functools.lru_cache(maxsize=8)
def _mc_spec(spec: CampaignSpec):
    return spec.draw_spec()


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
    laws' files with the nominal inertia pinned, and the desired responses per reference."""

    def __init__(self, spec: CampaignSpec):
        self.spec = spec
        self.mc = spec.draw_spec()
        self.base = base_scenario(self.mc)
        nominal = tuple(self.base.vehicle.inertia_kg_m2)
        self.law_files: dict[str, LawFile] = {}
        for k in spec.laws:
            lf = law_for(k, self.base)
            law = lf.law
            if not law.inertia_kg_m2:
                law = dataclasses.replace(law, inertia_kg_m2=nominal)
            self.law_files[k] = dataclasses.replace(lf, law=law)
        self._desired: dict = {}

    def desired(self, ref: ReferenceConfig) -> np.ndarray:
        """theta_desired (n,), rad: ``ref`` flown by the baseline alone, nominal, no faults.

        Parameters
        ----------
        ref : ReferenceConfig
            The episode's reference.

        Returns
        -------
        numpy.ndarray, shape (n,)
            The attitude on the reference's axis per tick, rad (computed once per kind and
            amplitude).
        """
        key = (ref.kind, ref.amplitude_deg)
        if key not in self._desired:
            self._desired[key] = desired_response(dataclasses.replace(self.mc, reference=ref))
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
        base = dataclasses.replace(self.base, config=dataclasses.replace(
            self.base.config, reference=reference(self.spec, ep)))
        sc, veh = episode_setup(base, ep.mc)
        veh = dataclasses.replace(
            veh, inertia_kg_m2=tuple(i * ep.inertia_scale for i in veh.inertia_kg_m2),
            motors=dataclasses.replace(veh.motors, lag_s=ep.motor_lag_s))
        return Setup(scenario=sc, vehicle=veh, law_files=self.law_files)


@functools.lru_cache(maxsize=4)
def context(spec: CampaignSpec) -> Context:
    """The :class:`Context` of ``spec``, built once per process."""
    return Context(spec)
