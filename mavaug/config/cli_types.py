"""What both command lines (``mavaug``, ``sitl-plant``) check before they start any work.

A bad value on the command line is refused at once, in one line on stderr that names the option,
the value and what is allowed, with exit status 2, never a traceback or a hang:

- :class:`FiniteFloat`: the type of every float option. NaN and inf are refused (click's
  ``FloatRange`` lets NaN through: every comparison with it is false), and so is a value outside
  the option's range (:meth:`FiniteFloat.within` takes the range of a vehicle parameter from
  :mod:`mavaug.mavlink.codec.params`).
- :class:`IntRange`, :class:`Path`, :class:`Choice`: click's, with the same one-line error
  (click's own prints the usage and a hint first: four lines).
- :func:`check_output` / :func:`check_output_dir`: an output file (a figure, a log, a stats file)
  or directory that could not be written is refused before the run, not after it. Files are
  checked by :func:`mavaug.mavlink.logs.tlog.check_writable`, the start-up check of the logs.

Here, below both programs, because ``sitl_plant`` may not import :mod:`mavaug.cli` (the layers
of pyproject.toml); :mod:`mavaug.config` does not import this module, so loading a config
needs no click.
"""

from __future__ import annotations

import math
import os

import click

#: the longest wait or timeout an option takes, s (one day: beyond it the clock calls overflow)
MAX_WAIT_S = 86400.0
#: the longest run an option asks for, s
MAX_DURATION_S = 1.0e7
#: characters of a value or path shown at most in a message
SHOWN_CHARS = 80


def distribution_version() -> str:
    """The installed "mavaug" distribution's version (both programs ship in it), or a plain
    word when run from a checkout that was never installed.

    Returns
    -------
    str
        The version, or ``unknown (not installed)``.
    """
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("mavaug")
    except PackageNotFoundError:
        return "unknown (not installed)"


def _shown(value) -> str:
    from mavaug.mavlink.codec.peer_text import printable
    return repr(value) if isinstance(value, float) else f"'{printable(str(value), SHOWN_CHARS)}'"


def _program(ctx) -> str:
    return ctx.find_root().info_name if ctx is not None else "error"


def _show(exc, file) -> None:
    text = f"{_program(exc.ctx)}: error: {exc.format_message()}"
    if file is None:
        click.echo(text, err=True)
    else:
        click.echo(text, file=file)


class OneLineUsageError(click.UsageError):
    """A usage error shown as one line, ``<program>: error: <message>``, exit status 2."""

    def show(self, file=None) -> None:
        """Print the error as one line (click's ``show``, without its usage block).

        Parameters
        ----------
        file : file object, optional
            Where to print; default stderr.
        """
        _show(self, file)


class OneLineBadParameter(click.BadParameter):
    """A bad option value shown as one line: ``<program>: error: Invalid value for '--x': ...``,
    exit status 2."""

    def show(self, file=None) -> None:
        """Print the error as one line (click's ``show``, without its usage block).

        Parameters
        ----------
        file : file object, optional
            Where to print; default stderr.
        """
        _show(self, file)


class OneLine:
    """Mixin for a click parameter type: its errors are :class:`OneLineBadParameter`."""

    def fail(self, message, param=None, ctx=None):
        """Refuse the value in one line (click's ``ParamType.fail``).

        Parameters
        ----------
        message : str
            What is wrong and what is allowed.
        param : click.Parameter, optional
            The option, named in the line.
        ctx : click.Context, optional
            The command's context.

        Raises
        ------
        OneLineBadParameter
            Always.
        """
        raise OneLineBadParameter(message, ctx=ctx, param=param)


class IntRange(OneLine, click.IntRange):
    """click's ``IntRange``, refusing in one line."""


class Path(OneLine, click.Path):
    """click's ``Path``, refusing in one line."""


class Choice(OneLine, click.Choice):
    """click's ``Choice``, refusing in one line."""


class FiniteFloat(OneLine, click.FloatRange):
    """A float option: finite, inside ``[lo, hi]`` (an end open with ``lo_open`` / ``hi_open``,
    absent with None).

    Parameters
    ----------
    lo, hi : float, optional
        The range; None leaves that end unbounded (the value must still be finite).
    lo_open, hi_open : bool
        Exclude that end.
    """

    name = "float"

    def __init__(self, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
                 hi_open: bool = False):
        super().__init__(min=lo, max=hi, min_open=lo_open, max_open=hi_open)

    @classmethod
    def within(cls, rng) -> FiniteFloat:
        """The type of an option that sets a parameter whose range is ``rng`` (a
        :class:`mavaug.mavlink.codec.params.Range`: ``lo``, ``hi``, ``lo_open``).

        Parameters
        ----------
        rng : Range
            The parameter's range.

        Returns
        -------
        FiniteFloat
            The type.
        """
        return cls(rng.lo, rng.hi, lo_open=rng.lo_open)

    def allowed(self) -> str:
        """The range in interval notation: ``[-100, 100]``, ``(0, 86400]``.

        Returns
        -------
        str
            The interval.
        """
        a = "-inf" if self.min is None else f"{self.min:g}"
        b = "inf" if self.max is None else f"{self.max:g}"
        left = "(" if self.min is None or self.min_open else "["
        right = ")" if self.max is None or self.max_open else "]"
        return f"{left}{a}, {b}{right}"

    def _refuse(self, value, why: str, param, ctx):
        self.fail(f"{_shown(value)} {why}; allowed: a finite number in {self.allowed()}",
                  param, ctx)

    def convert(self, value, param, ctx):
        """The option's value as a finite float in the range (click's ``convert``).

        Parameters
        ----------
        value : str or number
            What was given.
        param : click.Parameter or None
            The option.
        ctx : click.Context or None
            The command's context.

        Returns
        -------
        float
            The value.

        Raises
        ------
        OneLineBadParameter
            Not a number, not finite, or outside the range.
        """
        if isinstance(value, bool):
            self._refuse(value, "is not a number", param, ctx)
        if isinstance(value, (int, float)):
            x = float(value)
        else:
            try:
                x = float(str(value).strip())
            except (ValueError, OverflowError):
                self._refuse(value, "is not a number", param, ctx)
        if not math.isfinite(x):
            self._refuse(value, "is not a finite number", param, ctx)
        lo, hi = self.min, self.max
        if (lo is not None and (x < lo or (self.min_open and x == lo))) or (
                hi is not None and (x > hi or (self.max_open and x == hi))):
            self._refuse(value, "is out of range", param, ctx)
        return x


def wait_type(lo_open: bool = True) -> FiniteFloat:
    """A wait or timeout in seconds: (0, 1 day] (``lo_open=False``: [0, 1 day]).

    Parameters
    ----------
    lo_open : bool
        0 is refused.

    Returns
    -------
    FiniteFloat
        The type.
    """
    return FiniteFloat(0.0, MAX_WAIT_S, lo_open=lo_open)


def duration_type() -> FiniteFloat:
    """A run's duration in seconds: (0, 1e7].

    Returns
    -------
    FiniteFloat
        The type.
    """
    return FiniteFloat(0.0, MAX_DURATION_S, lo_open=True)


def refuse_path(option: str, path, why: str):
    """Refuse the output ``path`` of ``option`` because of ``why``: one line, exit status 2.

    Parameters
    ----------
    option : str
        The option (``--log``).
    path : str or path-like
        The path given.
    why : str
        Why it cannot be written.

    Raises
    ------
    OneLineUsageError
        Always.
    """
    raise OneLineUsageError(f"{option} {_shown(os.fspath(path))}: {why}",
                            ctx=click.get_current_context(silent=True))


def _reason(exc, path) -> str:
    """The reason of a :class:`~mavaug.mavlink.logs.fd_write.LogError` without its "cannot write log
    file <path>:" head (the caller names the option and the path itself)."""
    text = str(exc)
    head = f"cannot write log file {os.fspath(path)}: "
    return text[len(head):] if text.startswith(head) else text


def check_output(option: str, path) -> None:
    """Refuse now (one line, exit status 2) an output file ``path`` of ``option`` that could not
    be written: its directory missing or not writable, a directory, a full disk.

    The check is :func:`mavaug.mavlink.logs.tlog.check_writable`, which leaves the file created and
    empty, to be written by the run.

    Parameters
    ----------
    option : str
        The option, named in the line.
    path : str, path-like or None
        The path given (None: nothing to check).

    Raises
    ------
    OneLineUsageError
        The file cannot be written.
    """
    if path is None:
        return
    from mavaug.mavlink.logs.tlog import LogError, check_writable
    try:
        check_writable(path)
    except LogError as exc:
        refuse_path(option, path, "cannot write there: " + _reason(exc, path))


def check_output_dir(option: str, path) -> None:
    """Refuse now (one line, exit status 2) an output directory ``path`` of ``option`` that
    could not be written. It is created (with its parents) as the run would create it, and a
    probe file is written in it and removed.

    Parameters
    ----------
    option : str
        The option, named in the line.
    path : str, path-like or None
        The path given (None: nothing to check).

    Raises
    ------
    OneLineUsageError
        The directory cannot be made or written.
    """
    if path is None:
        return
    from mavaug.mavlink.logs.tlog import LogError, check_writable
    p = os.fspath(path)
    if os.path.lexists(p) and not os.path.isdir(p):
        refuse_path(option, path, "cannot write there: it is not a directory")
    try:
        os.makedirs(p, exist_ok=True)
    except OSError as exc:
        refuse_path(option, path, f"cannot create the directory: {exc.strerror}")
    probe = os.path.join(p, f".mavaug-probe-{os.getpid()}")
    try:
        check_writable(probe)
    except LogError as exc:
        refuse_path(option, path, "cannot write there: " + _reason(exc, probe))
    finally:
        try:
            os.unlink(probe)
        except OSError:
            pass
