"""The "no such file" line of a config name lists only scenarios: the files of configs/ with a
[scenario] table, not the vehicle, the law files or the campaign specs."""

from __future__ import annotations

import pytest

from mavaug.config import ConfigError, load_scenario
from mavaug.config.loader import scenario_names

pytestmark = pytest.mark.unit


def test_the_listing_names_only_scenarios():
    with pytest.raises(ConfigError) as exc:
        load_scenario("no-such-scenario")
    listed = str(exc.value).split("scenarios in configs/: ")[1].split(", ")
    assert listed == ["paper-hover-thrust-loss", "paper-load", "paper-pulse-thrust-loss"]
    for name in listed:
        assert load_scenario(name).config.name == name


def test_a_directory_of_mixed_files(tmp_path):
    (tmp_path / "a.toml").write_text('[scenario]\nname = "a"\n')
    (tmp_path / "veh.toml").write_text("[vehicle]\nmass_kg = 1.0\n")
    (tmp_path / "broken.toml").write_text("[scenario\n")
    (tmp_path / "law.toml").write_text('scenario = "not a table"\n')
    assert scenario_names(tmp_path) == ["a"]
