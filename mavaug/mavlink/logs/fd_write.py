"""Descriptor-level writing under the log writers (:mod:`mavaug.mavlink.logs.tlog`): whole writes,
the count that reached the file when one fails, and one-line error texts.

No buffering and no policy here: :func:`write_all` hands bytes to ``os.write`` until all are
written (a short write is retried), and a failure raises :class:`WriteFailed` carrying how many
bytes did reach the file, so the caller can cut a torn record back to the last whole one.
:class:`LogError` is the error the log writers raise at start.
"""

from __future__ import annotations

import errno
import os


class LogError(OSError):
    """A log file cannot be opened for writing (or the disk it is on is full).

    ``str()`` is the one-line message; :attr:`errno` the cause's errno, when known.
    """

    def __init__(self, message: str, errno_: int | None = None):
        super().__init__(message)
        self.errno = errno_


class WriteFailed(Exception):
    """A write stopped part way: ``done`` bytes reached the file, ``exc`` is why it stopped."""

    def __init__(self, done: int, exc: OSError):
        super().__init__(done, exc)
        self.done = done
        self.exc = exc


def write_all(fd: int, data) -> None:
    """Write all of ``data`` to ``fd``; a short write is retried.

    Parameters
    ----------
    fd : int
        An open file descriptor.
    data : bytes-like
        What to write.

    Raises
    ------
    WriteFailed
        An ``os.write`` failed, or wrote nothing (taken as a full disk); it carries the count
        that did reach the file.
    """
    view = memoryview(data)
    done, n_all = 0, len(view)
    while done < n_all:
        try:
            n = os.write(fd, view[done:])
        except OSError as exc:
            raise WriteFailed(done, exc) from None
        if n <= 0:
            raise WriteFailed(done, OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)))
        done += n


def reason(exc) -> str:
    """The one-line reason of an error: its ``strerror`` if it has one, else ``str(exc)``.

    Parameters
    ----------
    exc : BaseException
        The error.

    Returns
    -------
    str
        The reason.
    """
    return getattr(exc, "strerror", None) or str(exc)


def free_space_text(path: str) -> str:
    """``"; N KiB free"`` on the file system of ``path`` when under 1 GiB is free, else ``""``
    (also when it cannot be told): the hint a full-disk error at start carries.

    Parameters
    ----------
    path : str
        A file's path.

    Returns
    -------
    str
        The hint.
    """
    try:
        sv = os.statvfs(os.path.dirname(os.path.abspath(path)) or ".")
    except OSError:
        return ""
    free = sv.f_bavail * sv.f_frsize
    return f"; {free // 1024} KiB free" if free < 1 << 30 else ""
