"""A law is one file plus one line: a toy law registered from this file flies `mavaug simulate`.

The toy is a rate damper, u_a = -K_D omega, registered under ``damper`` with
:func:`mavaug.laws.register` (what the one line in mavaug/laws/registry.py does for a built-in
law). Registered after mavaug was imported, it must be offered by ``--law``, accepted by a law
file's ``[law] kind``, flown by the in-process engine through the augmenter, and its u_a must be
exactly what the law computed, tick by tick, once the engage ramp is over.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from click.testing import CliRunner

from mavaug.campaign.spec import load_spec
from mavaug.cli import main
from mavaug.config import ConfigError, load_law
from mavaug.laws import law_names, register, unregister
from support.campaign import write_spec
from support.damper import K_D, DamperLaw

pytestmark = pytest.mark.integration

#: after this the engage ramp (ramp_s = 0.5 s, then the rate limit) is over, s
RAMPED_S = 1.0


@pytest.fixture
def damper():
    register("damper", DamperLaw.from_config)
    yield "damper"
    unregister("damper")


def _simulate(*args):
    r = CliRunner().invoke(main, ["simulate", "paper-load", *args])
    assert r.exit_code == 0, (r.output, r.exception)
    return r.output


def _read_log(path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])}


def test_a_registered_law_is_offered_by_law_options_and_law_files(damper, tmp_path):
    assert law_names()[-1] == "damper"
    assert "[l1|mrac|off|damper]" in CliRunner().invoke(main, ["simulate", "--help"]).output
    assert "[l1|mrac|off|damper]" in CliRunner().invoke(main, ["connect", "--help"]).output
    assert "[l1|mrac|damper]" in CliRunner().invoke(main, ["demo", "--help"]).output
    r = CliRunner().invoke(main, ["simulate", "paper-load", "--law", "nope"])
    assert r.exit_code == 2
    assert "'nope' is not one of 'l1', 'mrac', 'off', 'damper'" in r.output
    law_toml = tmp_path / "damper.toml"
    law_toml.write_text('[law]\nkind = "damper"\n')
    assert load_law(law_toml).law.kind == "damper"
    spec = tmp_path / "campaign.toml"
    spec.write_text(write_spec(tmp_path / "tiny.toml").read_text().replace(
        'laws = ["off", "l1", "mrac"]', 'laws = ["damper"]'))
    assert load_spec(spec).laws == ("off", "damper")      # a campaign may fly it


def test_an_unregistered_law_kind_in_a_law_file_names_the_registered_ones(tmp_path):
    law_toml = tmp_path / "damper.toml"
    law_toml.write_text('[law]\nkind = "damper"\n')
    with pytest.raises(ConfigError, match="key 'law.kind' = 'damper': one of 'l1', 'mrac', 'off'"):
        load_law(law_toml)


def test_simulate_flies_a_registered_law_and_its_u_a_shows_in_the_numbers(damper, tmp_path):
    log = tmp_path / "damper.csv"
    out = json.loads(_simulate("--law", "damper", "--json", "--log", str(log)))
    assert out["law"] == "damper"
    off = json.loads(_simulate("--law", "off", "--json"))
    # the nominal (off) run is the same whichever law is compared; the damper's run is not
    assert out["nominal"] == off["nominal"] == off["adaptive"]
    assert out["adaptive"] != out["nominal"]
    assert out["table"]["sup_e_rad_s"] == 0.0            # no "e" estimate: nothing to report
    d = _read_log(log)
    ramped = d["t_s"] >= RAMPED_S
    q, u_a = d["omega_pitch_rad_s"][ramped], d["u_a_pitch_nm"][ramped]
    assert np.max(np.abs(q)) > 0.1                         # the pulse wave moves the vehicle
    # u_a is the law's own output, tick by tick (the log keeps 9 significant digits)
    np.testing.assert_allclose(u_a, -K_D * q, rtol=1e-8, atol=1e-12)
    # and the law's estimate is logged beside it: the rate it saw
    np.testing.assert_allclose(d["omega_seen_pitch"], d["omega_pitch_rad_s"], rtol=1e-8, atol=1e-12)
    # the extra damping is what moves the numbers: a slower, slightly smaller load response
    assert out["adaptive"]["reaction_s"] > out["nominal"]["reaction_s"]
    assert out["adaptive"]["max_error_deg"] < out["nominal"]["max_error_deg"]
