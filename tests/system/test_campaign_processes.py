"""``mavaug campaign`` as a user runs it: killed with SIGKILL mid-run and resumed, and on a
scheduler and a worker started as separate processes (``dask scheduler`` / ``dask worker``)."""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
from support.campaign import (
    DASK,
    MAVAUG,
    comparable,
    env,
    free_tcp_port,
    rows_comparable,
    wait_for,
    write_spec,
)

from mavaug.campaign import store
from mavaug.campaign.rows import batch_rows
from mavaug.campaign.runner import HOLD_ENV
from mavaug.campaign.spec import load_spec

pytestmark = pytest.mark.system


def _expected(spec_path):
    spec = load_spec(spec_path)
    return rows_comparable(batch_rows(spec, 0, spec.campaign.episodes))


def _kill_group(p: subprocess.Popen) -> None:
    try:
        os.killpg(p.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    p.wait(timeout=30)


def test_killed_campaign_resumes_to_the_uninterrupted_table(tmp_path):
    spec = write_spec(tmp_path / "spec.toml", episodes=5, seed=8, batch=1)
    out = tmp_path / "out"
    argv = [*MAVAUG, "campaign", str(spec), "--workers", "1", "--out", str(out), "--quiet"]
    # the test hook holds the run after 2 partitions, so the kill lands mid-run every time
    log = open(tmp_path / "first.out", "w")
    p = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env(**{HOLD_ENV: "2"}),
                         start_new_session=True)
    try:
        wait_for(lambda: "holding after 2" in (tmp_path / "first.out").read_text(), 60,
                 "two partitions written", p)
    finally:
        _kill_group(p)                       # SIGKILL: the client, its cluster, its workers
    assert p.returncode == -signal.SIGKILL
    assert len(store.done_batches(out)) == 2
    r = subprocess.run([*argv, "--resume"], capture_output=True, text=True, env=env(),
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert "3 to run, 2 already written" in r.stdout
    assert sorted(store.done_batches(out)) == [0, 1, 2, 3, 4]
    assert comparable(store.read_table(out)) == _expected(spec)


def test_scheduler_and_worker_as_separate_processes(tmp_path):
    spec = write_spec(tmp_path / "spec.toml", episodes=3, seed=9, batch=1)
    port = free_tcp_port()
    addr = f"tcp://127.0.0.1:{port}"
    logs = {n: open(tmp_path / f"{n}.log", "w") for n in ("scheduler", "worker")}
    sched = subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--dashboard-address", f"127.0.0.1:{free_tcp_port()}"],
                             stdout=logs["scheduler"], stderr=subprocess.STDOUT, env=env(),
                             start_new_session=True)
    worker = subprocess.Popen([str(DASK), "worker", addr, "--nthreads", "1", "--nworkers", "1",
                               "--host", "127.0.0.1", "--no-dashboard"],
                              stdout=logs["worker"], stderr=subprocess.STDOUT, env=env(),
                              start_new_session=True)
    try:
        wait_for(lambda: "Registered to" in (tmp_path / "worker.log").read_text(), 60,
                 "the worker registered", worker)
        r = subprocess.run([*MAVAUG, "campaign", str(spec), "--scheduler", addr, "--out",
                            str(tmp_path / "out"), "--quiet"], capture_output=True, text=True,
                           env=env(), timeout=120)
        assert r.returncode == 0, r.stderr
        assert f"scheduler {addr}, 1 worker(s)" in r.stdout
        assert "episodes per CPU-s" in r.stdout and "scheduler overhead" in r.stdout
        assert comparable(store.read_table(tmp_path / "out")) == _expected(spec)
    finally:
        for p in (worker, sched):
            os.killpg(p.pid, signal.SIGTERM)
        for p in (worker, sched):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                _kill_group(p)
