"""One column scheme for every CSV (docs/LOGS.md, mavaug/columns.py): each writer's real header
against the tables of docs/LOGS.md, parsed here so the page cannot drift; the scheme's unit
suffixes against the units the page states; the old headers read through the one map."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest

from mavaug import columns as COL
from mavaug.companion.ticklog import TickLog, csv_columns
from mavaug.config import law_for, load_vehicle
from mavaug.engine import RunResult
from mavaug.flightlogs import read_flight_log
from mavaug.laws import registry
from mavaug.laws.excitation import ExcitationLaw
from mavaug.mavlink.logs.tlog import CsvWriter
from mavaug.report import write_csv
from sitl_plant.endpoint import PlantEndpoint
from sitl_plant.session import TICK_COLUMNS

pytestmark = pytest.mark.unit

DOC = Path(__file__).resolve().parents[2] / "docs" / "LOGS.md"
LIM = (2.0, 2.0, 0.3)
#: the companion's header before the scheme (the old csv_columns, with L1's sigma and lam)
OLD_COMPANION = ["time_usec", "t_s", "latency_us", "omega_x", "omega_y", "omega_z", "u_b_x_nm",
                 "u_b_y_nm", "u_b_z_nm", "u_a_x_nm", "u_a_y_nm", "u_a_z_nm", "roll_rad",
                 "pitch_rad", "yaw_rad", "engaged", "gain", "stale", "fault", "stale_events",
                 "sigma_x", "sigma_y", "sigma_z", "lam_x", "lam_y", "lam_z"]
#: the vehicle's header before the scheme (the old TICK_COLUMNS)
OLD_VEHICLE = ["tick", "t_s", "roll_rad", "pitch_rad", "yaw_rad", "ref_roll_rad", "ref_pitch_rad",
               "ref_yaw_rad", "p_rad_s", "q_rad_s", "r_rad_s", "u_b_roll_nm", "u_b_pitch_nm",
               "u_b_yaw_nm", "u_a_roll_nm", "u_a_pitch_nm", "u_a_yaw_nm", "u_cmd_roll_nm",
               "u_cmd_pitch_nm", "u_cmd_yaw_nm", "u_a_valid", "u_a_echo_s"]


def _sections() -> dict:
    """docs/LOGS.md's tables: section title -> rows, each a list of the cells."""
    out, title = {}, None
    for line in DOC.read_text().splitlines():
        if line.startswith("## "):
            title = line[3:].strip()
        elif title and line.startswith("|") and not line.startswith("|---"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if cells[0] not in ("column", "law", "old name"):
                out.setdefault(title, []).append(cells)
    return out


def _expand(cell: str) -> list[str]:
    """A documented column (in backticks) as the names it stands for: ``<axis>`` roll, pitch,
    yaw; ``<i>`` motor 1..4 (the quad)."""
    name = re.fullmatch(r"`([^`]+)`", cell).group(1)
    if "<axis>" in name:
        return [name.replace("<axis>", a) for a in COL.AXES]
    if "<i>" in name:
        return [name.replace("<i>", str(i)) for i in range(1, 5)]
    return [name]


DOCS = _sections()


def _table(title: str, skip=()) -> list[str]:
    return [n for cells in DOCS[title] if cells[0] not in skip for n in _expand(cells[0])]


def _estimates(law: str) -> list[str]:
    return [n for cells in DOCS["The laws' estimates"] if cells[0] == law
            for n in _expand(cells[1])]


def _header(path) -> list[str]:
    with open(path, newline="") as fh:
        return next(csv.reader(fh))


def test_the_vehicle_header_is_the_documented_one():
    doc = _table("The vehicle's CSV")
    assert list(TICK_COLUMNS) == doc and list(PlantEndpoint.CSV_COLUMNS) == doc


def _laws():
    """Every registered law and sysid's excitation law, built on the default vehicle."""
    v = load_vehicle("vehicle")
    laws = {n: registry.make_law(law_for(n).law, v) for n in registry.names()}
    laws["sysid"] = ExcitationLaw.from_config(None, v)
    return laws


def test_the_companion_header_of_every_law_is_the_documented_one(tmp_path):
    """csv_columns through a real CsvWriter, for every law: the fixed columns, the law's
    estimates in its order, the ESC columns with a listener (a quad)."""
    esc = ("`d_hat_<i>_pct`", "`faulty_motor`")
    fixed = _table("The companion's CSV", skip=esc)
    laws = _laws()
    assert {"l1", "mrac", "off", "sysid"} <= set(laws)
    for name, law in laws.items():
        path = tmp_path / f"{name}.csv"
        w = CsvWriter(path, csv_columns(law.estimates(), None))
        w.close()
        assert _header(path) == fixed + _estimates(name), name
    with_esc = csv_columns(laws["l1"].estimates(), 4)
    assert with_esc == fixed + _estimates("l1") + _table("The companion's CSV")[len(fixed):]


def test_the_simulate_log_header_is_the_documented_one(tmp_path):
    """write_csv on a two-tick run of L1's estimates: the fixed columns, then the estimates in
    alphabetical order."""
    n, z = 2, np.zeros((2, 3))
    est = {k: z for k in _laws()["l1"].estimates()}
    res = RunResult("s", "l1", 0.002, 1, np.arange(n) * 0.002, z, z, z, z, z, z, est)
    write_csv(tmp_path / "sim.csv", res)
    doc_est = {}
    for cells in DOCS["The laws' estimates"]:
        names = _expand(cells[1])
        doc_est[COL.estimate_unit(names[0].replace("_roll", "", 1))[0]] = names
    want = _table("The simulation's CSV") + [c for k in sorted(est) for c in doc_est[k]]
    assert _header(tmp_path / "sim.csv") == want


def test_every_documented_name_carries_the_unit_the_page_states():
    """``<quantity>_<axis>_<unit>``: the unit suffix of each name (per axis, after the axis)
    is the unit the page gives it; a unitless name ends in no unit. time_usec is MAVLink's."""
    by_text = {text: suffix for suffix, text in COL.UNITS.items()}
    rows = [(c[0], c[1]) for t in ("The vehicle's CSV", "The companion's CSV",
                                   "The simulation's CSV") for c in DOCS[t]]
    rows += [(c[1], c[2]) for c in DOCS["The laws' estimates"]]
    assert len(rows) > 40
    for cell, unit in rows:
        if cell == "`time_usec`":
            continue
        assert unit in by_text, (cell, unit)
        suffix = by_text[unit]
        for name in _expand(cell):
            assert re.fullmatch(r"[a-z0-9_]+", name), name
            assert name.count("_roll") + name.count("_pitch") + name.count("_yaw") <= 1
            tail = name.rsplit("_roll", 1)[-1].rsplit("_pitch", 1)[-1].rsplit("_yaw", 1)[-1]
            if "<axis>" in cell and not cell.startswith("`<axis>") \
                    and not cell.startswith("`ref_"):
                assert tail == (f"_{suffix}" if suffix else ""), (name, unit)
            elif suffix:
                assert name.endswith(f"_{suffix}"), (name, unit)


def test_the_same_quantity_has_the_same_name_in_every_csv():
    """Body rate, attitude and torques: one name in the vehicle's, the companion's and the
    simulation's header."""
    vehicle, sim = set(TICK_COLUMNS), set(COL.simulate_columns([]))
    companion = set(csv_columns([], None))
    for names in (COL.OMEGA, COL.EULER, COL.U_B, COL.U_A):
        assert set(names) <= vehicle & companion & sim, names
    assert set(COL.U_CMD) <= vehicle & sim and set(COL.REF_EULER) <= vehicle & sim


def test_old_headers_map_to_the_scheme_in_one_place():
    assert COL.upgrade_header(OLD_COMPANION) == csv_columns(["sigma", "lam"], None)
    assert COL.upgrade_header(OLD_VEHICLE) == list(TICK_COLUMNS)
    assert COL.upgrade_header(["u_roll_nm", "exc_nm_y", "omega_seen_z"]) == [
        "u_cmd_roll_nm", "exc_pitch_nm", "omega_seen_yaw"]
    assert COL.upgrade_header(list(TICK_COLUMNS)) == list(TICK_COLUMNS)   # new names kept


def _companion_rows(n=50):
    rng = np.random.default_rng(1)
    rows = []
    for k in range(n):
        om, ub, ua = (tuple(map(float, rng.uniform(-1, 1, 3))) for _ in range(3))
        rows.append(TickLog(1_000_000 + 2000 * k, om, ub, ua, (0.0, 0.0, 0.0), True, 1.0, False,
                            False, 0, {"sigma": [0.1, 0.2, 0.3], "lam": [1.0, 1.0, 1.0]},
                            None).csv_row(40.0))
    return rows


@pytest.mark.parametrize("kind", ["companion", "vehicle"])
def test_identify_reads_the_old_and_the_new_header_alike(tmp_path, kind):
    """The same rows under the old header and the new one give the same flight log."""
    if kind == "companion":
        rows, old, new = _companion_rows(), OLD_COMPANION, csv_columns(["sigma", "lam"], None)
    else:
        rng = np.random.default_rng(2)
        rows = [[k, 0.002 * k, *map(float, rng.uniform(-1, 1, 18)), 1, 0.002 * k]
                for k in range(50)]
        old, new = OLD_VEHICLE, list(TICK_COLUMNS)
    logs = []
    for tag, header in (("old", old), ("new", new)):
        path = tmp_path / f"{tag}.csv"
        w = CsvWriter(path, header)
        for r in rows:
            w.row(r)
        w.close()
        logs.append(read_flight_log(path, LIM))
    a, b = logs
    assert a.kind == b.kind == f"mavaug-{'plant' if kind == 'vehicle' else kind}-csv"
    assert len(a.t_s) == 50
    for field in ("t_s", "u_norm", "omega_rad_s", "u_ref_norm"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert np.ptp(a.omega_rad_s[:, 1]) > 0.5     # the rows moved: a real comparison
