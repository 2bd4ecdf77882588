"""The campaign spec: the shipped specs load, bad values are refused in one line, and an
episode's draw depends on the seed and its index alone."""

from __future__ import annotations

import subprocess

import pytest
from support.campaign import MAVAUG, env, write_spec

from mavaug.campaign.episodes import draw
from mavaug.campaign.rows import batch_rows
from mavaug.campaign.spec import load_spec
from mavaug.config import ConfigError

pytestmark = pytest.mark.unit


@pytest.mark.parametrize("name", ["campaign-load", "campaign-hover-thrust-loss",
                                  "campaign-pulse-thrust-loss"])
def test_shipped_specs_load_by_name(name):
    s = load_spec(name)
    assert s.laws[0] == "off" and set(s.laws) == {"off", "l1", "mrac"}
    assert s.campaign.episodes >= 1000
    assert s.campaign.scenario.startswith("paper-")


BAD = [
    ("episodes = 4", "episodes = 0", "campaign.episodes", "[1, 10000000]"),
    ('laws = ["off", "l1", "mrac"]', 'laws = ["off", "pid"]', "campaign.laws", "one of"),
    ("mass_kg = [0.0, 0.8]", "mass_kg = [0.8, 0.1]", "load.mass_kg", "lo <= hi"),
    ("d_pct = [-30.0, 0.0]", "d_pct = [-300.0, 0.0]", "thrust_loss.d_pct", "[-100.0, 100.0]"),
    ('kinds = ["pulse", "step"]', 'kinds = ["ramp"]', "reference.kinds", "'pulse'"),
    ("t_s = [0.2, 0.8]\n\n[thrust_loss]", "t_s = [0.2, 9.0]\n\n[thrust_loss]", "load.t_s",
     "duration_s = 1.0"),
    ("inertia_scale = [0.8, 1.25]", "inertia_scale = [0.8, nan]", "mismatch.inertia_scale",
     "finite"),
    ("[mismatch]", "[mismatch]\nwind = 3", "mismatch.wind", "unknown key"),
    ('scenario = "paper-load"', 'scenario = "no-such"', "campaign.scenario", "does not load"),
]


@pytest.mark.parametrize("good,bad,key,allowed", BAD, ids=[b[2] for b in BAD])
def test_bad_values_are_refused_naming_file_key_value(tmp_path, good, bad, key, allowed):
    p = write_spec(tmp_path / "spec.toml")
    text = p.read_text()
    assert good in text
    p.write_text(text.replace(good, bad, 1))
    with pytest.raises(ConfigError) as exc:
        load_spec(p)
    msg = str(exc.value)
    assert "\n" not in msg
    assert str(p) in msg and f"key '{key}" in msg and allowed in msg, msg


def test_cli_prints_one_line_and_exits_2(tmp_path):
    p = write_spec(tmp_path / "spec.toml")
    p.write_text(p.read_text().replace("episodes = 4", "episodes = -3"))
    r = subprocess.run([*MAVAUG, "campaign", str(p), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, env=env(), timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "campaign.episodes" in lines[0] and "-3" in lines[0], r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "out").exists()


def test_an_episode_depends_on_the_seed_and_its_index_alone(tmp_path):
    spec = load_spec(write_spec(tmp_path / "spec.toml", episodes=6, seed=11,
                                duration_s=0.9))
    assert draw(spec, 4) == draw(spec, 4)
    assert draw(spec, 4) != draw(spec, 3)
    other = load_spec(write_spec(tmp_path / "other.toml", episodes=6, seed=12,
                                 duration_s=0.9))
    assert draw(other, 4).mc.sensor_seed != draw(spec, 4).mc.sensor_seed
    whole = batch_rows(spec, 1, 4, core="scalar")
    parts = batch_rows(spec, 3, 4, core="scalar") + batch_rows(spec, 1, 3, core="scalar")
    key = lambda r: (r["episode"], r["law"])  # noqa: E731
    drop = ("run_s",)
    a = sorted(({k: v for k, v in r.items() if k not in drop} for r in whole), key=key)
    b = sorted(({k: v for k, v in r.items() if k not in drop} for r in parts), key=key)
    assert [r["episode"] for r in a] == [1, 1, 1, 2, 2, 2, 3, 3, 3]
    assert repr(a) == repr(b)
