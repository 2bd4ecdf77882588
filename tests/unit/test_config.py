"""Configuration loading (mavaug/config/) and the CLI's one-line error for a bad file."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from mavaug.cli import main
from mavaug.config import (
    CONFIG_DIR,
    ConfigError,
    LawFile,
    Scenario,
    VehicleConfig,
    law_for,
    load_law,
    load_scenario,
    load_vehicle,
)

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[2]
ALL_CONFIGS = sorted(CONFIG_DIR.glob("*.toml"))


def _kind(path: Path) -> str:
    import tomllib
    raw = tomllib.loads(path.read_text())
    if "campaign" in raw:
        return "campaign"
    if "law" in raw:
        return "law"
    if "vehicle" in raw:
        return "vehicle"
    return "scenario"


def test_there_are_configs_for_the_paper():
    names = {p.stem for p in ALL_CONFIGS}
    assert {"vehicle", "l1", "mrac", "paper-load", "paper-hover-thrust-loss",
            "paper-pulse-thrust-loss"} <= names


@pytest.mark.parametrize("path", ALL_CONFIGS, ids=lambda p: p.name)
def test_every_config_file_loads(path):
    kind = _kind(path)
    if kind == "campaign":
        from mavaug.campaign.spec import load_spec
        assert load_spec(path).campaign.episodes >= 1
    elif kind == "law":
        lf = load_law(path)
        assert isinstance(lf, LawFile)
        assert lf.law.kind in ("l1", "mrac")
        law = lf.law
        assert getattr(law, "l_gain_1_s", getattr(law, "l_gain_x_act", -1.0)) < 0.0
    elif kind == "vehicle":
        v = load_vehicle(path)
        assert isinstance(v, VehicleConfig)
        assert v.substeps * v.control_rate_hz == pytest.approx(v.physics_rate_hz)
    else:
        sc = load_scenario(path)
        assert isinstance(sc, Scenario)
        assert sc.config.name == path.stem
        for kind_ in ("l1", "mrac", "off"):
            assert isinstance(law_for(kind_, sc), LawFile)


def test_scenarios_load_by_name():
    sc = load_scenario("paper-load")
    assert sc.config.disturbance_t_s == 7.0
    assert sc.config.events[0].arm == 3 and sc.config.events[0].mass_kg == 0.5
    hover = load_scenario("paper-hover-thrust-loss")
    assert hover.vehicle.com_offset_m == -0.03                 # vehicle_overrides applied
    assert hover.vehicle.motors.lag_s == 0.025


# --------------------------------------------------------------------------------------------
# bad files: ConfigError names file, key, value and what is allowed


GOOD_LAW = (CONFIG_DIR / "l1.toml").read_text()
GOOD_VEHICLE = (CONFIG_DIR / "vehicle.toml").read_text()


def _set(text, key, value, table=None):
    """``text`` with the first line ``key = ...`` (inside ``[table]`` when given) replaced by
    ``key = value``."""
    lines = text.splitlines()
    current = None
    for i, line in enumerate(lines):
        head = re.match(r"^\s*\[+([^\]]+)\]+", line)
        if head:
            current = head.group(1).strip()
            continue
        if (table is None or current == table) and re.match(rf"^{re.escape(key)}\s*=", line):
            lines[i] = f"{key} = {value}"
            return "\n".join(lines) + "\n"
    raise AssertionError(f"no line '{key} = ...' in [{table}] to replace")


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def _error(fn, path) -> ConfigError:
    with pytest.raises(ConfigError) as ei:
        fn(path)
    exc = ei.value
    assert isinstance(exc, ValueError)
    assert str(path) in exc.file
    msg = str(exc)
    assert str(path) in msg and exc.key in msg and exc.allowed in msg
    assert "\n" not in msg
    return exc


def test_unknown_key_is_named_with_the_allowed_keys(tmp_path):
    p = _write(tmp_path, "law.toml", GOOD_LAW.replace("[law]\n", "[law]\nk_filtr_1_s = 3.0\n"))
    exc = _error(load_law, p)
    assert exc.key == "law.k_filtr_1_s"
    assert exc.value == 3.0
    assert "unknown key" in exc.allowed and "k_filter_x_act" in exc.allowed


def test_unknown_table_is_rejected(tmp_path):
    p = _write(tmp_path, "vehicle.toml", GOOD_VEHICLE + "\n[vehicel_extra]\nx = 1\n")
    exc = _error(load_vehicle, p)
    assert exc.key == "vehicel_extra"


def test_wrong_type_is_named(tmp_path):
    p = _write(tmp_path, "law.toml",
               _set(GOOD_LAW, "k_filter_x_act", '"fast"'))
    exc = _error(load_law, p)
    assert exc.key == "law.k_filter_x_act"
    assert exc.value == "fast"
    assert "number" in exc.allowed


def test_bool_is_not_a_number(tmp_path):
    p = _write(tmp_path, "law.toml", _set(GOOD_LAW, "eps", "true"))
    exc = _error(load_law, p)
    assert exc.key == "law.eps" and exc.value is True


def test_value_out_of_range_names_the_range(tmp_path):
    p = _write(tmp_path, "law.toml", _set(GOOD_LAW, "l_gain_1_s", "5.0"))
    exc = _error(load_law, p)
    assert exc.key == "law.l_gain_1_s"
    assert exc.value == 5.0
    assert "[-10000.0, 0.0)" in exc.allowed


def test_bound_with_lower_end_above_upper_end(tmp_path):
    p = _write(tmp_path, "law.toml", _set(GOOD_LAW, "sigma_frac", "[3.0, -3.0]", "law.bounds"))
    exc = _error(load_law, p)
    assert exc.key == "law.bounds.sigma_frac"
    assert exc.value == [3.0, -3.0]
    assert "lower bound must be below upper bound" in exc.allowed


def test_lambda_bound_must_stay_positive(tmp_path):
    p = _write(tmp_path, "law.toml", _set(GOOD_LAW, "lam", "[-0.5, 2.0]", "law.bounds"))
    exc = _error(load_law, p)
    assert exc.key == "law.bounds.lam"


def test_negative_inertia_is_named(tmp_path):
    p = _write(tmp_path, "vehicle.toml", _set(GOOD_VEHICLE, "inertia_kg_m2", "[0.1, -0.1, 0.18]"))
    exc = _error(load_vehicle, p)
    assert exc.key == "vehicle.inertia_kg_m2[1]"
    assert exc.value == -0.1
    assert "(0.0, inf)" in exc.allowed


@pytest.mark.parametrize("physics", ["1200.0", "750.0", "250.0"])
def test_physics_rate_not_a_multiple_of_control_rate(tmp_path, physics):
    p = _write(tmp_path, "vehicle.toml", _set(GOOD_VEHICLE, "physics_rate_hz", physics))
    exc = _error(load_vehicle, p)
    assert exc.key == "vehicle.physics_rate_hz"
    assert exc.value == float(physics)
    assert "integer multiple of control_rate_hz = 500.0" in exc.allowed


def test_wrong_list_length(tmp_path):
    p = _write(tmp_path, "vehicle.toml", _set(GOOD_VEHICLE, "torque_limit_nm", "[2.0, 2.0]"))
    exc = _error(load_vehicle, p)
    assert exc.key == "vehicle.torque_limit_nm"
    assert "3" in exc.allowed


def test_missing_file(tmp_path):
    p = tmp_path / "nope.toml"
    exc = _error(load_scenario, p)
    assert exc.key == "<file>"
    assert "no such file" in exc.allowed or "not found" in exc.allowed


def test_invalid_toml(tmp_path):
    p = _write(tmp_path, "broken.toml", "[scenario\nname = 'x'\n")
    exc = _error(load_scenario, p)
    assert "not valid TOML" in exc.allowed


def test_bad_event_in_scenario_is_named(tmp_path):
    text = _set((CONFIG_DIR / "paper-load.toml").read_text(), "arm", "9")
    p = _write(tmp_path, "scen.toml", text)
    exc = _error(load_scenario, p)
    assert exc.key == "events[0].arm"
    assert exc.value == 9


def test_bad_vehicle_override_names_the_scenario(tmp_path):
    text = _set((CONFIG_DIR / "paper-hover-thrust-loss.toml").read_text(),
                "com_offset_m", "-3.0")
    p = _write(tmp_path, "scen.toml", text)
    with pytest.raises(ConfigError) as ei:
        load_scenario(p)
    assert ei.value.key == "vehicle.com_offset_m"
    assert str(p) in ei.value.file


def test_vehicle_file_resolves_beside_the_scenario_not_the_working_directory(tmp_path,
                                                                            monkeypatch):
    """ScenarioConfig.vehicle is 'relative to the scenario file': a vehicle.toml that happens
    to sit in the current working directory must not win over the one beside the scenario."""
    here = tmp_path / "scen"
    here.mkdir()
    _write(here, "vehicle.toml", _set(GOOD_VEHICLE, "mass_kg", "2.5"))
    scen = _write(here, "s.toml", (CONFIG_DIR / "paper-load.toml").read_text())
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    _write(elsewhere, "vehicle.toml", _set(GOOD_VEHICLE, "mass_kg", "9.0"))
    monkeypatch.chdir(elsewhere)
    assert load_scenario(scen).vehicle.mass_kg == 2.5


# --------------------------------------------------------------------------------------------
# the CLI: one clear line, exit status 2, no traceback


def _bad_scenario(tmp_path):
    return _write(tmp_path, "BAD.toml", _set((CONFIG_DIR / "paper-load.toml").read_text(),
                                            "duration_s", "-20.0"))


def test_cli_simulate_bad_file_prints_one_line_and_exits_2(tmp_path):
    bad = _bad_scenario(tmp_path)
    res = CliRunner().invoke(main, ["simulate", str(bad)])
    assert res.exit_code == 2
    assert res.exception is None or isinstance(res.exception, SystemExit)
    out = res.output.strip()
    assert "Traceback" not in out
    lines = out.splitlines()
    assert len(lines) == 1
    assert str(bad) in lines[0] and "duration_s" in lines[0] and "-20.0" in lines[0]


@pytest.mark.parametrize("case", ["missing", "invalid"])
def test_cli_simulate_missing_or_invalid_file(tmp_path, case):
    p = tmp_path / "x.toml"
    if case == "invalid":
        p.write_text("[[[")
    res = CliRunner().invoke(main, ["simulate", str(p)])
    assert res.exit_code == 2
    assert "Traceback" not in res.output
    assert len(res.output.strip().splitlines()) == 1
    assert str(p) in res.output


def test_cli_console_script_bad_file_exits_2_without_traceback(tmp_path):
    bad = _bad_scenario(tmp_path)
    exe = Path(sys.executable).with_name("mavaug")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "mavaug.cli"]
    res = subprocess.run(cmd + ["simulate", str(bad)], capture_output=True, text=True,
                         timeout=60, cwd=ROOT)
    assert res.returncode == 2
    assert "Traceback" not in res.stderr + res.stdout
    assert len(res.stderr.strip().splitlines()) == 1
    assert "duration_s" in res.stderr


# --------------------------------------------------------------------------------------------
# the caps: size, nesting, events, the value shown, the law's ranges


def test_a_file_over_the_size_cap_is_refused_with_its_size(tmp_path):
    from mavaug.config.loader import MAX_FILE_BYTES
    p = _write(tmp_path, "huge.toml", "[scenario]\nname = '" + "x" * MAX_FILE_BYTES + "'\n")
    exc = _error(load_scenario, p)
    assert exc.key == "<file>"
    assert f"{p.stat().st_size} bytes" in str(exc) and str(MAX_FILE_BYTES) in exc.allowed


def test_a_file_at_the_size_cap_still_loads(tmp_path):
    from mavaug.config.loader import MAX_FILE_BYTES
    text = (CONFIG_DIR / "paper-load.toml").read_text()
    p = _write(tmp_path, "padded.toml", text + "#" * (MAX_FILE_BYTES - len(text) - 1) + "\n")
    assert p.stat().st_size == MAX_FILE_BYTES
    assert load_scenario(p).config.name == "paper-load"


@pytest.mark.parametrize("text, key", [
    ("[" + ".".join(["a"] * 600) + "]\nx = 1\n", "a." * 16 + "a"),      # headers: parsed
    ("a = " + "{b = " * 600 + "1" + "}" * 600 + "\n", "a"),             # inline: the parser's
    ("a = " + "[" * 600 + "1" + "]" * 600 + "\n", "a"),                 # own recursion
    ("a = " + "[" * 17 + "1" + "]" * 17 + "\n", "a" + "[0]" * 16),
], ids=["headers", "inline-tables", "arrays", "17-arrays"])
def test_nesting_deeper_than_the_cap_is_refused_with_the_key_path(tmp_path, text, key):
    from mavaug.config.loader import MAX_DEPTH
    p = _write(tmp_path, "deep.toml", text)
    for load in (load_scenario, load_law, load_vehicle):
        exc = _error(load, p)
        assert exc.key == key
        assert f"nested deeper than {MAX_DEPTH} levels" in exc.allowed
        assert len(str(exc)) < 600


def test_nesting_at_the_cap_is_not_refused_for_depth(tmp_path):
    p = _write(tmp_path, "deep.toml", "a = " + "[" * 16 + "1" + "]" * 16 + "\n")
    exc = _error(load_scenario, p)
    assert exc.key == "a" and "unknown table" in exc.allowed


def test_more_events_than_the_cap_are_refused_with_the_cap(tmp_path):
    from mavaug.config.scenario import MAX_EVENTS
    head = "[scenario]\nduration_s = 20.0\n"
    p = _write(tmp_path, "many.toml", head + "events = [" + ", ".join(["{}"] * (MAX_EVENTS + 1))
               + "]\n")
    exc = _error(load_scenario, p)
    assert exc.key == "events" and exc.value == f"{MAX_EVENTS + 1} events"
    assert f"at most {MAX_EVENTS} events" in exc.allowed
    ok = _write(tmp_path, "cap.toml", head + "events = [" + ", ".join(["{}"] * MAX_EVENTS) + "]\n")
    assert len(load_scenario(ok).config.events) == MAX_EVENTS


def test_a_long_value_is_cut_in_the_message_with_its_length(tmp_path):
    from mavaug.config.loader import VALUE_CHARS
    p = _write(tmp_path, "long.toml", "[scenario]\nkind = '" + "x" * 500_000 + "'\n")
    exc = _error(load_scenario, p)
    assert exc.value == "x" * 500_000                        # kept in full on the exception
    msg = str(exc)
    assert "x" * VALUE_CHARS in msg and "x" * (VALUE_CHARS + 1) not in msg
    assert "... (500000 characters)" in msg and len(msg) < 400


def test_control_characters_in_a_value_or_key_are_escaped_in_the_message(tmp_path):
    p = _write(tmp_path, "esc.toml", '[scenario]\n"k\\u001b[2J" = "v\\u001b]0;x\\u0007"\n')
    with pytest.raises(ConfigError) as ei:
        load_scenario(p)
    assert ei.value.key == "k\x1b[2J"                       # kept as given on the exception
    msg = str(ei.value)
    assert "\x1b" not in msg and "\x07" not in msg
    assert "\\x1b[2J" in msg and "\\x07" in msg


@pytest.mark.parametrize("value", [[list(range(100_000))], {"a": {"b": {"c": {"d": 1}}}}])
def test_a_large_or_nested_value_is_shown_short(value):
    from mavaug.config.loader import shown
    text = shown(value)
    assert len(text) <= 100


def test_a_bandwidth_beyond_its_range_is_refused(tmp_path):
    from mavaug.laws.settings import BANDWIDTH_MAX_RAD_S
    p = _write(tmp_path, "law.toml", _set(GOOD_LAW, "sigma", "1e300", "law.adaptation_x_tick"))
    exc = _error(load_law, p)
    assert exc.key == "law.adaptation_x_tick.sigma" and exc.value == 1e300
    assert f"[0.0, {BANDWIDTH_MAX_RAD_S}]" in exc.allowed
    p = _write(tmp_path, "law.toml", _set(GOOD_LAW, "sigma", str(BANDWIDTH_MAX_RAD_S),
                                          "law.adaptation_x_tick"))
    assert load_law(p).law.adaptation_x_tick.sigma == BANDWIDTH_MAX_RAD_S


@pytest.mark.parametrize("key, value, table, new", [
    ("gamma", None, "law", "law.adaptation_x_tick"),
    ("k_filter_1_s", "20.0", "law", "k_filter_x_act"),
    ("sigma_nm", "[-3.0, 3.0]", "law.bounds", "sigma_frac"),
    ("u_a_limit_nm", "[1.5, 2.0, 0.3]", "augmenter", "u_a_limit_frac"),
])
def test_a_key_of_the_earlier_law_format_names_what_replaced_it(tmp_path, key, value, table,
                                                               new):
    """A law file written for absolute gains and bounds is refused with one line that names
    the old key and the key that replaced it, not a bare 'unknown key'."""
    if value is None:
        text = GOOD_LAW.replace("[law.adaptation_x_tick]", "[law.gamma]\nsigma = 2e5\n\n"
                                "[law.adaptation_x_tick]")
    else:
        text = GOOD_LAW.replace(f"[{table}]\n", f"[{table}]\n{key} = {value}\n", 1)
    exc = _error(load_law, _write(tmp_path, "law.toml", text))
    assert exc.key == f"{table}.{key}" and new in exc.allowed


@pytest.mark.parametrize("key, value, table", [
    ("k_filter_x_act", "1e300", "law"), ("l_gain_1_s", "-1e300", "law"), ("eps", "1e300", "law"),
    ("sigma_frac", "[-1e300, 1e300]", "law.bounds"), ("lam", "[0.1, 1e300]", "law.bounds"),
    ("explode_limit", "1e300", "augmenter"), ("u_a_limit_frac", "[1e300, 1.0, 1.0]", "augmenter"),
    ("stale_s", "1e300", "augmenter"), ("rate_limit_frac_per_s", "1e300", "augmenter"),
])
def test_law_numbers_outside_a_sane_range_are_refused(tmp_path, key, value, table):
    p = _write(tmp_path, "law.toml", _set(GOOD_LAW, key, value, table))
    exc = _error(load_law, p)
    assert exc.key.startswith(f"{table}.{key}") and "allowed: a number in" in exc.allowed


def test_the_bundled_law_files_sit_inside_the_ranges():
    """Every shipped adaptation bandwidth lies below the Nyquist frequency of the tick (omega dt
    < pi for L1's; omega tau_act < pi tau_act / dt for the MRAC's, with tau_act >= 1.5 dt ...),
    far inside the loader's range: omega dt < 1 for L1, omega tau_act < 1 for the MRAC."""
    for name, table in (("l1", "adaptation_x_tick"), ("l1-experiment", "adaptation_x_tick"),
                        ("mrac", "adaptation_x_act")):
        bw = dataclasses.asdict(getattr(load_law(name).law, table))
        assert bw and all(0.0 <= w < 1.0 for w in bw.values()), (name, bw)


@pytest.mark.parametrize("text, key", [("scenario = 5\n", "scenario"),
                                       ("[scenario]\nevents = 3\n", "events")])
def test_a_table_that_is_not_a_table_is_named(tmp_path, text, key):
    exc = _error(load_scenario, _write(tmp_path, "s.toml", text))
    assert exc.key == key


def test_a_vehicle_table_that_is_not_a_table_is_named(tmp_path):
    exc = _error(load_vehicle, _write(tmp_path, "v.toml", "vehicle = 5\n"))
    assert exc.key == "vehicle"


def test_a_file_that_is_not_utf8_is_named(tmp_path):
    p = tmp_path / "bin.toml"
    p.write_bytes(b"[scenario]\nname = '\xff\xfe'\n")
    exc = _error(load_scenario, p)
    assert "not valid TOML" in exc.allowed
