"""The options and checks the command modules share: error exits (:func:`fail`,
:func:`config_errors`), the option types (:class:`LawChoice`, and :mod:`mavaug.config.cli_types`'
float, duration and output-path checks, taken from here), the progress bar, ``--signing-key``
and the MAVLink client. The study commands' ``--vehicle FILE`` / ``--law-file FILE`` are
:mod:`mavaug.cli.study_inputs`.

Exit codes: 0 done; 1 the vehicle or companion refused or did not acknowledge; 2 usage, config or
connection error (no heartbeat within the timeout, a port that cannot be bound). Errors in
configuration files end in one line naming the file, key, value and what is allowed, and exit
status 2; no traceback. So do a float option that is not finite or out of its range, and an
output path that could not be written (:mod:`mavaug.config.cli_types`, shared with sitl-plant),
both checked before any work starts.
"""

from __future__ import annotations

import functools
import sys

import click

from mavaug.config import ConfigError
from mavaug.config import cli_types
from mavaug.config.cli_types import (  # the command modules take them from here
    FiniteFloat,
    check_output,
    check_output_dir,
    duration_type,
    wait_type,
)
from mavaug.laws import law_names

__all__ = ["Bar", "FiniteFloat", "LawChoice", "check_output", "check_output_dir", "check_plot",
           "client", "config_errors", "duration_type", "fail", "signing_for", "signing_opt",
           "timeout_opt", "url_arg", "wait_type"]


def config_errors(fn):
    """Turn a ConfigError into one clear line and exit status 2.

    Parameters
    ----------
    fn : callable
        A command's function.

    Returns
    -------
    callable
        The wrapped function.
    """
    @functools.wraps(fn)
    def wrapper(*a, **kw):
        try:
            return fn(*a, **kw)
        except ConfigError as exc:
            click.echo(f"mavaug: configuration error: {exc}", err=True)
            sys.exit(2)
    return wrapper


def check_plot(option: str, path) -> None:
    """Refuse now (one line, exit status 2) a figure ``path`` that could not be written: as
    :func:`check_output`, and a file name extension matplotlib cannot write (``.png``, ``.pdf``,
    ``.svg`` ... ; none means PNG).

    Parameters
    ----------
    option : str
        The option, named in the line.
    path : str, path-like or None
        The figure's path (None: nothing to check).
    """
    if path is None:
        return
    import os
    ext = os.path.splitext(os.fspath(path))[1].lower().lstrip(".")
    if ext:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        known = FigureCanvasAgg.get_supported_filetypes()
        if ext not in known:
            cli_types.refuse_path(option, path, f"matplotlib cannot write a figure as .{ext[:20]}; "
                                  "allowed: " + ", ".join(f".{k}" for k in sorted(known)))
    check_output(option, path)


class Bar:
    """A click progress bar shown on stderr, only where a run takes more than a moment."""

    def __init__(self, total: int, label: str, show: bool = True):
        self.bar = click.progressbar(length=total, label=label, file=sys.stderr) if show else None

    def __enter__(self):
        if self.bar:
            self.bar.__enter__()
        return self

    def __call__(self, n: int = 1):
        if self.bar:
            self.bar.update(n)

    def __exit__(self, *exc):
        if self.bar:
            self.bar.__exit__(*exc)


class LawChoice(cli_types.Choice):
    """``--law``: the names in the law registry (:mod:`mavaug.laws.registry`).

    Read when the option is parsed or its help is shown, not when this module is imported, so a
    law registered later (by a plugin or a test) is offered and accepted too.

    Parameters
    ----------
    exclude : tuple of str
        Registered names not offered here (the demo flies an adaptive law against off).
    """

    def __init__(self, exclude: tuple[str, ...] = ()):
        self.exclude = tuple(exclude)
        super().__init__((), case_sensitive=True)

    @property
    def choices(self) -> tuple[str, ...]:
        return tuple(n for n in law_names() if n not in self.exclude)

    @choices.setter
    def choices(self, _value) -> None:
        # click.Choice.__init__ assigns the choices; the registry is the only source here
        pass


def fail(msg: str, code: int = 2):
    """Print ``mavaug: error: msg`` on stderr and exit with ``code``.

    Parameters
    ----------
    msg : str
        One line.
    code : int
        The exit status.
    """
    click.echo(f"mavaug: error: {msg}", err=True)
    sys.exit(code)


def _remember_key(ctx, _param, value):
    if value is not None:
        ctx.meta["mavaug_signing_key"] = value
    return value


#: ``--signing-key FILE`` on connect, inject *, engage, disengage (read by :func:`signing_for`)
signing_opt = click.option(
    "--signing-key", type=cli_types.Path(dir_okay=False), expose_value=False,
    callback=_remember_key,
    help="MAVLink 2 signing key file (32 raw bytes or 64 hex digits): sign what is sent and "
         "accept only frames signed with this key (docs/MAVLINK.md, Signing).")


def signing_for(identity, link_id: int = 0):
    """The Signing of ``--signing-key`` for ``identity`` (None without the option); a key file
    that is missing, unreadable, not a regular file or of the wrong size is a usage error (exit
    2), its content is never shown; a key file others may read gives a one-line warning.

    Parameters
    ----------
    identity : (int, int)
        The (system id, component id) that signs.
    link_id : int
        The link id in the signature.

    Returns
    -------
    Signing or None
        The signing state.
    """
    path = click.get_current_context().meta.get("mavaug_signing_key")
    if path is None:
        return None
    from mavaug.mavlink.codec.signing import RESERVED_IDENTITIES, SigningKeyError, from_key_file
    try:
        s = from_key_file(path, identity[0], identity[1], link_id=link_id,
                          reserved=RESERVED_IDENTITIES)
    except SigningKeyError as exc:
        fail(str(exc))
    for w in s.warnings:
        click.echo(f"mavaug: warning: {w}", err=True)
    return s


def client(url, timeout_s, who):
    """A ground-station client on ``url`` that has heard ``who``'s heartbeat (else exit 2).

    Parameters
    ----------
    url : str
        The connection string.
    timeout_s : float
        How long to wait for the heartbeat, s.
    who : (int, int)
        The (system id, component id) to hear.

    Returns
    -------
    GcsClient
        The connected client.
    """
    from mavaug.mavlink import codec
    from mavaug.mavlink.links.client import GcsClient, NoAnswer
    from mavaug.mavlink.links.base import LinkError
    try:
        c = GcsClient(url, signing=signing_for(codec.GCS))
    except LinkError as exc:
        fail(str(exc))
    try:
        c.wait_heartbeat(who, timeout_s)
    except NoAnswer as exc:
        c.close()
        fail(str(exc))
    return c


url_arg = click.argument("url")
_timeout_only = click.option("--timeout", "timeout_s", type=wait_type(), default=5.0,
                             show_default=True, help="Seconds to wait for answers.")


def timeout_opt(f):
    """--timeout and --signing-key: every command that talks to the vehicle or companion.

    Parameters
    ----------
    f : callable
        The command's function.

    Returns
    -------
    callable
        The function with both options.
    """
    return signing_opt(_timeout_only(f))
