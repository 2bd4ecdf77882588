"""A campaign on a real two-worker LocalCluster (one per module, reached through
``--scheduler``'s connect): the same table as the batches run in this process one by one, its
cost and overhead figures, the folder read by pyarrow.dataset and pandas, a resume that reruns
the partitions damaged since, the report's replay of a worst episode through ``mavaug simulate``
and ``mavaug campaign replay``; and a scheduler port that accepts and never answers, or refuses,
is one line within the time-out."""

from __future__ import annotations

import json
import logging
import math
import socket
import threading
import time

import pytest
from click.testing import CliRunner
from support.campaign import comparable, rows_comparable, write_spec

from mavaug import engine
from mavaug.campaign import store
from mavaug.campaign.episodes import context
from mavaug.campaign.report import report
from mavaug.campaign.rows import attitude_columns, batch_rows
from mavaug.campaign.runner import CampaignError, connect, run_campaign
from mavaug.campaign.spec import load_spec
from mavaug.cli import main
from mavaug.config import law_for, load_scenario
from mavaug.campaign.checks import check_run

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def scheduler():
    """The address of a two-worker LocalCluster, for this module's campaigns."""
    from distributed import LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close(timeout=30)


def test_two_worker_cluster_table_resume_report_and_replay(tmp_path, scheduler):
    # no extra delay: a replay scenario then carries the episode exactly (docs/CAMPAIGNS.md)
    spec = load_spec(write_spec(tmp_path / "spec.toml", episodes=6, seed=21, batch=2,
                                delay=(0.0, 0.0)))
    # the batches flown here, one by one in reverse order (this also puts the compiled loop in
    # numba's cache before the workers start, so they load it instead of compiling it twice)
    here = [r for lo in (4, 2, 0) for r in batch_rows(spec, lo, lo + 2)]
    here.sort(key=lambda r: (r["episode"], spec.laws.index(r["law"])))
    lines = []
    out = tmp_path / "out"
    cost = run_campaign(spec, out, scheduler=scheduler, info=lines.append)
    assert any("2 worker(s)" in ln and "dashboard http://127.0.0.1:" in ln for ln in lines)
    assert sorted(store.done_batches(out)) == [0, 1, 2]
    table = store.read_table(out)
    assert table.num_rows == 6 * 3
    assert comparable(table) == rows_comparable(here)
    # two workers ran tasks; the cost is counted and the overhead is a share
    assert len({t[0] for t in cost.tasks}) == 2
    gap, tail = cost.overhead()
    assert 0.0 <= gap < 1.0 and 0.0 <= tail < 1.0
    assert cost.cpu_s > 0 and "episodes per CPU-s" in cost.final_line()
    # the partitions' folder is the table for pyarrow.dataset (and pandas, where installed)
    import pyarrow.dataset as ds
    got = ds.dataset(out / "episodes").to_table().sort_by([("episode", "ascending")])
    assert got.num_rows == 18 and set(got.column_names) == set(table.column_names)
    try:
        import pandas as pd
    except ImportError:
        pd = None
    if pd is not None:
        assert pd.read_parquet(out / "episodes").shape == (18, table.num_columns)

    # damaged since: batch 0 truncated, batch 2 a bit flipped; a resume reruns those two
    p0, p2 = store.part_path(out, 0), store.part_path(out, 2)
    p0.write_bytes(p0.read_bytes()[:300])
    d = bytearray(p2.read_bytes())
    d[len(d) // 2] ^= 0x01
    p2.write_bytes(bytes(d))
    lines = []
    run_campaign(spec, out, scheduler=scheduler, resume=True, info=lines.append)
    assert sum(": damaged (" in ln for ln in lines) == 2, lines
    assert any("2 to run, 1 already written" in ln for ln in lines), lines
    assert comparable(store.read_table(out)) == rows_comparable(here)

    s = report(out, plots=True)
    assert set(s["laws"]) == {"off", "l1", "mrac"}
    for r in s["laws"].values():
        lo, hi = r["ci95"]
        assert 0.0 <= lo <= r["rate"] <= hi <= 1.0 and r["runs"] == 6
        # against the desired response, not the 20-30 deg step of the reference itself
        assert r["indicators"]["max_error_deg"]["p50"] < 10.0
    assert all((out / n).stat().st_size > 1000 for n in (
        "cdf_avg_error.png", "loss_vs_fault.png", "worst_episodes.png"))
    assert len(s["worst"]) == 6 and len(s["replays"]) == 6

    # the worst episode replays alone: the scenario file's L1 run is the campaign's row
    ep = s["worst"][0]
    path = s["replays"][0]
    text = open(path).read()
    assert str(tmp_path) not in text and "/work" not in text and 'vehicle = "vehicle"' in text
    sc = load_scenario(path)
    lf = law_for("l1", sc)
    run = engine.run(sc, lf)
    des = context(spec).desired(sc.config.reference)   # the nominal vehicle's, as flown
    row = next(r for r in table.to_pylist() if r["episode"] == ep and r["law"] == "l1")
    o = check_run(run, lf, sc.vehicle, des, row["first_fault_s"], ep)
    a = attitude_columns(run, des, spec)
    assert o.ticks == row["ticks"] and a["lost_control"] == row["lost_control"]
    for k in ("avg_error_deg", "max_abs_u_a_nm"):
        assert math.isclose(getattr(o, k), row[k], rel_tol=0, abs_tol=1e-9), k
    for k in ("max_error_deg", "max_abs_theta_deg"):
        assert math.isclose(a[k], row[k], rel_tol=0, abs_tol=1e-9), k
    # mavaug simulate flies the file (the command itself, in this process)
    r = CliRunner().invoke(main, ["simulate", path, "--law", "l1", "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["scenario"] == f"episode-{ep:06d}"
    # and mavaug campaign replay prints the episode's own figures, as the campaign measured them
    r = CliRunner().invoke(main, ["campaign", "replay", str(out), str(ep)])
    assert r.exit_code == 0, r.output
    assert f"episode {ep} of campaign tiny" in r.output and "paper" not in r.output
    assert f"{row['max_error_deg']:.3f}" in r.output
    assert "the campaign's rows: the same" in r.output


def test_a_scheduler_port_that_never_answers_or_refuses_is_one_line(tmp_path):
    srv = socket.create_server(("127.0.0.1", 0))
    port = srv.getsockname()[1]
    held = []
    stop = threading.Event()

    def accept():                   # accepts every connection and never says a word
        srv.settimeout(0.1)
        while not stop.is_set():
            try:
                held.append(srv.accept()[0])
            except OSError:
                pass

    th = threading.Thread(target=accept, daemon=True)
    th.start()
    try:
        t0 = time.monotonic()
        with pytest.raises(CampaignError, match=rf"tcp://127.0.0.1:{port}: no dask scheduler "
                                                r"answered within 0.3 s"):
            connect(f"tcp://127.0.0.1:{port}", 0.3)
        assert time.monotonic() - t0 < 10.0      # generous: the time-out is 0.3 s
        assert held                              # it did connect: the handshake is what hung
    finally:
        stop.set()
        th.join(5)
        for c in held:
            c.close()
        srv.close()
    # a port nobody listens on: refused at once, whatever the time-out
    r = CliRunner().invoke(main, ["campaign", str(write_spec(tmp_path / "s.toml")),
                                  "--scheduler", f"tcp://127.0.0.1:{port}", "--out",
                                  str(tmp_path / "o"), "--connect-timeout-s", "30"])
    assert r.exit_code == 2
    (line,) = r.output.strip().splitlines()
    assert line.startswith(f"mavaug: error: tcp://127.0.0.1:{port}: cannot connect (")
