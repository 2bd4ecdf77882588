"""Signing keys and signing timestamps: the secret a program loads, and a clock whose
timestamps only increase, across restarts too (docs/DESIGN.md section 3).

Key file (:func:`load_key`): exactly 32 raw bytes, or 64 hexadecimal digits (optionally with
surrounding whitespace, e.g. a trailing newline). Make one with ``head -c 32 /dev/urandom > key``
and keep it ``chmod 600``. The key is never printed: errors name the file, not its content.

Timestamps (:class:`TimestampClock`): ``max(wall clock, last + 1)``, and never below a value
persisted in a state file, so they only increase across restarts, crashes included. The state
file holds a *reservation*: before a timestamp at or above it is used, a new reservation
(``now + reserve_s``) is written atomically (temporary file + ``os.replace``); a clean exit
(:meth:`TimestampClock.close`) writes back the last timestamp used. After a crash the next run
starts at the reservation, at most ``reserve_s`` ahead of the wall clock. The default state file
sits next to the key file, one per identity and link: ``KEY.ts-SYSID-COMPID-LINK``.
"""

from __future__ import annotations

import calendar
import os
import tempfile
import time
from pathlib import Path

KEY_LEN = 32
#: MAVLink signing epoch, 2015-01-01 00:00:00 GMT, in Unix seconds
EPOCH_UNIX_S = calendar.timegm((2015, 1, 1, 0, 0, 0))
UNITS_PER_S = 100_000        # the timestamp counts 10 us
MAX_TIMESTAMP = (1 << 48) - 1


class SigningKeyError(ValueError):
    """A signing key or its state file cannot be used (missing, unreadable, wrong size)."""


# --------------------------------------------------------------------------------------------
# keys


def load_key(path) -> bytes:
    """The 32-byte secret in ``path`` (32 raw bytes, or 64 hex digits).

    Raises
    ------
    SigningKeyError
        The file is missing, unreadable, or not a key of the right size. The message names the
        file and what is wrong, never the key.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise SigningKeyError(f"signing key file {p}: not found") from None
    except IsADirectoryError:
        raise SigningKeyError(f"signing key file {p}: is a directory") from None
    except OSError as exc:
        raise SigningKeyError(f"signing key file {p}: cannot be read: "
                              f"{exc.strerror or type(exc).__name__}") from None
    if len(data) == KEY_LEN:
        return data
    text = data.strip()
    if len(text) == 2 * KEY_LEN:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    raise SigningKeyError(f"signing key file {p}: expected {KEY_LEN} raw bytes or {2 * KEY_LEN} "
                          f"hexadecimal digits, found {len(data)} bytes of something else")


def wall_timestamp(t_unix_s: float | None = None) -> int:
    """The MAVLink signing timestamp of a wall-clock time (default now): 10 us since 2015."""
    t = time.time() if t_unix_s is None else t_unix_s
    return max(0, int((t - EPOCH_UNIX_S) * UNITS_PER_S))


def default_state_path(key_path, sysid: int, compid: int, link_id: int) -> Path:
    """Where a sender's timestamp state lives by default: next to the key file."""
    p = Path(key_path)
    return p.with_name(f"{p.name}.ts-{sysid}-{compid}-{link_id}")


# --------------------------------------------------------------------------------------------
# timestamps


class TimestampClock:
    """Signing timestamps that only ever increase, across restarts too (see module docstring).

    Parameters
    ----------
    state_path : path or None
        The state file (None: wall clock only, monotonic within this process).
    reserve_s : float
        How far ahead of the timestamp in use the persisted reservation runs, s.
    wall : callable() -> int
        The wall clock in signing units (for tests).

    Raises
    ------
    SigningKeyError
        The state file exists but is not a timestamp, or cannot be written.
    """

    def __init__(self, state_path=None, reserve_s: float = 10.0, wall=wall_timestamp):
        self.state_path = None if state_path is None else Path(state_path)
        self.reserve = int(reserve_s * UNITS_PER_S)
        self._wall = wall
        self.persist_errors = 0
        self.persists = 0
        floor = 0
        if self.state_path is not None:
            floor = self._read()
        self.last = max(wall() - 1, floor - 1)  # the next timestamp is at least floor
        self._reserved = -1
        if self.state_path is not None:
            self._persist(max(self.last + 1, wall()) + self.reserve, strict=True)

    def _read(self) -> int:
        try:
            text = self.state_path.read_text().strip()
        except FileNotFoundError:
            return 0
        except OSError as exc:
            raise SigningKeyError(f"signing state file {self.state_path}: cannot be read: "
                                  f"{exc.strerror or exc}") from None
        try:
            v = int(text)
        except ValueError:
            raise SigningKeyError(f"signing state file {self.state_path}: not a timestamp "
                                  "(delete it to start from the wall clock)") from None
        if not 0 <= v <= MAX_TIMESTAMP:
            raise SigningKeyError(f"signing state file {self.state_path}: timestamp out of range")
        return v

    def _persist(self, value: int, strict: bool = False) -> bool:
        path = self.state_path
        try:
            fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
            try:
                with os.fdopen(fd, "w") as fh:
                    fh.write(f"{value}\n")
                    fh.flush()
                    if strict:
                        os.fsync(fh.fileno())
                os.replace(tmp, path)
            except BaseException:
                try:
                    os.unlink(tmp)
                except OSError:
                    pass
                raise
        except OSError as exc:
            if strict:
                raise SigningKeyError(f"signing state file {path}: cannot be written: "
                                      f"{exc.strerror or exc}") from None
            self.persist_errors += 1
            return False
        self._reserved = value
        self.persists += 1
        return True

    def next(self) -> int:
        """The next timestamp (strictly above every one returned before)."""
        t = self._wall()
        last = self.last
        if t <= last:
            t = last + 1
        if self.state_path is not None and t >= self._reserved - self.reserve // 2:
            # a failed write is counted (persist_errors) and retried at the next frame; the
            # control loop never stops for it, and close() tries once more
            self._persist(t + self.reserve)
        self.last = t
        return t

    def close(self) -> None:
        """Write back the last timestamp used (the next run starts above it)."""
        if self.state_path is not None and self._reserved > self.last:
            self._persist(self.last + 1)
