"""Scenario files that replay one campaign episode alone with ``mavaug simulate``.

For episode i the report writes ``episode-NNNNNN.toml`` (the scenario: the episode's reference,
its thrust losses and loads at their times, its extra input delay as a ``delay`` event at the
engine's onset tick, the plant's inertia, motor lag, sensor noise and noise seed as vehicle
overrides) and one law file per adaptive law beside it (the campaign's law file with the
nominal inertia pinned, so the laws keep their nominal model under an inertia mismatch).
``mavaug simulate episode-NNNNNN.toml --law l1`` flies it: the campaign's run exactly.

The files name what they load (the vehicle, a law file) relative to the package's configs (a
name such as ``vehicle`` or ``vehicles/quad-450.toml``) or, for a file outside them, relative to
the replay file's folder: never an absolute path of the machine that wrote them, so a campaign
folder that is copied or moved replays. The window (``t0_s``, ``window_s``) runs from the
first fault to the end of the episode.

:func:`replay_episode` flies a replay file with every law and measures it as the campaign
does (:func:`mavaug.campaign.rows.attitude_columns`): ``mavaug campaign replay DIR EPISODE``
prints that episode's own figures (never the paper's rows) and says when its attitude left the
loss-of-control limit.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

from mavaug.campaign.episodes import CampaignEpisode, context, draw
from mavaug.campaign.spec import (
    CampaignSpec,
    CampaignTable,
    LoadTable,
    MismatchTable,
    ReferenceTable,
    ThrustLossTable,
)
from mavaug.config import resolve
from mavaug.config.loader import CONFIG_DIR, _build


def spec_from_dict(d: dict, file: str) -> CampaignSpec:
    """The spec a manifest holds (:meth:`CampaignSpec.as_dict`), checked like a spec file.

    Parameters
    ----------
    d : dict
        The manifest's ``spec``.
    file : str
        The manifest's path, named in an error.

    Returns
    -------
    CampaignSpec
        The spec.

    Raises
    ------
    ConfigError
        A key or value that is not allowed (one line).
    """
    kw = {t: _build(file, t, d.get(t, {}), cls) for t, cls in (
        ("campaign", CampaignTable), ("reference", ReferenceTable), ("load", LoadTable),
        ("thrust_loss", ThrustLossTable), ("mismatch", MismatchTable))}
    return CampaignSpec(**kw, path=file)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"not finite: {v!r}")
        return repr(v)
    return str(v)


def toml_text(tables: dict, prefix: str = "") -> str:
    """A nested dict as TOML: scalars and lists first, then sub-tables (empty lists and None
    left out: the schemas read an absent key as its default).

    Parameters
    ----------
    tables : dict
        The tables: scalars, lists, nested dicts.
    prefix : str
        The dotted name of ``tables`` itself ("" at the top).

    Returns
    -------
    str
        The TOML text.
    """
    lines, subs = [], []
    for k, v in tables.items():
        if isinstance(v, dict):
            subs.append((k, v))
        elif v is not None and not (isinstance(v, (list, tuple)) and not v):
            lines.append(f"{k} = {_value(v)}")
    out = "\n".join(lines) + ("\n" if lines else "")
    for k, v in subs:
        name = f"{prefix}.{k}" if prefix else k
        out += f"\n[{name}]\n" + toml_text(v, name)
    return out


def _merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def portable(path: Path, out_dir: Path) -> str:
    """How a replay file in ``out_dir`` names ``path``: its name in the package's configs
    (``vehicle``, ``vehicles/quad-450.toml``) if it is one, else a path relative to
    ``out_dir``.

    Parameters
    ----------
    path : Path
        The file named.
    out_dir : Path
        Where the replay file goes.

    Returns
    -------
    str
        The name to write.
    """
    path = Path(path).resolve()
    cfg = Path(CONFIG_DIR).resolve()
    if path.is_relative_to(cfg):
        rel = path.relative_to(cfg)
        return rel.stem if len(rel.parts) == 1 else rel.as_posix()
    try:
        return Path(os.path.relpath(path, Path(out_dir).resolve())).as_posix()
    except ValueError:           # another drive (Windows): nothing relative exists
        return str(path)


def _row_comment(rows: list[dict]) -> str:
    """The campaign's figures of the episode, one comment line per law."""
    out = ""
    for r in rows:
        left = r.get("left_attitude_s", math.nan)
        lost = ("LOST CONTROL" + (f" (abs(theta) above the limit from t = {left:.3f} s)"
                                  if left == left else " (error above the limit)")
                if r.get("lost_control") else "in control")
        out += (f"# campaign row, {r['law']}: {lost}; peak abs(theta) "
                f"{r.get('max_abs_theta_deg', math.nan):.3f} deg, peak error against the "
                f"desired response {r.get('max_error_deg', math.nan):.3f} deg, average error "
                f"{r.get('avg_error_deg', math.nan):.3f} deg\n")
    return out


def write_replay(spec: CampaignSpec, episode: int, out_dir: Path,
                 rows: list[dict] | None = None) -> Path:
    """Write the scenario file of ``episode`` (and its law files) into ``out_dir``; ``rows``
    (the campaign's rows of the episode, one per law) go in its header as comments.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    episode : int
        The episode.
    out_dir : Path
        The folder (made if missing).
    rows : list of dict, optional
        The campaign's rows of the episode.

    Returns
    -------
    Path
        The scenario file written (``episode-NNNNNN.toml``).
    """
    ctx = context(spec)
    ep: CampaignEpisode = draw(spec, episode)
    st = ctx.setup(ep)
    base = ctx.base
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = f"episode-{episode:06d}"
    names = {}
    for law, lf in st.law_files.items():
        if law in ("l1", "mrac"):
            p = out_dir / f"{stem}-{law}.toml"
            p.write_text(f"# law file of {stem} (campaign {spec.campaign.name})\n"
                         + toml_text(dataclasses.asdict(lf)))
            names[f"{law}_law"] = p.name
    veh = st.vehicle
    extra = ep.mc.extra_delay_s
    vehicle_file, own = _vehicle_file(ep, base, veh)
    over = _merge(own, {
        "inertia_kg_m2": list(veh.inertia_kg_m2),
        "motors": {"lag_s": veh.motors.lag_s},
        "sensors": {"gyro_noise_rad_s": veh.sensors.gyro_noise_rad_s,
                    "attitude_noise_rad": veh.sensors.attitude_noise_rad,
                    "seed": veh.sensors.seed}})
    cfg = st.scenario.config
    scen = {"scenario": {
        "name": stem, "description": f"campaign {spec.campaign.name}, episode {episode}, "
                                     f"seed {spec.campaign.seed}",
        "duration_s": cfg.duration_s, "kind": "sim", "t0_s": ep.first_fault_s,
        "window_s": max(1e-3, cfg.duration_s - ep.first_fault_s),
        "vehicle": portable(vehicle_file, out_dir),
        "l1_law": names.get("l1_law", portable(resolve(base.config.l1_law, base.path.parent),
                                               out_dir)),
        "mrac_law": names.get("mrac_law", portable(resolve(base.config.mrac_law,
                                                           base.path.parent), out_dir))},
        "reference": dataclasses.asdict(cfg.reference)}
    keep = {"thrust_loss": ("motor", "d_pct"), "load": ("arm", "mass_kg"), "clear": ()}
    events = "".join("\n[[events]]\n" + toml_text(
        {k: v for k, v in dataclasses.asdict(e).items()
         if k in ("t_s", "kind") or k in keep[e.kind]}) for e in cfg.events)
    if extra > 0.0:     # the engine's onset: the first tick at or after delay_onset_s
        dt_s = veh.control_dt_s
        k_on = max(0, int(math.ceil(ep.mc.delay_onset_s / dt_s - 1e-9)))
        events += "\n[[events]]\n" + toml_text({"t_s": k_on * dt_s, "kind": "delay",
                                                "delay_s": extra})
    head = (f"# Replays episode {episode} of campaign {spec.campaign.name} (seed "
            f"{spec.campaign.seed}) alone: mavaug campaign replay DIR {episode} prints its "
            f"figures;\n# mavaug simulate {stem}.toml --law l1 flies it too\n"
            + _row_comment(rows or []))
    path = out_dir / f"{stem}.toml"
    path.write_text(head + toml_text(scen) + events + "\n"
                    + toml_text({"vehicle_overrides": over}))
    return path


def _vehicle_file(ep: CampaignEpisode, base, veh) -> tuple[Path, dict]:
    """The vehicle file a replay of ``ep`` names and the overrides it starts from: the base
    scenario's file and overrides, or the episode's drawn vehicle with its drawn baseline's
    gains (``veh.baseline``, the rule's) as a ``baseline`` table."""
    if not ep.vehicle:
        own = dict(base.config.vehicle_overrides)
        if ep.baseline:
            own["baseline"] = dataclasses.asdict(veh.baseline)
        return resolve(base.config.vehicle, base.path.parent), own
    from mavaug.family import vehicle_path

    return vehicle_path(ep.vehicle), ({"baseline": dataclasses.asdict(veh.baseline)}
                                      if ep.baseline else {})


@dataclasses.dataclass
class ReplayedRun:
    """One law's replay of an episode, measured as the campaign measures it."""

    law: str
    lost_control: bool
    max_abs_theta_deg: float
    max_error_deg: float
    left_attitude_s: float
    avg_error_deg: float
    max_abs_u_a_nm: float
    #: theta at the end of the episode, deg
    final_theta_deg: float


def replay_episode(spec: CampaignSpec, path: Path,
                   episode: int | None = None) -> list[ReplayedRun]:
    """Fly the replay file at ``path`` with every law of ``spec``; measure each run over the
    whole episode (:func:`mavaug.campaign.rows.attitude_columns`, against the desired response
    the campaign used) and its average error after the first fault.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (its laws and loss thresholds).
    path : Path
        A replay file (:func:`write_replay`).
    episode : int, optional
        The episode it replays, for the desired response of its vehicle and baseline (a
        campaign over vehicles); default: the base scenario's.

    Returns
    -------
    list of ReplayedRun
        One per law: peaks and errors (deg), peak u_a (N m), loss of control.
    """
    from mavaug import engine
    from mavaug.campaign.rows import RAD2DEG, attitude_columns
    from mavaug.config import law_for, load_scenario
    from mavaug.campaign.checks import check_run

    sc = load_scenario(path)
    des = context(spec).desired(sc.config.reference,
                                None if episode is None else draw(spec, episode))
    out = []
    for law in spec.laws:
        lf = law_for(law, sc)
        run = engine.run(sc, lf)
        a = attitude_columns(run, des, spec)
        o = check_run(run, lf, sc.vehicle, des, sc.config.t0_s, -1,
                      spec.campaign.loss_error_deg)
        out.append(ReplayedRun(law=law, lost_control=a["lost_control"],
                               max_abs_theta_deg=a["max_abs_theta_deg"],
                               max_error_deg=a["max_error_deg"],
                               left_attitude_s=a["left_attitude_s"],
                               avg_error_deg=o.avg_error_deg, max_abs_u_a_nm=o.max_abs_u_a_nm,
                               final_theta_deg=float(run.theta_rad[-1] * RAD2DEG)))
    return out


def format_replay(episode: int, spec: CampaignSpec, runs: list[ReplayedRun],
                  rows: dict | None = None) -> str:
    """The replay's own figures, one line per law, and a line per loss of control; ``rows``
    (law -> the campaign's row) adds whether the replay matches the campaign.

    Parameters
    ----------
    episode : int
        The episode.
    spec : CampaignSpec
        The campaign.
    runs : list of ReplayedRun
        :func:`replay_episode`'s runs.
    rows : dict, optional
        Law -> the campaign's row of the episode.

    Returns
    -------
    str
        The lines (deg, N m, s).
    """
    lim = spec.campaign.loss_attitude_deg
    L = [f"episode {episode} of campaign {spec.campaign.name} (seed {spec.campaign.seed}), "
         "over the whole episode:",
         f"  {'law':<6}{'peak abs(theta)':>16}{'peak err':>10}{'avg err':>10}{'end theta':>11}"
         f"{'peak u_a':>10}  [deg, deg, deg, deg, N m]"]
    for r in runs:
        L.append(f"  {r.law:<6}{r.max_abs_theta_deg:>16.3f}{r.max_error_deg:>10.3f}"
                 f"{r.avg_error_deg:>10.3f}{r.final_theta_deg:>11.3f}{r.max_abs_u_a_nm:>10.3f}")
    for r in runs:
        if r.lost_control:
            when = (f"abs(theta) left +-{lim:g} deg at t = {r.left_attitude_s:.3f} s"
                    if r.left_attitude_s == r.left_attitude_s else
                    f"abs(theta - theta_desired) above {spec.campaign.loss_error_deg:g} deg")
            L.append(f"  {r.law}: LOSS OF CONTROL ({when}; peak abs(theta) "
                     f"{r.max_abs_theta_deg:.1f} deg)")
    if not any(r.lost_control for r in runs):
        L.append(f"  no loss of control: abs(theta) stayed within +-{lim:g} deg")
    if rows:
        same = all(r.law in rows and bool(rows[r.law]["lost_control"]) == r.lost_control
                   and math.isclose(rows[r.law]["max_error_deg"], r.max_error_deg,
                                    rel_tol=0, abs_tol=1e-6) for r in runs)
        L.append("  the campaign's rows: " + ("the same" if same else
                 "DIFFERENT (an extra input delay or a changed law file?)"))
    return "\n".join(L)
