"""The log writers (mavaug.mavlink.logs.tlog): whole records per write, flush timing, errors at
start, write errors mid-run that stop logging and count what is dropped."""

from __future__ import annotations

import errno
import os

import pytest

from mavaug.mavlink.logs import tlog

pytestmark = pytest.mark.integration


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _size(p):
    return os.stat(p).st_size


def test_a_record_is_in_the_file_within_flush_s_of_being_written(tmp_path):
    clk = Clock()
    p = tmp_path / "a.tlog"
    w = tlog.TlogWriter(p, flush_s=0.2, clock=clk)
    rec = b"\xfd" + bytes(20)                   # 29 bytes with its time stamp
    w.write(rec, 1.0)                            # after a quiet spell: out at once
    assert _size(p) == 29 and w.pending == 0
    clk.t = 0.05
    w.write(rec, 1.0)                            # in a stream: waits for the interval's end
    clk.t = 0.19
    w.write(rec, 1.0)
    assert _size(p) == 29 and w.pending == 2
    clk.t = 0.2                                  # flush_s since the last flush: out they go
    w.write(rec, 1.0)
    assert _size(p) == 4 * 29 and w.records == 4 and w.pending == 0
    clk.t = 0.25
    w.write(rec, 1.0)
    w.poll()                                     # an idle loop: not due yet
    assert _size(p) == 4 * 29
    clk.t = 0.4
    w.poll()
    assert _size(p) == 5 * 29 and w.max_flush_age_s == pytest.approx(0.15)
    assert w.flushes == 3
    w.close()


def test_a_big_backlog_is_flushed_before_the_interval(tmp_path):
    clk = Clock()
    w = tlog.TlogWriter(tmp_path / "a.tlog", clock=clk)
    rec = bytes(1000)
    w.write(rec, 1.0)                            # out at once; the next ones wait
    for _ in range(tlog.MAX_BUFFER_BYTES // 1008 + 1):
        w.write(rec, 1.0)
    assert w.records > 1 and w.pending == 0 and clk.t == 0.0
    w.close()


def test_each_flush_is_one_write_of_whole_records(tmp_path, monkeypatch):
    calls = []
    real = os.write

    def spy(fd, data):
        calls.append(bytes(data))
        return real(fd, data)

    clk = Clock()
    w = tlog.CsvWriter(tmp_path / "a.csv", ["a", "b"], clock=clk)
    w.row([-1, 0.0])                             # the first goes out at once
    monkeypatch.setattr(tlog.os, "write", spy)
    for i in range(100):
        w.row([i, 0.5 * i])
    clk.t = 1.0
    w.row([100, 50.0])
    assert len(calls) == 1 and calls[0].endswith(b"\n") and calls[0].count(b"\n") == 101
    w.close()


def test_a_write_error_mid_run_keeps_whole_records_cuts_the_torn_one_and_counts(tmp_path,
                                                                                 monkeypatch):
    clk = Clock()
    msgs = []
    p = tmp_path / "a.csv"
    w = tlog.CsvWriter(p, ["k", "x"], clock=clk, on_error=msgs.append)
    w.row([-1, 1.25])                            # out at once; the next ones wait
    head = _size(p)
    for i in range(10):
        w.row([i, 1.25])          # "i,1.25\n": 7 bytes each
    real = os.write
    state = {"n": 0}

    def disk_fills(fd, data):      # 3.5 rows fit, then ENOSPC
        state["n"] += 1
        if state["n"] == 1:
            return real(fd, bytes(data)[:24])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(tlog.os, "write", disk_fills)
    clk.t = 1.0
    w.row([10, 1.25])
    monkeypatch.setattr(tlog.os, "write", real)
    assert not w.ok and w.records == 4 and w.dropped == 8
    assert p.read_text().splitlines()[1:] == ["-1,1.25", "0,1.25", "1,1.25", "2,1.25"]
    assert _size(p) == head + 21            # the torn fourth row is cut off
    assert len(msgs) == 1 and "No space left on device" in msgs[0] and "control goes on" in msgs[0]
    for i in range(5):                      # later records: counted, never raised
        w.row([i, 0.0])
    assert w.dropped == 13
    assert tlog.log_status(w) == f"LOG STOPPED: {p}: No space left on device, 13 records dropped"
    w.close()
    assert tlog.log_status(None) == ""


@pytest.mark.parametrize("make,reason", [
    (lambda d: d / "missing" / "a.tlog", "does not exist"),
    (lambda d: d, "it is a directory"),
    (lambda d: "/dev/full", "No space left on device"),
])
def test_an_unwritable_path_raises_log_error_with_the_reason(tmp_path, make, reason):
    with pytest.raises(tlog.LogError) as ei:
        tlog.TlogWriter(make(tmp_path))
    assert reason in str(ei.value) and str(ei.value).startswith("cannot write log file ")
    assert "\n" not in str(ei.value)


def test_a_full_disk_at_start_raises_and_leaves_an_existing_log_alone(tmp_path, monkeypatch):
    p = tmp_path / "old.tlog"
    p.write_bytes(b"previous run")

    def full(path, n):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(tlog, "_probe_space", full)
    with pytest.raises(tlog.LogError, match="No space left on device .*probe failed at start"):
        tlog.CsvWriter(p, ["a"])
    assert p.read_bytes() == b"previous run"
    with pytest.raises(tlog.LogError):
        tlog.TlogWriter(tmp_path / "new.tlog")
    assert not (tmp_path / "new.tlog").exists()


def test_the_probe_leaves_no_file_behind_and_a_truncated_log(tmp_path):
    p = tmp_path / "a.tlog"
    p.write_bytes(b"x" * 100)
    w = tlog.TlogWriter(p)
    assert _size(p) == 0 and sorted(os.listdir(tmp_path)) == ["a.tlog"]
    w.close()
