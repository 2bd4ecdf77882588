"""A campaign on a real two-worker LocalCluster: the same table as the batches run in this
process one by one, its cost and overhead figures, and the report's replay of a worst episode
through ``mavaug simulate``."""

from __future__ import annotations

import json
import math

import pytest
from click.testing import CliRunner
from support.campaign import comparable, rows_comparable, write_spec

from mavaug import engine
from mavaug.campaign import store
from mavaug.campaign.episodes import context
from mavaug.campaign.report import report
from mavaug.campaign.rows import batch_rows
from mavaug.campaign.runner import run_campaign
from mavaug.campaign.spec import load_spec
from mavaug.cli import main
from mavaug.config import law_for, load_scenario
from mavaug.montecarlo import check_run

pytestmark = pytest.mark.integration


def test_two_worker_cluster_table_report_and_replay(tmp_path):
    # no extra delay: a replay scenario then carries the episode exactly (docs/CAMPAIGNS.md)
    spec = load_spec(write_spec(tmp_path / "spec.toml", episodes=6, seed=21, batch=2,
                                delay=(0.0, 0.0)))
    # the batches flown here, one by one in reverse order (this also puts the compiled loop in
    # numba's cache before the workers start, so they load it instead of compiling it twice)
    here = [r for lo in (4, 2, 0) for r in batch_rows(spec, lo, lo + 2)]
    here.sort(key=lambda r: (r["episode"], spec.laws.index(r["law"])))
    lines = []
    cost = run_campaign(spec, tmp_path / "out", workers=2, info=lines.append)
    assert any("2 worker(s)" in ln and "dashboard http://127.0.0.1:" in ln for ln in lines)
    assert sorted(store.done_batches(tmp_path / "out")) == [0, 1, 2]
    table = store.read_table(tmp_path / "out")
    assert table.num_rows == 6 * 3
    assert comparable(table) == rows_comparable(here)
    # two workers ran tasks; the cost is counted and the overhead is a share
    assert len({t[0] for t in cost.tasks}) == 2
    gap, tail = cost.overhead()
    assert 0.0 <= gap < 1.0 and 0.0 <= tail < 1.0
    assert cost.cpu_s > 0 and "episodes per CPU-s" in cost.final_line()

    s = report(tmp_path / "out", plots=True)
    assert set(s["laws"]) == {"off", "l1", "mrac"}
    for r in s["laws"].values():
        lo, hi = r["ci95"]
        assert 0.0 <= lo <= r["rate"] <= hi <= 1.0 and r["runs"] == 6
    assert all((tmp_path / "out" / n).stat().st_size > 1000 for n in (
        "cdf_avg_error.png", "loss_vs_fault.png", "worst_episodes.png"))
    assert len(s["worst"]) == 6 and len(s["replays"]) == 6

    # the worst episode replays alone: the scenario file's L1 run is the campaign's row
    ep = s["worst"][0]
    path = s["replays"][0]
    sc = load_scenario(path)
    lf = law_for("l1", sc)
    run = engine.run(sc, lf)
    des = context(spec).desired(sc.config.reference)   # the nominal vehicle's, as flown
    row = next(r for r in table.to_pylist() if r["episode"] == ep and r["law"] == "l1")
    o = check_run(run, lf, sc.vehicle, des, row["first_fault_s"], ep)
    assert o.ticks == row["ticks"] and o.lost_control == row["lost_control"]
    for k in ("max_error_ref_deg", "avg_error_deg", "max_abs_u_a_nm"):
        assert math.isclose(getattr(o, k), row[k], rel_tol=0, abs_tol=1e-9), k
    # and mavaug simulate flies the file (the command itself, in this process)
    r = CliRunner().invoke(main, ["simulate", path, "--law", "l1", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["law"] == "l1" and out["scenario"] == f"episode-{ep:06d}"
