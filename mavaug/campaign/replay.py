"""Scenario files that replay one campaign episode alone with ``mavaug simulate``.

For episode i the report writes ``episode-NNNNNN.toml`` (the scenario: the episode's reference,
its thrust losses and loads at their times, its extra input delay as a ``delay`` event at the
engine's onset tick, the plant's inertia, motor lag, sensor noise and noise seed as vehicle
overrides) and one law file per adaptive law beside it (the campaign's law file with the
nominal inertia pinned, so the laws keep their nominal model under an inertia mismatch).
``mavaug simulate episode-NNNNNN.toml --law l1`` flies it: the campaign's run exactly.
"""

from __future__ import annotations

import dataclasses
import math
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
from mavaug.config.loader import _build


def spec_from_dict(d: dict, file: str) -> CampaignSpec:
    """The spec a manifest holds (:meth:`CampaignSpec.as_dict`), checked like a spec file."""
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
    left out: the schemas read an absent key as its default)."""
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


def write_replay(spec: CampaignSpec, episode: int, out_dir: Path) -> Path:
    """Write the scenario file of ``episode`` (and its law files) into ``out_dir``."""
    ctx = context(spec)
    ep: CampaignEpisode = draw(spec, episode)
    st = ctx.setup(ep)
    base = ctx.base
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = f"episode-{episode:06d}"
    names = {}
    for law, lf in ctx.law_files.items():
        if law in ("l1", "mrac"):
            p = out_dir / f"{stem}-{law}.toml"
            p.write_text(f"# law file of {stem} (campaign {spec.campaign.name})\n"
                         + toml_text(dataclasses.asdict(lf)))
            names[f"{law}_law"] = p.name
    veh = st.vehicle
    extra = ep.mc.extra_delay_s
    over = _merge(dict(base.config.vehicle_overrides), {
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
        "window_s": max(1e-3, min(3.0, cfg.duration_s - ep.first_fault_s)),
        "vehicle": str(resolve(base.config.vehicle, base.path.parent).resolve()),
        "l1_law": names.get("l1_law", str(resolve(base.config.l1_law,
                                                  base.path.parent).resolve())),
        "mrac_law": names.get("mrac_law", str(resolve(base.config.mrac_law,
                                                      base.path.parent).resolve()))},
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
            f"{spec.campaign.seed}) alone: mavaug simulate {stem}.toml --law l1\n")
    path = out_dir / f"{stem}.toml"
    path.write_text(head + toml_text(scen) + events + "\n"
                    + toml_text({"vehicle_overrides": over}))
    return path
