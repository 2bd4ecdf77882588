"""The companion's own parameters (mavaug/companion/params.py) through its pure session: a
PARAM_REQUEST_LIST to 1/191 is answered by the timer poll, a few PARAM_VALUE at a time, never in
a tick's answer; the values are the law file's; a PARAM_SET is refused (PARAM_VALUE unchanged,
a STATUSTEXT, a note); requests to the vehicle are not ours. docs/MAVLINK.md's table lists the
same rows."""

from __future__ import annotations

import re
import struct
from pathlib import Path

import pytest
from test_companion_session import GCS_ADDR, PLANT_ADDR, _decode_sent, _session, _tick

from mavaug.config import law_for
from mavaug.companion import params
from mavaug.laws.settings import nominal_model
from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.codec.params import TYPE_NAMES

pytestmark = pytest.mark.unit

DOC = Path(__file__).resolve().parents[2] / "docs" / "MAVLINK.md"
_GCS = codec.Encoder(*codec.GCS)
_ALLOW = codec.companion_allow_list(ground=[(255, None), (245, None)])


@pytest.fixture(scope="module")
def scenario():
    from mavaug.config import load_scenario
    return load_scenario("paper-load")


def _request(frame: bytes) -> bytes:
    return frame         # the session decodes what it receives


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _drain(ses, now_s: float, limit: int = 50) -> list:
    """Poll until the parameter answers are out: every decoded sample sent (with where to)."""
    got = []
    for k in range(limit):
        for o in ses.poll(now_s + k * 1e-4):
            got += [(ev, o.to) for ev in _decode_sent(o.frames)
                    if type(ev) in (codec.ParamValue, codec.StatusText)]
        if not ses.params.pending:
            return got
    raise AssertionError("parameter answers still pending")


def test_the_list_is_every_row_of_the_law_with_the_law_files_values(scenario):
    ses, veh = _session(scenario)
    ses.open(0.0)
    lf = ses.law_file
    assert ses.receive(_request(_GCS.param_request_list(codec.COMPANION)), GCS_ADDR, 0.1) != []
    assert ses.params.pending                    # queued: nothing encoded in receive
    out = ses.poll(0.1)
    first = [ev for o in out if o.to == GCS_ADDR for ev in _decode_sent(o.frames)
             if type(ev) is codec.ParamValue]
    assert len(first) == params.BURST                 # a few a turn
    assert ses.wait_s == 0.0                     # and the runner polls again at once
    got = [ev for ev, to in _drain(ses, 0.2) if to == GCS_ADDR]
    values = first + got
    rows = params.rows_for("l1")
    assert [v.param_id for v in values] == [r.name for r in rows]
    assert all(v.param_count == len(rows) and v.param_index == i for i, v in enumerate(values))
    assert all((v.sysid, v.compid) == codec.COMPANION for v in values)
    by = {v.param_id: v.value for v in values}
    law, aug = lf.law, lf.augmenter
    tau_s = nominal_model(law, veh).actuator_time_s
    want = {"MAVAUG_LAW": 1.0, "MAVAUG_UA_LIM_R": aug.u_a_limit_frac[0],
            "MAVAUG_UA_LIM_P": aug.u_a_limit_frac[1], "MAVAUG_RAMP_S": aug.ramp_s,
            "MAVAUG_STALE_S": aug.stale_s, "MAVAUG_L1_K": law.k_filter_x_act / tau_s,
            "MAVAUG_L1_K_XACT": law.k_filter_x_act, "MAVAUG_L1_L": law.l_gain_1_s,
            "MAVAUG_L1_W_SIG": law.adaptation_x_tick.sigma,
            "MAVAUG_L1_LAM_LO": law.bounds.lam[0], "MAVAUG_L1_SIG_HI": law.bounds.sigma_frac[1]}
    for name, v in want.items():
        assert by[name] == _f32(v), name
    assert 15.0 < by["MAVAUG_L1_K"] < 40.0       # K in 1/s on the test-bed (20.6)
    types = {v.param_id: v.param_type for v in values}
    assert types["MAVAUG_LAW"] == mavlink2.MAV_PARAM_TYPE_INT32
    assert types["MAVAUG_L1_K"] == mavlink2.MAV_PARAM_TYPE_REAL32


def test_a_tick_is_answered_alone_while_parameters_are_queued(scenario):
    ses, _ = _session(scenario)
    ses.open(0.0)
    ses.receive(_request(_GCS.param_request_list(codec.COMPANION)), PLANT_ADDR, 0.1)
    out = ses.receive(_tick(2000), PLANT_ADDR, 0.1)
    assert [o.answer for o in out] == [True] and len(out[0].frames) == 1
    got = _drain(ses, 0.1)
    assert len(got) == len(params.rows_for("l1")) and all(to == PLANT_ADDR for _, to in got)


def test_read_by_name_and_index_and_an_unknown_name(scenario):
    ses, _ = _session(scenario)
    ses.open(0.0)
    for frame in (_GCS.param_request_read(codec.COMPANION, "MAVAUG_L1_L"),
                  _GCS.param_request_read(codec.COMPANION, "", 10),
                  _GCS.param_request_read(codec.COMPANION, "NOPE")):
        ses.receive(_request(frame), GCS_ADDR, 0.1)
    (a, _), (b, _), (c, _) = _drain(ses, 0.1)
    assert (a.param_id, a.value) == ("MAVAUG_L1_L", -50.0)
    assert b.param_index == 10 and b.param_id == params.rows_for("l1")[10].name
    assert type(c) is codec.StatusText and "NOPE" in c.text and "unknown" in c.text


def test_a_param_set_is_refused_with_the_unchanged_value_a_text_and_a_note(scenario):
    ses, _ = _session(scenario)
    ses.open(0.0)
    ses.receive(_request(_GCS.param_set(codec.COMPANION, "MAVAUG_L1_K_XACT", 2.0)), GCS_ADDR,
                   0.1)
    (text, _), (value, _) = _drain(ses, 0.1)
    assert type(text) is codec.StatusText and text.text == "MAVAUG_L1_K_XACT=2 rejected: read-only"
    shipped = law_for("l1").law.k_filter_x_act
    assert value.param_id == "MAVAUG_L1_K_XACT" and value.value == _f32(shipped)
    assert ses.law_file.law.k_filter_x_act == shipped and ses.params.refused == 1
    assert any("PARAM_SET MAVAUG_L1_K_XACT = 2 refused" in n and "read-only" in n
               for n in ses.notes)
    ses.receive(_request(_GCS.param_set(codec.COMPANION, "NOPE", 1.0)), GCS_ADDR, 0.2)
    ((text, _),) = _drain(ses, 0.2)
    assert text.text == "NOPE rejected: unknown parameter"


def test_requests_to_the_vehicle_are_not_answered_by_the_companion(scenario):
    ses, _ = _session(scenario)
    ses.open(0.0)
    for target in (codec.PLANT, (2, 191)):
        ses.receive(_request(_GCS.param_request_list(target)), GCS_ADDR, 0.1)
        ses.receive(_request(_GCS.param_set(target, "MAVAUG_RAMP_S", 1.0)), GCS_ADDR, 0.1)
    assert not ses.params.pending and ses.params.refused == 0
    ses.receive(_request(_GCS.param_request_list((1, 0))), GCS_ADDR, 0.1)   # all components
    assert ses.params.pending


def test_names_fit_mavlink_and_each_law_has_its_rows():
    assert all(len(r.name) <= 16 for r in params.COMPANION_PARAMS)
    assert len({r.name for r in params.COMPANION_PARAMS}) == len(params.COMPANION_PARAMS)
    assert [r.name for r in params.rows_for("off")] == [r.name for r in params.COMMON]
    assert "MAVAUG_MR_L_XACT" in [r.name for r in params.rows_for("mrac")]


def _doc_rows() -> list[dict]:
    text = DOC.read_text()
    section = text[text.index("## Companion parameters\n"):]
    section = section[:section.index("\n## ", 1)]
    lines = [ln.strip() for ln in section.splitlines() if ln.strip().startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert re.fullmatch(r"\|(-+\|)+", lines[1].replace(" ", ""))
    return [dict(zip(header, (c.strip() for c in ln.strip("|").split("|")))) for ln in lines[2:]]


def test_the_doc_table_lists_exactly_the_code_table_in_order():
    rows = _doc_rows()
    assert [r["name"] for r in rows] == [r.name for r in params.COMPANION_PARAMS]
    for d, r in zip(rows, params.COMPANION_PARAMS):
        assert d["type"] == TYPE_NAMES[r.mav_type], r.name
        assert d["access"] == "read-only", r.name
        assert d["unit"] == r.unit, r.name
        assert d["law file"] == f"`{r.key}`", r.name
        assert d["meaning"] == r.meaning, r.name


def test_a_flood_of_list_requests_is_bounded(scenario):
    ses, _ = _session(scenario)
    ses.open(0.0)
    n = len(params.rows_for("l1"))
    for _ in range(50):
        ses.receive(_request(_GCS.param_request_list(codec.COMPANION)), GCS_ADDR, 0.1)
    assert ses.params.overflow == 50 - params.MAX_QUEUED // n
    got = _drain(ses, 0.1, limit=200)
    assert len(got) == (params.MAX_QUEUED // n) * n          # whole lists only, the rest dropped
