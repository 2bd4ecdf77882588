"""Signing keys and signing timestamps: the secret a program loads, and a clock whose
timestamps only increase, across restarts too (docs/DESIGN.md section 3).

Key file (:func:`load_key`): exactly 32 raw bytes, or 64 hexadecimal digits (optionally with
surrounding whitespace, e.g. a trailing newline). Make one with ``head -c 32 /dev/urandom > key``
and keep it ``chmod 600``. The key is never printed: errors name the file, not its content. Only a
regular file of at most :data:`MAX_KEY_FILE_BYTES` is read, opened non-blocking, so a FIFO, a
device such as ``/dev/zero`` or a directory is a clear error at once instead of a hang or a
memory error; a key file that its group or others may read or write gives a warning.

Timestamps (:class:`TimestampClock`): ``max(wall clock, last + 1)``, and never below a value
persisted in a state file, so they only increase across restarts, crashes included. The state
file holds a *reservation*: before a timestamp at or above it is used, a new reservation
(``now + reserve_s``) is written atomically (temporary file + ``os.replace``); a clean exit
(:meth:`TimestampClock.close`) writes back the last timestamp used. After a crash the next run
starts at the reservation, at most ``reserve_s`` ahead of the wall clock. The default state file
sits next to the key file, one per identity and link: ``KEY.ts-SYSID-COMPID-LINK``. The receiving
side's state (:mod:`mavaug.mavlink.codec.signing`, ``Verifier``) sits there too, one per receiving
program: ``KEY.rx-SYSID-COMPID`` (:func:`default_rx_state_path`, read and written with
:func:`read_state_file` and :func:`atomic_write`).
"""

from __future__ import annotations

import calendar
import errno
import os
import stat
import tempfile
import time
import warnings
from pathlib import Path

KEY_LEN = 32
#: MAVLink signing epoch, 2015-01-01 00:00:00 GMT, in Unix seconds
EPOCH_UNIX_S = calendar.timegm((2015, 1, 1, 0, 0, 0))
UNITS_PER_S = 100_000        # the timestamp counts 10 us
MAX_TIMESTAMP = (1 << 48) - 1
#: a key file larger than this is refused unread (a key is 32 bytes, or 64 hex digits)
MAX_KEY_FILE_BYTES = 256


class SigningKeyError(ValueError):
    """A signing key or its state file cannot be used (missing, unreadable, wrong size)."""


class KeyFileWarning(UserWarning):
    """A signing key file that its group or others may read or write."""


# --------------------------------------------------------------------------------------------
# small files read safely


_KINDS = ((stat.S_ISDIR, "is a directory"), (stat.S_ISFIFO, "is a FIFO"),
          (stat.S_ISCHR, "is a character device"), (stat.S_ISBLK, "is a block device"),
          (stat.S_ISSOCK, "is a socket"))


def _kind(mode: int) -> str:
    for test, what in _KINDS:
        if test(mode):
            return what
    return "is not a regular file"


def read_small_file(path, what: str, limit: int) -> tuple[bytes, int]:
    """The bytes of the regular file ``path`` (at most ``limit``) and its mode.

    Opened with ``O_NONBLOCK`` and checked with ``fstat`` before anything is read, so a FIFO, a
    device or a directory is refused at once, and a file larger than ``limit`` is refused
    unread. Raises :class:`SigningKeyError` naming ``what`` (e.g. "signing key file") and the
    path, never the content; :class:`FileNotFoundError` is passed on for the caller to word.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What it is, for the message.
    limit : int
        The most bytes read.

    Returns
    -------
    data : bytes
        Its content.
    mode : int
        Its ``st_mode``.
    """
    p = Path(path)
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        if exc.errno in (errno.ENXIO, errno.EOPNOTSUPP):  # a socket cannot be opened
            try:
                why = _kind(os.stat(p).st_mode)
            except OSError:
                pass
            raise SigningKeyError(f"{what} {p}: {why}") from None
        raise SigningKeyError(f"{what} {p}: cannot be read: {why}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise SigningKeyError(f"{what} {p}: {_kind(st.st_mode)}, not a regular file")
        if st.st_size > limit:
            raise SigningKeyError(f"{what} {p}: {st.st_size} bytes, larger than the "
                                  f"{limit} bytes such a file may have")
        chunks, n = [], 0
        while n <= limit:
            b = os.read(fd, limit + 1 - n)
            if not b:
                break
            chunks.append(b)
            n += len(b)
        if n > limit:  # it grew after fstat
            raise SigningKeyError(f"{what} {p}: larger than the {limit} bytes such a file may have")
        return b"".join(chunks), st.st_mode
    except OSError as exc:
        raise SigningKeyError(f"{what} {p}: cannot be read: "
                              f"{exc.strerror or type(exc).__name__}") from None
    finally:
        os.close(fd)


def atomic_write(path, text: str, fsync: bool = False) -> None:
    """Replace ``path`` with ``text`` atomically: a temporary file beside it, then ``os.replace``
    (a reader sees the old content or the new one, never a torn file). Raises OSError.

    Parameters
    ----------
    path : str or Path
        The file.
    text : str
        The new content.
    fsync : bool
        Flush to the disk before the replace.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_state_file(path, text: str, strict: bool) -> bool:
    """Write a signing state file with :func:`atomic_write` (fsync'd when ``strict``); False if
    it could not be written, or, when ``strict``, SigningKeyError naming the file and why.

    Parameters
    ----------
    path : str or Path
        The state file.
    text : str
        Its content.
    strict : bool
        A failure raises (and the write is fsync'd).

    Returns
    -------
    bool
        Written.

    Raises
    ------
    SigningKeyError
        With ``strict``, the file could not be written.
    """
    try:
        atomic_write(path, text, fsync=strict)
    except OSError as exc:
        if strict:
            raise SigningKeyError(f"signing state file {path}: cannot be "
                                  f"written: {exc.strerror or exc}") from None
        return False
    return True


def read_state_file(path, limit: int = 1 << 16) -> str | None:
    """The text of a signing state file, or None when there is none yet (SigningKeyError when
    it cannot be read, is not a regular file, or is larger than ``limit``).

    Parameters
    ----------
    path : str or Path
        The state file.
    limit : int
        The most bytes read.

    Returns
    -------
    str or None
        Its text ("\\0" for one that is not ASCII: the caller's parser refuses it).

    Raises
    ------
    SigningKeyError
        It cannot be read, is not a regular file, or is too large.
    """
    try:
        data, _ = read_small_file(path, "signing state file", limit)
    except FileNotFoundError:
        return None
    try:
        return data.decode("ascii")
    except UnicodeDecodeError:
        return "\0"  # not ours: the caller's parser refuses it


# --------------------------------------------------------------------------------------------
# keys


def load_key(path, on_warning=None) -> bytes:
    """The 32-byte secret in ``path`` (32 raw bytes, or 64 hex digits).

    Parameters
    ----------
    path : path
        The key file: a regular file of at most :data:`MAX_KEY_FILE_BYTES` bytes.
    on_warning : callable(str), optional
        Called with a one-line warning when the file's mode lets its group or others read or
        write it (``mode & 0o077``). Default: :func:`warnings.warn` with :class:`KeyFileWarning`.

    Returns
    -------
    bytes
        The 32-byte secret.

    Raises
    ------
    SigningKeyError
        The file is missing, unreadable, not a regular file (a FIFO, a device, a directory), too
        large, or not a key of the right size. The message names the file and what is wrong,
        never the key.
    """
    p = Path(path)
    try:
        data, mode = read_small_file(p, "signing key file", MAX_KEY_FILE_BYTES)
    except FileNotFoundError:
        raise SigningKeyError(f"signing key file {p}: not found") from None
    key = None
    if len(data) == KEY_LEN:
        key = data
    else:
        text = data.strip()
        if len(text) == 2 * KEY_LEN:
            try:
                key = bytes.fromhex(text.decode("ascii"))
            except (UnicodeDecodeError, ValueError):
                pass
    if key is None:
        raise SigningKeyError(f"signing key file {p}: expected {KEY_LEN} raw bytes or "
                              f"{2 * KEY_LEN} hexadecimal digits, found {len(data)} bytes of "
                              "something else")
    if mode & 0o077:
        msg = (f"signing key file {p}: mode {stat.S_IMODE(mode):04o} lets its group or others "
               "read or write it (chmod 600 it)")
        if on_warning is None:
            warnings.warn(msg, KeyFileWarning, stacklevel=2)
        else:
            on_warning(msg)
    return key


def wall_timestamp(t_unix_s: float | None = None) -> int:
    """The MAVLink signing timestamp of a wall-clock time (default now): 10 us since 2015.

    Parameters
    ----------
    t_unix_s : float, optional
        Unix time, s.

    Returns
    -------
    int
        The timestamp, 10 us units (0 before 2015).
    """
    t = time.time() if t_unix_s is None else t_unix_s
    return max(0, int((t - EPOCH_UNIX_S) * UNITS_PER_S))


def default_state_path(key_path, sysid: int, compid: int, link_id: int) -> Path:
    """Where a sender's timestamp state lives by default: next to the key file.

    Parameters
    ----------
    key_path : str or Path
        The key file.
    sysid, compid : int
        The sender's identity.
    link_id : int
        Its link id.

    Returns
    -------
    Path
        ``<key file>.ts-<sysid>-<compid>-<link_id>``.
    """
    p = Path(key_path)
    return p.with_name(f"{p.name}.ts-{sysid}-{compid}-{link_id}")


def default_rx_state_path(key_path, sysid: int, compid: int) -> Path:
    """Where a receiving program's stream table is persisted by default: next to the key file,
    one file per receiving identity (all the streams it hears).

    Parameters
    ----------
    key_path : str or Path
        The key file.
    sysid, compid : int
        The receiver's identity.

    Returns
    -------
    Path
        ``<key file>.rx-<sysid>-<compid>``.
    """
    p = Path(key_path)
    return p.with_name(f"{p.name}.rx-{sysid}-{compid}")


# --------------------------------------------------------------------------------------------
# timestamps


class TimestampClock:
    """Signing timestamps that only ever increase, across restarts too (see module docstring).

    Parameters
    ----------
    state_path : path or None
        The state file (None: wall clock only, monotonic within this process).
    reserve_s : float
        How far ahead of the timestamp in use the persisted reservation runs, s (1 s: within
        a receiver's tolerance, so a sender restarted after a crash is not refused as ahead).
    wall : callable() -> int
        The wall clock in signing units (for tests).

    Raises
    ------
    SigningKeyError
        The state file exists but is not a timestamp, or cannot be written.
    """

    def __init__(self, state_path=None, reserve_s: float = 1.0, wall=wall_timestamp):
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
        text = read_state_file(self.state_path, limit=64)
        if text is None:
            return 0
        try:
            v = int(text.strip())
        except ValueError:
            raise SigningKeyError(f"signing state file {self.state_path}: not a timestamp "
                                  "(delete it to start from the wall clock)") from None
        if not 0 <= v <= MAX_TIMESTAMP:
            raise SigningKeyError(f"signing state file {self.state_path}: timestamp out of range")
        return v

    def _persist(self, value: int, strict: bool = False) -> bool:
        if not write_state_file(self.state_path, f"{value}\n", strict):
            self.persist_errors += 1
            return False
        self._reserved = value
        self.persists += 1
        return True

    def next(self) -> int:
        """The next timestamp (strictly above every one returned before).

        Returns
        -------
        int
            The timestamp, 10 us units since 2015.
        """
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


# --------------------------------------------------------------------------------------------
# the receiving side's state file

RX_FORMAT = "mavaug-signing-rx 1"


def format_rx_state(clean: bool, newest: int, floor: int, floors, streams) -> str:
    """The text of a receiver state file. ``floors``: ((sysid, compid or None), floor) pairs;
    ``streams``: ((link_id, sysid, compid), floor, mark) triples, in table order.

    Parameters
    ----------
    clean : bool
        The table was written at a clean close.
    newest : int
        The newest timestamp accepted.
    floor : int
        A new stream's floor for an unreserved identity (timestamps at or below it refused).
    floors : iterable
        ((sysid, compid or None), floor) pairs: the same for each reserved identity.
    streams : iterable
        ((link_id, sysid, compid), floor, mark) triples.

    Returns
    -------
    str
        One line of JSON.
    """
    import json
    return json.dumps({"format": RX_FORMAT, "clean": bool(clean), "newest": newest,
                       "floor": floor, "floors": [[s, c, f] for (s, c), f in floors],
                       "streams": [[k[0], k[1], k[2], f, m] for k, f, m in streams]},
                      separators=(",", ":")) + "\n"


def parse_rx_state(path, text: str) -> dict:
    """A receiver state file's content (:func:`format_rx_state`), checked; SigningKeyError when
    it is not one. Keys: clean, newest, floor, floors {(sysid, compid or None): floor},
    streams [((link_id, sysid, compid), floor, mark), ...].

    Parameters
    ----------
    path : str or Path
        The file, named in an error.
    text : str
        Its content.

    Returns
    -------
    dict
        The keys above.

    Raises
    ------
    SigningKeyError
        Not a receiver state file of this format.
    """
    import json

    def ts(v):
        if type(v) is not int or not -1 <= v <= MAX_TIMESTAMP:
            raise ValueError(v)
        return v

    def byte(v, none_ok=False):
        if (v is None and none_ok) or (type(v) is int and 0 <= v <= 255):
            return v
        raise ValueError(v)

    try:
        d = json.loads(text)
        if not isinstance(d, dict) or d.get("format") != RX_FORMAT:
            raise ValueError("format")
        floors = {(byte(s), byte(c, True)): ts(f) for s, c, f in d["floors"]}
        streams = [((byte(lk), byte(s), byte(c)), ts(f), ts(m)) for lk, s, c, f, m in d["streams"]]
        return {"clean": d["clean"] is True, "newest": ts(d["newest"]), "floor": ts(d["floor"]),
                "floors": floors, "streams": streams}
    except (ValueError, TypeError, KeyError):
        raise SigningKeyError(f"signing state file {path}: not a receiver state (deleting it "
                              "lets frames it recorded be replayed for up to a minute)") from None
