"""The study commands' ``--vehicle FILE`` and ``--law-file FILE`` (mavaug/cli/study_inputs.py
study_inputs; mavaug/config/scenario.py ScenarioSource), through click's runner on the real
command objects: the vehicle file is the one flown, a law file with another K changes the
adaptive run alone, a ``--law`` of another kind and a test-bed override on a 3-DOF vehicle are
one line with exit status 2, and a worker process reloads the same files.

The runs use a 5 s copy of paper-load (the load at 3 s, a 2 s window), so that the module
takes a few seconds.
"""

from __future__ import annotations

import dataclasses
import json
import re
import tomllib

import pytest
from click.testing import CliRunner

from mavaug import study
from mavaug.analysis import tune
from mavaug.cli import main
from mavaug.config import (
    CONFIG_DIR,
    law_for,
    load_law,
    load_scenario,
    load_vehicle,
    scenario_source,
)

pytestmark = pytest.mark.integration

QUAD_450 = CONFIG_DIR / "vehicles" / "quad-450.toml"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A 5 s paper-load (the load at 3 s, on the 30 deg segment) and an L1 law file with K
    three times the shipped one."""
    d = tmp_path_factory.mktemp("study-inputs")
    text = (CONFIG_DIR / "paper-load.toml").read_text()
    short = d / "short-load.toml"
    for a, b in (('name = "paper-load"', 'name = "short-load"'), ("duration_s = 20.0",
                 "duration_s = 5.0"), ("t0_s = 7.0", "t0_s = 3.0"), ("t_s = 7.0", "t_s = 3.0"),
                 ("window_s = 3.0", "window_s = 2.0")):
        assert a in text
        text = text.replace(a, b)
    short.write_text(text)
    law = d / "l1-k3.toml"
    shipped = (CONFIG_DIR / "l1.toml").read_text()
    k = tomllib.loads(shipped)["law"]["k_filter_x_act"]
    text = re.sub(r"(?m)^k_filter_x_act = .*$", f"k_filter_x_act = {3 * k!r}", shipped)
    assert tomllib.loads(text)["law"]["k_filter_x_act"] == 3 * k
    law.write_text(text)
    return short, law


def _json(*args) -> dict:
    r = CliRunner().invoke(main, ["simulate", *args, "--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def default(files):
    return _json(str(files[0]))


def test_simulate_flies_the_vehicle_file(files, default):
    out = _json(str(files[0]), "--vehicle", str(QUAD_450))
    assert out["inputs"] == {"vehicle": str(QUAD_450), "law_files": {}}
    assert "inputs" not in default
    # a 1.5 kg quadrotor with a 0.5 kg load: nothing like the 1-DOF test-bed's row
    assert out["nominal"]["max_error_deg"] > 2 * default["nominal"]["max_error_deg"]
    sc = load_scenario(scenario_source(files[0], vehicle=QUAD_450))
    assert sc.vehicle == load_vehicle(QUAD_450) and sc.nominal == sc.vehicle
    a, n = study.compare(sc, "l1").rows()
    assert out["adaptive"] == pytest.approx(a.as_dict(), rel=1e-12)
    assert out["nominal"] == pytest.approx(n.as_dict(), rel=1e-12)


def test_law_file_with_another_k_changes_the_adaptive_run_alone(files, default):
    out = _json(str(files[0]), "--law-file", str(files[1]))
    assert out["law"] == "l1"                       # --law left out: the file's kind
    assert out["nominal"] == default["nominal"]     # the off runs do not fly the law file
    assert out["adaptive"]["avg_error_deg"] < 0.8 * default["adaptive"]["avg_error_deg"]
    sc = load_scenario(scenario_source(files[0], law_file=files[1]))
    assert law_for("l1", sc) == load_law(files[1])          # every law_for downstream
    assert law_for("mrac", sc) == law_for("mrac", load_scenario(files[0]))


def test_law_of_another_kind_than_the_law_file_is_one_line(files):
    r = CliRunner().invoke(main, ["simulate", str(files[0]), "--law", "mrac",
                                  "--law-file", str(files[1])])
    assert r.exit_code == 2
    assert r.stderr.count("\n") == 1 and r.stdout == ""
    assert "--law mrac" in r.stderr and str(files[1]) in r.stderr and "'l1'" in r.stderr
    r = CliRunner().invoke(main, ["delay-margin", str(files[0]), "--sweep-k", "--law-file",
                                  str(CONFIG_DIR / "mrac.toml")])
    assert r.exit_code == 2 and "--sweep-k" in r.stderr and "'mrac'" in r.stderr


@pytest.mark.parametrize("command", [["simulate", "paper-pulse-thrust-loss"],
                                     ["delay-margin", "paper-hover-thrust-loss"],
                                     ["reproduce", "--no-sweep"]])
def test_test_bed_override_on_a_3dof_vehicle_is_one_line(command):
    r = CliRunner().invoke(main, [*command, "--vehicle", str(QUAD_450)])
    assert r.exit_code == 2, r.output
    assert r.stderr.count("\n") == 1 and r.stdout == ""
    assert "vehicle_overrides.com_offset_m" in r.stderr and "quad-450.toml" in r.stderr


def test_a_worker_process_reloads_the_same_files(files):
    src = scenario_source(files[0], vehicle=QUAD_450, law_file=files[1])
    here = load_scenario(src)
    # the pool of the K sweep, Table 3 and the Pareto chart, in two real processes
    there = study._pool_map(load_scenario, [src, src], workers=2)
    for sc in there:
        assert sc.source == src and sc.vehicle == here.vehicle == load_vehicle(QUAD_450)
        assert law_for("l1", sc).law.k_filter_x_act == 3 * law_for("l1").law.k_filter_x_act
        assert sc.config == here.config


def test_tune_takes_the_same_vocabulary(files, tmp_path):
    r = CliRunner().invoke(main, ["tune", str(QUAD_450), "--vehicle",
                                  str(CONFIG_DIR / "vehicles" / "quad-250.toml")])
    assert r.exit_code == 2 and "different files" in r.stderr
    r = CliRunner().invoke(main, ["tune", "--vehicle", str(QUAD_450), "--law", "mrac",
                                  "--law-file", str(files[1])])
    assert r.exit_code == 2 and "--law mrac" in r.stderr
    k3 = load_law(files[1]).law.k_filter_x_act          # 3x the shipped knob
    assert tune.candidate_law("l1", 2.0, files[1]).law.k_filter_x_act == pytest.approx(2 * k3)


def test_tuned_mrac_file_keeps_its_bounds(tmp_path):
    """--out rewrites the adaptation bandwidths in [law.adaptation_x_act] alone: the MRAC's
    theta_ub bound of the same name stays a pair."""
    lf = tune.candidate_law("mrac", 2.0)
    c = tune.Candidate(scale=2.0, knob=2.0, preflight_ok=True, preflight_lines=(),
                       discrete_spare=3.0, eq28_worst_1_s=float("nan"), margin_s=0.02,
                       margin_ratio=0.8, error_cut={"load": 2.0, "thrust-loss": 2.0})
    t = tune.Tuning(law="mrac", vehicle=str(QUAD_450), knob_name=tune.knob_name("mrac"),
                    baseline_margin_s=0.025, off_error_deg={}, candidates=(c,), chosen=c,
                    law_file=lf)
    out = tmp_path / "mrac-tuned.toml"
    out.write_text(tune.law_file_text(t))
    raw = tomllib.loads(out.read_text())
    assert raw["law"]["bounds"]["theta_ub"] == [-0.5, 0.5]
    assert load_law(out) == lf
    assert dataclasses.asdict(load_law(out).law.adaptation_x_act)["theta_ub"] == \
        pytest.approx(2 * 0.155)


def test_a_missing_file_is_one_line_naming_the_bundled_ones():
    r = CliRunner().invoke(main, ["simulate", "paper-load", "--vehicle", "no-such.toml"])
    assert r.exit_code == 2 and r.stderr.count("\n") == 1
    assert "no-such.toml" in r.stderr and "vehicles/quad-450" in r.stderr
    r = CliRunner().invoke(main, ["pareto", "--law-file", "no-such.toml"])
    assert r.exit_code == 2 and r.stderr.count("\n") == 1
    assert "law files in configs/: l1, l1-experiment, mrac" in r.stderr


def test_certify_takes_the_vehicle_and_the_law_file(files):
    """certify on quad-450 certifies that vehicle's nominal model (its K follows its actuator),
    a law file's K is the one certified, and an MRAC file is refused in one line."""
    _, law = files

    def cert(*args):
        r = CliRunner().invoke(main, ["certify", "paper-load", *args, "--json"])
        assert r.exit_code in (0, 1), r.output
        return json.loads(r.stdout)

    base, quad, k3 = cert(), cert("--vehicle", str(QUAD_450)), cert("--law-file", str(law))
    from mavaug.laws.settings import nominal_model

    lf = law_for("l1", load_scenario(scenario_source("paper-load", vehicle=QUAD_450)))
    tau_act_s = nominal_model(lf.law, load_vehicle(QUAD_450)).actuator_time_s
    assert "inputs" not in base and quad["inputs"]["vehicle"].endswith("quad-450.toml")
    assert quad["k_filter_1_s"] == pytest.approx(lf.law.k_filter_x_act / tau_act_s, rel=1e-9)
    assert quad["k_filter_1_s"] != pytest.approx(base["k_filter_1_s"])
    assert k3["k_filter_1_s"] == pytest.approx(3 * base["k_filter_1_s"], rel=1e-9)
    r = CliRunner().invoke(main, ["certify", "paper-load", "--law-file",
                                  str(CONFIG_DIR / "mrac.toml")])
    assert r.exit_code == 2 and "kind = 'mrac'" in r.output and len(r.output.splitlines()) == 1
