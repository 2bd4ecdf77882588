"""The campaign spec (``configs/campaign-*.toml``): what episodes are drawn from, and how many.

A spec names a base scenario (its vehicle, its law files, its reference timing) and holds the
distributions of an episode. Every range ``[lo, hi]`` is drawn uniformly (``lo == hi`` fixes
the value); lists of choices are drawn with equal weights. Tables and keys:

==============================  ===========================================================
key                             meaning (unit)
==============================  ===========================================================
campaign.name                   the campaign's name
campaign.scenario               base scenario (a name in configs/ or a path)
campaign.duration_s             episode length, s
campaign.episodes               number of episodes (``--episodes`` overrides)
campaign.seed                   seed of every episode's generator
campaign.laws                   laws compared; ``off`` (the baseline alone) is always flown
campaign.loss_attitude_deg      loss of control: abs(theta) above this at any tick, deg
campaign.loss_error_deg         loss of control: abs(theta - theta_desired) above this, deg
campaign.batch_episodes         episodes per task and per Parquet partition (0 = automatic)
campaign.vehicles               3-DOF vehicles drawn from, each episode one (a family name in
                                configs/vehicles/ or a vehicle file); empty: the scenario's
campaign.baselines              baseline kinds drawn from (pid, pd, geometric: the rule of
                                sitl_plant/baseline_rules.py gives the gains); empty: the file's
reference.kinds                 reference kinds drawn from (zero, step, pulse)
reference.amplitudes_deg        amplitudes drawn from, deg
reference.start_s / period_s    pulse start and period, s; ``duty`` its duty cycle
load.count                      loads per episode, [lo, hi] (distinct arms)
load.mass_kg / arms / t_s       mass (kg), the arms drawn from, the time window (s)
load.mass_share                 mass as a share of the episode's vehicle's mass (-); replaces
                                mass_kg (for a campaign over vehicles of different sizes)
thrust_loss.count               thrust losses per episode, [lo, hi] (distinct motors)
thrust_loss.d_pct / motors      throttle offset d (%), the motors drawn from
thrust_loss.t_s                 time window, s
thrust_loss.share_pct           the motor's thrust lost at hover, % of its hover thrust;
                                replaces d_pct (d from the vehicle's throttle map)
mismatch.inertia_scale          plant inertia / the laws' nominal inertia (-)
mismatch.motor_lag_s            the plant's motor lag, s (the laws keep their model's)
mismatch.motor_lag_scale        the plant's motor lag / the vehicle's (-); replaces motor_lag_s
mismatch.extra_delay_s          extra input delay, s, from an onset drawn in ``delay_onset_s``
mismatch.gyro_noise_rad_s       gyro noise sigma, rad/s
mismatch.attitude_noise_rad     attitude noise sigma, rad
==============================  ===========================================================

Errors are :class:`mavaug.config.ConfigError`: one line naming the file, the key, the value and
what is allowed (the CLI prints it and exits with status 2).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from pathlib import Path

from mavaug.config import (
    ConfigError,
    ReferenceConfig,
    VehicleConfig,
    load_scenario,
    load_vehicle,
    resolve,
)
from mavaug.config.vehicle import BASELINE_KINDS
from mavaug.config.loader import _build, _f, _only, _read_toml
from mavaug.laws import OFF_LAW, law_names
from mavaug.campaign.draws import DrawSpec, base_scenario
from sitl_plant.baseline_rules import vehicle_with_baseline

Range = tuple[float, float]
#: episodes a campaign may hold at most
MAX_EPISODES = 10_000_000


def _range(file, key, pair, lo=None, hi=None, integer=False):
    a, b = pair
    if a > b:
        raise ConfigError(file, key, list(pair), "allowed: [lo, hi] with lo <= hi")
    if (lo is not None and a < lo) or (hi is not None and b > hi):
        raise ConfigError(file, key, list(pair), f"allowed: [lo, hi] within [{lo}, {hi}]")
    if integer and (a != int(a) or b != int(b)):
        raise ConfigError(file, key, list(pair), "allowed: whole numbers")


@dataclass(frozen=True)
class CampaignTable:
    name: str = _f("campaign")
    scenario: str = _f("paper-load")
    duration_s: float = _f(8.0, lo=0.0, lo_open=True, hi=3600.0)
    episodes: int = _f(1000, lo=1, hi=MAX_EPISODES)
    seed: int = _f(0, lo=0, hi=2**63 - 1)
    laws: tuple[str, ...] = _f(("off", "l1", "mrac"), choices=law_names)
    loss_attitude_deg: float = _f(45.0, lo=0.0, lo_open=True, hi=180.0)
    loss_error_deg: float = _f(45.0, lo=0.0, lo_open=True, hi=180.0)
    batch_episodes: int = _f(0, lo=0, hi=100_000)
    vehicles: tuple[str, ...] = _f(())
    baselines: tuple[str, ...] = _f((), choices=BASELINE_KINDS)

    def validate(self, file, prefix):
        """Check what the keys' ranges cannot; the config loader calls this on the table.

        A non-empty list of distinct laws.

        Parameters
        ----------
        file : str
            The file, named in an error.
        prefix : str
            The table's dotted key, named in an error.

        Raises
        ------
        ConfigError
            One line naming the file, the key, the value and what is allowed.
        """
        if not self.laws:
            raise ConfigError(file, f"{prefix}.laws", [], "allowed: a list of law names")
        if len(set(self.laws)) != len(self.laws):
            raise ConfigError(file, f"{prefix}.laws", list(self.laws), "allowed: distinct names")
        for key in ("vehicles", "baselines"):
            items = getattr(self, key)
            if len(set(items)) != len(items):
                raise ConfigError(file, f"{prefix}.{key}", list(items), "allowed: distinct names")


@dataclass(frozen=True)
class ReferenceTable:
    kinds: tuple[str, ...] = _f(("pulse",), choices=("zero", "step", "pulse"))
    axis: str = _f("pitch", choices=("pitch",))
    amplitudes_deg: tuple[float, ...] = _f((30.0,), lo=-90.0, hi=90.0)
    start_s: float = _f(1.0, lo=0.0)
    period_s: float = _f(4.0, lo=0.0, lo_open=True)
    duty: float = _f(0.5, lo=0.0, hi=1.0, lo_open=True)

    def validate(self, file, prefix):
        """Check what the keys' ranges cannot; the config loader calls this on the table.

        Non-empty kinds and amplitudes.

        Parameters
        ----------
        file : str
            The file, named in an error.
        prefix : str
            The table's dotted key, named in an error.

        Raises
        ------
        ConfigError
            One line naming the file, the key, the value and what is allowed.
        """
        for key in ("kinds", "amplitudes_deg"):
            if not getattr(self, key):
                raise ConfigError(file, f"{prefix}.{key}", [], "allowed: a non-empty list")


@dataclass(frozen=True)
class LoadTable:
    count: Range = _f((1.0, 2.0), lo=0.0, hi=8.0)
    mass_kg: Range = _f((0.0, 0.6), lo=0.0, hi=10.0)
    mass_share: Range | None = _f(None, lo=0.0, hi=1.0)
    arms: tuple[int, ...] = _f((2, 3), lo=1, hi=8)
    t_s: Range = _f((1.5, 6.0), lo=0.0)

    def validate(self, file, prefix):
        """Check what the keys' ranges cannot; the config loader calls this on the table.

        Each range ordered, the counts whole, arms to put loads on.

        Parameters
        ----------
        file : str
            The file, named in an error.
        prefix : str
            The table's dotted key, named in an error.

        Raises
        ------
        ConfigError
            One line naming the file, the key, the value and what is allowed.
        """
        _range(file, f"{prefix}.count", self.count, integer=True)
        _range(file, f"{prefix}.mass_kg", self.mass_kg)
        if self.mass_share is not None:
            _range(file, f"{prefix}.mass_share", self.mass_share)
        _range(file, f"{prefix}.t_s", self.t_s)
        if self.count[1] > 0 and not self.arms:
            raise ConfigError(file, f"{prefix}.arms", [], "allowed: a non-empty list of arms")


@dataclass(frozen=True)
class ThrustLossTable:
    count: Range = _f((1.0, 2.0), lo=0.0, hi=8.0)
    d_pct: Range = _f((-20.0, 0.0), lo=-100.0, hi=100.0)
    share_pct: Range | None = _f(None, lo=0.0, hi=100.0)
    motors: tuple[int, ...] = _f((2, 3), lo=1, hi=8)
    t_s: Range = _f((1.5, 6.0), lo=0.0)

    def validate(self, file, prefix):
        """Check what the keys' ranges cannot; the config loader calls this on the table.

        Each range ordered, the counts whole, motors to fail.

        Parameters
        ----------
        file : str
            The file, named in an error.
        prefix : str
            The table's dotted key, named in an error.

        Raises
        ------
        ConfigError
            One line naming the file, the key, the value and what is allowed.
        """
        _range(file, f"{prefix}.count", self.count, integer=True)
        _range(file, f"{prefix}.d_pct", self.d_pct)
        if self.share_pct is not None:
            _range(file, f"{prefix}.share_pct", self.share_pct)
        _range(file, f"{prefix}.t_s", self.t_s)
        if self.count[1] > 0 and not self.motors:
            raise ConfigError(file, f"{prefix}.motors", [], "allowed: a non-empty list of motors")


@dataclass(frozen=True)
class MismatchTable:
    inertia_scale: Range = _f((1.0, 1.0), lo=0.1, hi=10.0)
    motor_lag_s: Range = _f((0.015, 0.015), lo=0.0, hi=1.0)
    motor_lag_scale: Range | None = _f(None, lo=0.0, hi=10.0)
    extra_delay_s: Range = _f((0.0, 0.006), lo=0.0, hi=0.05)
    delay_onset_s: Range = _f((1.5, 6.0), lo=0.0)
    gyro_noise_rad_s: Range = _f((0.0, 0.02), lo=0.0, hi=1.0)
    attitude_noise_rad: Range = _f((0.0, 0.004), lo=0.0, hi=0.5)

    def validate(self, file, prefix):
        """Check what the keys' ranges cannot; the config loader calls this on the table.

        Each range ordered.

        Parameters
        ----------
        file : str
            The file, named in an error.
        prefix : str
            The table's dotted key, named in an error.

        Raises
        ------
        ConfigError
            One line naming the file, the key, the value and what is allowed.
        """
        for f in dataclasses.fields(self):
            if getattr(self, f.name) is not None:
                _range(file, f"{prefix}.{f.name}", getattr(self, f.name))


@dataclass(frozen=True)
class CampaignSpec:
    """A loaded campaign spec (see the module docstring for the keys)."""

    campaign: CampaignTable = field(default_factory=CampaignTable)
    reference: ReferenceTable = field(default_factory=ReferenceTable)
    load: LoadTable = field(default_factory=LoadTable)
    thrust_loss: ThrustLossTable = field(default_factory=ThrustLossTable)
    mismatch: MismatchTable = field(default_factory=MismatchTable)
    #: the file it came from ("" when built in code)
    path: str = ""

    @property
    def laws(self) -> tuple[str, ...]:
        """The laws flown, the baseline alone ("off") first."""
        return (OFF_LAW,) + tuple(k for k in self.campaign.laws if k != OFF_LAW)

    def with_episodes(self, n: int) -> CampaignSpec:
        """The same spec with ``n`` episodes.

        Parameters
        ----------
        n : int
            The episodes.

        Returns
        -------
        CampaignSpec
            The new spec.
        """
        return dataclasses.replace(self, campaign=dataclasses.replace(self.campaign, episodes=n))

    def draw_spec(self) -> DrawSpec:
        """The ranges of the draw (:func:`mavaug.campaign.draws.draw_episode`) this uses.

        Returns
        -------
        DrawSpec
            The scenario, duration (s), reference, event window (s), and the counts and ranges of
            thrust losses (d, %), loads (kg), delays (s) and sensor noise.
        """
        r = self.reference
        return DrawSpec(
            scenario=self.campaign.scenario, duration_s=self.campaign.duration_s,
            reference=ReferenceConfig(kind=r.kinds[0], axis=r.axis,
                                      amplitude_deg=r.amplitudes_deg[0], start_s=r.start_s,
                                      period_s=r.period_s, duty=r.duty),
            event_window_s=self.load.t_s,
            thrust_losses=(int(self.thrust_loss.count[0]), int(self.thrust_loss.count[1])),
            loads=(int(self.load.count[0]), int(self.load.count[1])),
            d_pct=self.thrust_loss.d_pct, mass_kg=self.load.mass_kg,
            thrust_loss_pct=self.thrust_loss.share_pct,
            motors=self.thrust_loss.motors, arms=self.load.arms,
            gyro_noise_rad_s=self.mismatch.gyro_noise_rad_s,
            attitude_noise_rad=self.mismatch.attitude_noise_rad,
            extra_delay_s=self.mismatch.extra_delay_s,
            loss_error_deg=self.campaign.loss_error_deg,
            thrust_window_s=self.thrust_loss.t_s, load_window_s=self.load.t_s,
            delay_window_s=self.mismatch.delay_onset_s)

    def as_dict(self) -> dict:
        """The spec as plain data (for the campaign's manifest).

        Returns
        -------
        dict
            Every table's keys, without the file's path; a key left at None (absent from the
            file: TOML has no null) is left out, so an older manifest reads the same.
        """
        d = dataclasses.asdict(self)
        d.pop("path")
        return {t: {k: v for k, v in tbl.items() if v is not None} for t, tbl in d.items()}


def _check_vehicle(file: str, spec: CampaignSpec) -> None:
    """Checks against the base scenario: it loads, and every motor, arm and time fits it."""
    try:
        sc = load_scenario(spec.campaign.scenario)
    except ConfigError as exc:
        raise ConfigError(file, "campaign.scenario", spec.campaign.scenario,
                          f"the scenario does not load ({exc})") from None
    n = 4  # the plus and x frames have 4 motors and arms
    for key, items in (("load.arms", spec.load.arms), ("thrust_loss.motors",
                                                        spec.thrust_loss.motors)):
        bad = [i for i in items if i > n]
        if bad or len(set(items)) != len(items):
            raise ConfigError(file, key, list(items),
                              f"allowed: distinct numbers in [1, {n}] ({sc.vehicle.frame} frame)")
    _check_fleet(file, spec, sc)
    dur = spec.campaign.duration_s
    for key, pair in (("load.t_s", spec.load.t_s), ("thrust_loss.t_s", spec.thrust_loss.t_s),
                      ("mismatch.delay_onset_s", spec.mismatch.delay_onset_s)):
        if pair[1] > dur:
            raise ConfigError(file, key, list(pair),
                              f"must be within the episode: [0, duration_s = {dur}]")


@functools.lru_cache(maxsize=64)
def fleet_vehicle(spec: CampaignSpec, vehicle: str = "", baseline: str = "") -> VehicleConfig:
    """The vehicle an episode of ``spec`` flies before its draw's noise and mismatch.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    vehicle : str
        One of ``campaign.vehicles`` (a family name or a vehicle file), or "" for the base
        scenario's vehicle.
    baseline : str
        One of ``campaign.baselines``, or "" for the vehicle file's own baseline.

    Returns
    -------
    VehicleConfig
        The vehicle, with the rule's gains (sitl_plant/baseline_rules.py) for ``baseline``.

    Raises
    ------
    ConfigError
        The vehicle does not load, or is not 3-DOF where a vehicle or a baseline is drawn.
    """
    from mavaug.family import family_vehicle, vehicle_path

    if vehicle:
        v = family_vehicle(vehicle, baseline) if baseline else load_vehicle(vehicle_path(vehicle))
        if not baseline and v.mode != "attitude":
            family_vehicle(vehicle, "pid")          # its one-line error: not a 3-DOF vehicle
        return v
    v = base_scenario(spec.draw_spec()).vehicle
    return vehicle_with_baseline(v, baseline) if baseline else v


def _check_fleet(file: str, spec: CampaignSpec, sc) -> None:
    """Every vehicle of ``campaign.vehicles`` loads as a 3-DOF vehicle; baselines drawn without
    vehicles need a 3-DOF base scenario."""
    c = spec.campaign
    if c.baselines and not c.vehicles and sc.vehicle.mode != "attitude":
        raise ConfigError(file, "campaign.baselines", list(c.baselines),
                          f"the scenario's vehicle is {sc.vehicle.mode!r}: baselines are drawn "
                          "for 3-DOF vehicles; allowed: give campaign.vehicles, or no baselines")
    for name in c.vehicles:
        try:
            fleet_vehicle(spec, name, c.baselines[0] if c.baselines else "")
        except ConfigError as exc:
            raise ConfigError(file, "campaign.vehicles", name,
                              f"the vehicle does not load ({exc})") from None


def load_spec(name_or_path: str | Path) -> CampaignSpec:
    """Load and check a campaign spec (a path, or a name in configs/ such as ``campaign-load``).

    Parameters
    ----------
    name_or_path : str or Path
        The spec file.

    Returns
    -------
    CampaignSpec
        The spec, every value checked, also against its base scenario's vehicle.

    Raises
    ------
    ConfigError
        One line: the file, the key, the value and what is allowed.
    """
    path = resolve(name_or_path)
    raw = _read_toml(path)
    tables = ("campaign", "reference", "load", "thrust_loss", "mismatch")
    _only(path, raw, *tables)
    if "campaign" not in raw:
        raise ConfigError(str(path), "campaign", "(missing)",
                          "a campaign spec needs a [campaign] table")
    kw = {t: _build(str(path), t, raw.get(t, {}), cls) for t, cls in zip(tables, (
        CampaignTable, ReferenceTable, LoadTable, ThrustLossTable, MismatchTable))}
    spec = CampaignSpec(**kw, path=str(path))
    _check_vehicle(str(path), spec)
    return spec
