""".tlog and CSV writers that survive a crash and never stop the control loop.

A ``.tlog`` is what MAVProxy and QGroundControl write and pymavlink's ``mavlogdump.py`` reads:
for every MAVLink frame, an 8-byte big-endian timestamp (microseconds since the Unix epoch)
followed by the frame's bytes. Only whole, valid frames are written, so a reader never has to
resynchronise; records are buffered and flushed every ``flush_s`` (so a SIGKILL loses at most
that much).

A write error (disk full, file removed) does not raise into the caller: logging stops, the
error is kept in :attr:`error`, and later records are counted in :attr:`dropped`. Opening a path
that cannot be written raises :class:`LogError` at once, with the reason.
"""

from __future__ import annotations

import struct
import time

_TS = struct.Struct(">Q")


class LogError(OSError):
    """A log file cannot be opened for writing."""


class _Buffered:
    def __init__(self, path, flush_s: float, mode: str, clock=time.monotonic):
        self.path = str(path)
        self.flush_s = flush_s
        self._clock = clock
        try:
            self._fh = open(self.path, mode)
        except OSError as exc:
            raise LogError(f"cannot write log file {self.path}: {exc.strerror or exc}") from None
        self._next_flush = clock() + flush_s
        self.records = 0
        self.dropped = 0
        self.error: str | None = None

    def _write(self, data) -> None:
        if self._fh is None:
            self.dropped += 1
            return
        try:
            self._fh.write(data)
            self.records += 1
            now = self._clock()
            if now >= self._next_flush:
                self._fh.flush()
                self._next_flush = now + self.flush_s
        except (OSError, ValueError) as exc:
            self._fail(exc)

    def _fail(self, exc) -> None:
        self.error = f"{self.path}: {getattr(exc, 'strerror', None) or exc}"
        self.dropped += 1
        try:
            self._fh.close()
        except (OSError, ValueError):
            pass
        self._fh = None

    def flush(self) -> None:
        if self._fh is None:
            return
        try:
            self._fh.flush()
        except (OSError, ValueError) as exc:
            self._fail(exc)

    def close(self) -> None:
        if self._fh is None:
            return
        try:
            self._fh.flush()
            self._fh.close()
        except (OSError, ValueError) as exc:
            self.error = f"{self.path}: {getattr(exc, 'strerror', None) or exc}"
        self._fh = None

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
        Flush interval, s.
    """

    def __init__(self, path, flush_s: float = 0.2):
        super().__init__(path, flush_s, "wb")

    def write(self, frame: bytes, t_unix_s: float | None = None) -> None:
        """One frame, stamped ``t_unix_s`` (default now)."""
        t = time.time() if t_unix_s is None else t_unix_s
        self._write(_TS.pack(int(t * 1.0e6)) + frame)

    def write_many(self, frames, t_unix_s: float | None = None) -> None:
        t = time.time() if t_unix_s is None else t_unix_s
        ts = _TS.pack(int(t * 1.0e6))
        for f in frames:
            self._write(ts + f)


class CsvWriter(_Buffered):
    """A CSV with a header row; one :meth:`row` per record, numbers written with ``repr`` precision."""

    def __init__(self, path, columns, flush_s: float = 0.2):
        super().__init__(path, flush_s, "w")
        self.columns = tuple(columns)
        self._write(",".join(self.columns) + "\n")
        self.records = 0
        self.flush()

    def row(self, values) -> None:
        self._write(",".join(_fmt(v) for v in values) + "\n")


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, bool):
        return "1" if v else "0"
    return str(v)
