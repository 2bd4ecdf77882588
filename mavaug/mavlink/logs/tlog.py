""".tlog and CSV writers that survive a crash and never stop the control loop.

A ``.tlog`` is what MAVProxy and QGroundControl write and pymavlink's ``mavlogdump.py`` reads:
for every MAVLink frame, an 8-byte big-endian timestamp (microseconds since the Unix epoch)
followed by the frame's bytes. Only whole, valid frames are written, so a reader never has to
resynchronise. The programs write every frame they send and every whole frame with a good CRC
they receive, decoded or not (found by :func:`mavaug.mavlink.codec.stream_framer.split_frames`), so
a .tlog holds what a capture of the link holds (tests/system/test_tlog_complete.py).

The descriptor-level writing (whole writes, the count written when one fails) and
:class:`LogError` are :mod:`mavaug.mavlink.logs.fd_write`; the start-up checks and the buffering
are here.

Crash safety (SIGKILL, or any death that is not the machine's):

- Records are kept whole in memory and handed to the kernel with one ``os.write`` per flush on an
  ``O_APPEND`` descriptor, at most one flush per ``flush_s``: a record that comes after a quiet
  spell of ``flush_s`` goes out at once; in a stream, what waits goes out with the first record
  at or after ``flush_s`` since the last flush (or :meth:`poll` from an idle loop), and early
  once ``max_buffer_bytes`` wait. Written bytes are in the page cache: a killed process loses
  only what it had not flushed, at most ``flush_s`` of records plus the gap to the next record
  or poll. There is no user-space file buffer that could spill half a record.
- A file therefore always ends at a record boundary, except in one case the kernel allows: a
  SIGKILL that lands while a multi-page ``write`` is copying may stop it at a page boundary.
  pymavlink reads such a ``.tlog`` to its last complete frame (checked on 2.4.50 by cutting at
  every byte: no exception, no BAD_DATA); a CSV reader must drop a last line that does not end in
  ``\\n`` (``tests/system/conftest.read_csv`` does).
- No ``fsync`` per flush: the guarantee is against the process dying, not the machine.

Errors:

- At start, a path that cannot be written raises :class:`LogError` with the reason (missing
  directory, permission denied, a directory, a read-only file system), and so does a full disk:
  a probe of ``probe_bytes`` is written beside the log (``<log>.probe``, removed at once) and
  fsynced, so ENOSPC shows before the run, not in it. A device (``/dev/full``) is probed with an
  empty write, which a full device refuses. An existing log is truncated only once the checks
  pass; one created for them is removed when they fail.
- During a run a write error (ENOSPC, EIO, the file system gone read-only) never raises into the
  caller: the records that reached the file are kept, a torn tail is cut back to the last whole
  record, logging stops, the reason is kept in :attr:`error` (and passed once to ``on_error``), and
  every record from then on is counted in :attr:`dropped`. Control goes on.
"""

from __future__ import annotations

import errno
import os
import stat
import struct
import time

from mavaug.mavlink.logs.fd_write import LogError, WriteFailed, free_space_text, reason, write_all

_TS = struct.Struct(">Q")

#: bytes the start-up probe must be able to write (and fsync) beside the log
PROBE_BYTES = 64 * 1024
#: flush before the flush interval once this many bytes are waiting
MAX_BUFFER_BYTES = 256 * 1024

_O_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_APPEND | getattr(os, "O_CLOEXEC", 0)


def _probe_space(path: str, probe_bytes: int) -> None:
    """Write and fsync ``probe_bytes`` in a sibling file, then remove it (raises OSError)."""
    probe = path + ".probe"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_CLOEXEC", 0),
                     0o600)
    except (PermissionError, FileExistsError, IsADirectoryError):
        return  # the log itself opened: a directory we may not add to is not a full disk
    try:
        try:
            write_all(fd, bytes(probe_bytes))
            os.fsync(fd)
        except WriteFailed as f:
            raise f.exc from None
    finally:
        os.close(fd)
        try:
            os.unlink(probe)
        except OSError:
            pass


def open_log(path, probe_bytes: int = PROBE_BYTES) -> int:
    """Open ``path`` for a log (created or truncated, ``O_APPEND``) and check it can be written.

    Parameters
    ----------
    path : str or path-like
        The log file.
    probe_bytes : int
        Bytes the disk must take (written and removed).

    Returns
    -------
    int
        The file descriptor.

    Raises
    ------
    LogError
        The path cannot be written, or the disk it is on cannot take ``probe_bytes``; the
        message is one line with the path and the reason.
    """
    p = os.fspath(path)
    if isinstance(p, bytes):
        p = os.fsdecode(p)
    where = f"cannot write log file {p}"
    if os.path.isdir(p):
        raise LogError(f"{where}: it is a directory", errno.EISDIR)
    existed = os.path.lexists(p)
    try:
        fd = os.open(p, _O_FLAGS, 0o644)  # truncated only once the checks pass
    except OSError as exc:
        hint = ""
        parent = os.path.dirname(os.path.abspath(p))
        if exc.errno == errno.ENOENT and not os.path.isdir(parent):
            hint = f" (the directory {parent} does not exist)"
        raise LogError(f"{where}: {reason(exc)}{hint}", exc.errno) from None
    regular = False
    try:
        regular = stat.S_ISREG(os.fstat(fd).st_mode)
        if regular:
            if probe_bytes > 0:
                _probe_space(p, probe_bytes)
            os.ftruncate(fd, 0)
        else:
            os.write(fd, b"")  # /dev/full refuses even this
    except OSError as exc:
        os.close(fd)
        if not existed:
            try:
                os.unlink(p)
            except OSError:
                pass
        more = ""
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            more = (f" (a {probe_bytes // 1024} KiB probe failed at start{free_space_text(p)})"
                    if regular else " (at start)")
        raise LogError(f"{where}: {reason(exc)}{more}", exc.errno) from None
    return fd


def check_writable(path, probe_bytes: int = PROBE_BYTES) -> None:
    """Raise :class:`LogError` now if ``path`` could not be a log (see :func:`open_log`); for a
    log that is opened later. Leaves an empty file.

    Parameters
    ----------
    path : str or path-like
        The log file.
    probe_bytes : int
        Bytes the disk must take.

    Raises
    ------
    LogError
        As :func:`open_log`.
    """
    os.close(open_log(path, probe_bytes))


class _Buffered:
    """Whole records in memory, one ``os.write`` per flush; see the module docstring."""

    def __init__(self, path, flush_s: float, clock=time.monotonic, on_error=None,
                 probe_bytes: int = PROBE_BYTES, max_buffer_bytes: int = MAX_BUFFER_BYTES):
        self.path = os.fspath(path) if not isinstance(path, str) else path
        self.flush_s = float(flush_s)
        self.max_buffer_bytes = int(max_buffer_bytes)
        self.on_error = on_error
        self._clock = clock
        self._fd = open_log(self.path, probe_bytes)
        self._regular = stat.S_ISREG(os.fstat(self._fd).st_mode)
        self._buf: list = []
        self._buf_bytes = 0
        self._due = None           # flush due (clock); None while nothing waits
        self._t_oldest = 0.0
        self._last_flush = -float("inf")
        self._size = 0             # bytes in the file
        #: records that reached the file
        self.records = 0
        #: records lost to a write error (those buffered when it happened, and every later one)
        self.dropped = 0
        #: flushes done, and the largest age of a record when flushed, s (what a kill can lose)
        self.flushes = 0
        self.max_flush_age_s = 0.0
        #: why logging stopped (``None`` while it runs)
        self.error: str | None = None

    @property
    def ok(self) -> bool:
        """Still logging."""
        return self._fd is not None

    @property
    def pending(self) -> int:
        """Records waiting for the next flush."""
        return len(self._buf)

    # -- the hot path -------------------------------------------------------------------------

    def _write(self, rec: bytes) -> None:
        self._write_recs((rec,))

    def _write_recs(self, recs) -> None:
        if self._fd is None:
            self.dropped += len(recs)
            return
        if not recs:
            return
        self._buf.extend(recs)
        self._buf_bytes += sum(map(len, recs))
        now = self._clock()
        if self._due is None:
            # at most one write per flush_s: a record after a quiet spell goes out at once, one
            # in a stream waits for the interval's end
            self._due = self._last_flush + self.flush_s
            self._t_oldest = now
        if now >= self._due or self._buf_bytes >= self.max_buffer_bytes:
            self._flush(now)

    def _flush(self, now: float) -> None:
        buf = self._buf
        if not buf or self._fd is None:
            return
        n = len(buf)
        data = buf[0] if n == 1 else b"".join(buf)
        self._buf = []
        self._buf_bytes = 0
        self._due = None
        try:
            write_all(self._fd, data)
        except WriteFailed as f:
            # keep the whole records that made it, cut a torn one, count the rest
            kept = kept_bytes = 0
            for r in buf:
                if kept_bytes + len(r) > f.done:
                    break
                kept_bytes += len(r)
                kept += 1
            if self._regular and kept_bytes < f.done:
                try:
                    os.ftruncate(self._fd, self._size + kept_bytes)
                except OSError:
                    pass
            self._size += kept_bytes
            self.records += kept
            self.dropped += n - kept
            self._fail(f.exc)
            return
        self._size += len(data)
        self.records += n
        self.flushes += 1
        self._last_flush = now
        age = now - self._t_oldest
        if age > self.max_flush_age_s:
            self.max_flush_age_s = age

    def _fail(self, exc) -> None:
        self.error = f"{self.path}: {reason(exc)}"
        try:
            os.close(self._fd)
        except OSError:
            pass
        self._fd = None
        if self.on_error is not None:
            try:
                self.on_error(f"log error: {self.error}: logging to this file stopped, control "
                              f"goes on (records from now on are counted as dropped)")
            except Exception:  # a reporting hook must never stop the loop  # noqa: BLE001
                pass

    # -- public -------------------------------------------------------------------------------

    def poll(self) -> None:
        """Flush if the oldest waiting record is ``flush_s`` old (for callers with idle loops)."""
        if self._due is not None and self._clock() >= self._due:
            self._flush(self._clock())

    def flush(self) -> None:
        """Hand every waiting record to the kernel now."""
        if self._buf:
            self._flush(self._clock())

    def close(self) -> None:
        """Flush and close (idempotent; errors end in :attr:`error`, never raise)."""
        if self._fd is None:
            return
        self.flush()
        if self._fd is None:
            return
        try:
            os.close(self._fd)
        except OSError as exc:
            self.error = f"{self.path}: {reason(exc)}"
        self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class TlogWriter(_Buffered):
    """Append MAVLink frames to a ``.tlog``.

    Parameters
    ----------
    path : str or Path
        The file (truncated).
    flush_s : float
        Flush interval, s: at most this long after a record is written it is in the file.
    on_error : callable(str), optional
        Called once, with a one-line message, when a write error stops logging.
    probe_bytes : int
        Free space the start-up check asks for, bytes.

    Raises
    ------
    LogError
        The path cannot be written or its disk is full.
    """

    def __init__(self, path, flush_s: float = 0.2, on_error=None, probe_bytes: int = PROBE_BYTES,
                 clock=time.monotonic):
        super().__init__(path, flush_s, clock=clock, on_error=on_error, probe_bytes=probe_bytes)

    def write(self, frame: bytes, t_unix_s: float | None = None) -> None:
        """One frame, stamped ``t_unix_s`` (default now).

        Parameters
        ----------
        frame : bytes
            A whole frame.
        t_unix_s : float, optional
            Unix time, s.
        """
        t = time.time() if t_unix_s is None else t_unix_s
        self._write(_TS.pack(int(t * 1.0e6)) + frame)

    def write_many(self, frames, t_unix_s: float | None = None) -> None:
        """Several frames with one time stamp.

        Parameters
        ----------
        frames : iterable of bytes
            Whole frames.
        t_unix_s : float, optional
            Unix time, s.
        """
        t = time.time() if t_unix_s is None else t_unix_s
        ts = _TS.pack(int(t * 1.0e6))
        self._write_recs([ts + f for f in frames])


class CsvWriter(_Buffered):
    """A CSV with a header row; one :meth:`row` per record, numbers written with ``repr`` precision.

    The header is written (and so checked) at once: a device that refuses it raises
    :class:`LogError`. Every row ends in ``\\n``; a last line without one was cut by a kill.
    Parameters as :class:`TlogWriter`, plus ``columns``.
    """

    def __init__(self, path, columns, flush_s: float = 0.2, on_error=None,
                 probe_bytes: int = PROBE_BYTES, clock=time.monotonic):
        super().__init__(path, flush_s, clock=clock, on_error=on_error, probe_bytes=probe_bytes)
        self.columns = tuple(columns)
        head = (",".join(self.columns) + "\n").encode()
        try:
            write_all(self._fd, head)
        except WriteFailed as f:
            os.close(self._fd)
            self._fd = None
            raise LogError(f"cannot write log file {self.path}: {reason(f.exc)} (writing the "
                           f"header at start)", f.exc.errno) from None
        self._size = len(head)

    def row(self, values) -> None:
        """One row (floats with ``repr``, bools as 0/1).

        Parameters
        ----------
        values : sequence
            One value per column.
        """
        self._write((",".join([_fmt(v) for v in values]) + "\n").encode())


def log_status(*writers) -> str:
    """``""`` while every writer logs; else ``"LOG STOPPED: <reason>, N records dropped"``
    for the status line and the summary.

    Parameters
    ----------
    *writers : TlogWriter, CsvWriter or None
        The logs.

    Returns
    -------
    str
        The text.
    """
    bad = [w for w in writers if w is not None and (w.error or w.dropped)]
    if not bad:
        return ""
    return "LOG STOPPED: " + "; ".join(f"{w.error or w.path}, {w.dropped} records dropped"
                                       for w in bad)


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, bool):
        return "1" if v else "0"
    return str(v)
