"""The vehicle's parameter table is declared once (mavaug/mavlink/codec/params.py); the copies
agree.

docs/MAVLINK.md's table lists exactly the table's rows; the SITL serves exactly the table; the
command line refuses the same ranges; the torque normalisation round-trips.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from mavaug.mavlink import codec
from mavaug.mavlink.codec import params

pytestmark = pytest.mark.unit

DOC = Path(__file__).resolve().parents[2] / "docs" / "MAVLINK.md"


def _doc_rows() -> list[dict]:
    text = DOC.read_text()
    section = text[text.index("## SITL parameters\n"):]
    section = section[:section.index("\n## ", 1)]
    lines = [ln.strip() for ln in section.splitlines() if ln.strip().startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert re.fullmatch(r"\|(-+\|)+", lines[1].replace(" ", ""))
    return [dict(zip(header, (c.strip() for c in ln.strip("|").split("|")))) for ln in lines[2:]]


def _vehicle():
    from mavaug.config import load_scenario
    from sitl_plant.sim import Plant
    return Plant(load_scenario("paper-load").vehicle)


def test_the_doc_table_lists_exactly_the_code_table_in_order():
    rows = _doc_rows()
    assert [r["name"] for r in rows] == [d.name for d in params.PARAM_TABLE]
    for r, d in zip(rows, params.PARAM_TABLE):
        assert r["type"] == params.TYPE_NAMES[d.mav_type], d.name
        assert r["range"] == str(d.range_for(params.N_MOTORS)), d.name
        assert r["access"] == ("read-only" if d.read_only else "read-write"), d.name
        assert r["unit"] == d.unit, d.name
        assert r["meaning"] == d.meaning, d.name


def test_the_table_expands_to_seventeen_parameters_on_a_quad():
    names = [s.name for s in params.vehicle_params(4)]
    assert len(names) == 17 == len(set(names))
    assert names[:8] == [f"MAVAUG_D{i}" for i in range(1, 5)] + [f"MAVAUG_LOAD{i}"
                                                                 for i in range(1, 5)]
    assert params.find("SIM_ENGINE_FAIL", 4).range == params.Range(0.0, 15.0)
    assert params.find("SIM_ENGINE_FAIL", 6).range == params.Range(0.0, 63.0)
    assert params.find("MAVAUG_D5", 4) is None and params.find("MAVAUG_D5", 6).motor == 5
    assert params.find("MAVAUG_D0") is None and params.find("NOPE") is None


def test_the_torque_limit_names_of_the_codec_are_the_read_only_torque_rows():
    rows = [d for d in params.PARAM_TABLE if d.unit == "N m"]
    assert tuple(d.name for d in rows) == codec.TORQUE_LIMIT_PARAMS
    assert all(d.read_only and d.mav_type == params.REAL32 for d in rows)


def test_the_endpoint_serves_exactly_the_table():
    from sitl_plant.endpoint import PlantEndpoint
    plant = _vehicle()
    ep = PlantEndpoint(plant, [], log=lambda s: None)
    served = ep.params
    specs = params.vehicle_params(plant.n_motors)
    assert [q.spec for q in served] == list(specs)
    for q in served:
        assert (q.set is None) == q.spec.read_only
        v = ep.param(q.spec.name)
        assert math.isfinite(v) and v in q.spec.range, q.spec.name


def test_the_endpoint_enforces_the_tables_ranges_and_access():
    from sitl_plant.endpoint import PlantEndpoint
    ep = PlantEndpoint(_vehicle(), [], log=lambda s: None)
    for s in params.vehicle_params(4):
        r = s.range
        if s.read_only:
            held = ep.param(s.name)
            assert ep.set_param(s.name, held).endswith("read-only")
            continue
        for v in (r.lo, r.hi):
            assert ep.set_param(s.name, v) is None, (s.name, v)
            assert ep.param(s.name) == v
        for v in (r.lo - 1.0, r.hi + 1.0):
            assert ep.set_param(s.name, v).endswith(f"allowed {r}"), (s.name, v)
            assert ep.param(s.name) == r.hi
        assert ep.set_param(s.name, math.nan).endswith("not finite")
    assert ep.set_param("SIM_ENGINE_FAIL", 3.5).endswith("must be an integer")
    assert ep.set_param("NOPE", 1.0) == "NOPE rejected: unknown parameter"


def test_plausibility_is_the_tables_range_and_type():
    assert params.is_plausible("TRQ_LIM_P", 1000.0) and params.is_plausible("TRQ_LIM_P", 1e-6)
    assert not params.is_plausible("TRQ_LIM_P", 0.0) and not params.is_plausible("TRQ_LIM_P",
                                                                                 1000.5)
    assert params.is_plausible("SIM_LOCKSTEP", 0.0) and params.is_plausible("SIM_LOCKSTEP", 1.0)
    assert not params.is_plausible("SIM_LOCKSTEP", 0.5) and not params.is_plausible("SIM_LOCKSTEP",
                                                                                    2.0)
    assert params.is_plausible("SIM_RATE_HZ", 500.0) and not params.is_plausible("SIM_RATE_HZ", 0.5)
    assert not params.is_plausible("SIM_RATE_HZ", math.nan)
    assert params.is_plausible("SOMETHING_ELSE", -1e9)  # not the table's: not judged
    assert params.plausible_range("TRQ_LIM_R") == params.Range(0.0, 1000.0, lo_open=True)
    assert params.plausible_range("SOMETHING_ELSE") is None


def test_settable_ranges_are_the_tables_and_read_only_ones_have_none():
    assert (params.settable_range("MAVAUG_D{i}") == params.settable_range("MAVAUG_D3")
            == params.Range(-100, 100))
    assert params.settable_range("MAVAUG_LOAD2") == params.Range(0.0, 10.0)
    with pytest.raises(ValueError):
        params.settable_range("TRQ_LIM_R")
    with pytest.raises(KeyError):
        params.settable_range("NOPE")


def test_the_command_line_refuses_the_tables_ranges():
    import click

    from mavaug.cli import main
    inject = main.commands["inject"]
    for cmd, opt, param in (("thrust-loss", "d_pct", "MAVAUG_D{i}"),
                            ("load", "mass_kg", "MAVAUG_LOAD{i}")):
        t = next(p for p in inject.commands[cmd].params if p.name == opt).type
        assert isinstance(t, click.FloatRange)
        r = params.settable_range(param)
        assert (t.min, t.max, t.min_open, t.max_open) == (r.lo, r.hi, r.lo_open, False), cmd


def test_range_notation_and_membership():
    assert str(params.Range(0.0, 1000.0, lo_open=True)) == "(0, 1000]"
    assert str(params.Range(0.001, 10.0)) == "[0.001, 10]"
    assert 0.0 not in params.Range(0.0, 1.0, lo_open=True) and 0.0 in params.Range(0.0, 1.0)
    assert math.nan not in params.Range(-math.inf, math.inf)


def test_torque_normalisation_round_trips_and_clips():
    lim = (1.5, 2.0, 0.5)
    u = (0.75, -1.0, 0.1)
    n = params.normalise_torque(u, lim)
    assert n == (0.5, -0.5, 0.2)
    assert params.denormalise_torque(n, lim) == pytest.approx(u)
    assert params.normalise_torque((3.0, -9.0, 0.5), lim) == (1.0, -1.0, 1.0)
