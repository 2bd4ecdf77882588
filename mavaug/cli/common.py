"""What several command modules share: error exits, the progress bar, signing and the client,
and the study commands' inputs (``--vehicle FILE``, ``--law-file FILE``: :func:`study_inputs`).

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
           "client", "config_errors", "duration_type", "fail", "file_law", "signing_for",
           "signing_opt", "study_inputs", "study_inputs_json", "study_inputs_with", "study_label",
           "study_law", "study_law_file", "study_scenario", "timeout_opt", "url_arg", "wait_type"]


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


# --------------------------------------------------------------------------------------------
# the study commands' inputs: --vehicle FILE, --law-file FILE

VEHICLE_HELP = ("Vehicle TOML flown in place of the scenario's vehicle file (a path, or a name "
                "in configs/ such as vehicles/quad-450); the scenario's vehicle_overrides still "
                "apply to the true vehicle, the law's nominal model is the file alone.")
LAW_FILE_HELP = ("Law TOML flown in place of the scenario's file for the law of its [law] kind "
                 "(l1_law, mrac_law); --law defaults to that kind, and --law off flies the "
                 "baseline.")


def study_inputs_with(vehicle_help: str = VEHICLE_HELP, law_file_help: str = LAW_FILE_HELP):
    """:func:`study_inputs` with a command's own help texts (the options' names stay).

    Parameters
    ----------
    vehicle_help, law_file_help : str
        The options' help texts.

    Returns
    -------
    callable
        The decorator.
    """
    def deco(f):
        f = click.option("--law-file", "law_file_path", metavar="FILE", help=law_file_help)(f)
        return click.option("--vehicle", "vehicle_path", metavar="FILE", help=vehicle_help)(f)
    return deco


def study_inputs(f):
    """``--vehicle FILE`` and ``--law-file FILE`` on a study command (passed as
    ``vehicle_path`` and ``law_file_path``; load with :func:`study_scenario`, then
    :func:`study_law`).

    Parameters
    ----------
    f : callable
        The command's function.

    Returns
    -------
    callable
        The function with both options.
    """
    return study_inputs_with()(f)


def study_scenario(scenario, vehicle_path=None, law_file_path=None):
    """The scenario a study flies: ``scenario`` with ``--vehicle`` and ``--law-file`` in place
    of its own files (:func:`mavaug.config.scenario_source`; paths absolute, so a worker that
    reloads ``sc.source`` flies the same).

    Parameters
    ----------
    scenario : str
        A scenario name in configs/ or a TOML path.
    vehicle_path, law_file_path : str, optional
        The options' values (None: the scenario's own files).

    Returns
    -------
    mavaug.config.Scenario

    Raises
    ------
    mavaug.config.ConfigError
        A file is missing or does not load, or does not fit the scenario (one line; under
        :func:`config_errors` it exits 2).
    """
    from mavaug.config import load_scenario, scenario_source
    return load_scenario(scenario_source(scenario, vehicle_path, law_file_path))


def _law_files(sc) -> tuple:
    return sc.source.law_files if sc.source is not None else ()


def study_law(ctx, law: str, sc, param: str = "law") -> str:
    """The law a study flies: ``--law`` as given, or the ``--law-file``'s kind when ``--law`` was
    left at its default.

    ``--law`` given and not the file's kind (nor ``off``, the baseline alone) is refused with
    one line naming both (exit 2); so is a file whose kind the command's ``--law`` does not
    offer.

    Parameters
    ----------
    ctx : click.Context
        The command's context (whether ``--law`` was given: ``ctx.get_parameter_source``).
    law : str
        ``--law``'s value.
    sc : mavaug.config.Scenario
        From :func:`study_scenario`.
    param : str
        The name of the command's law parameter.

    Returns
    -------
    str
        The law's name.
    """
    files = _law_files(sc)
    if not files:
        return law
    return file_law(ctx, law, files[0][0], files[0][1], param)


def file_law(ctx, law: str, kind: str, path, param: str = "law") -> str:
    """The law beside a law file of ``[law] kind`` = ``kind`` at ``path``: ``law`` when
    ``--law`` was given (refused unless it is ``kind`` or ``off``: one line, exit 2), else
    ``kind`` (refused when the command's ``--law`` does not offer it).

    Parameters
    ----------
    ctx : click.Context
        The command's context.
    law : str
        ``--law``'s value.
    kind : str
        The law file's ``[law] kind``.
    path : str or Path
        The law file, named in a refusal.
    param : str
        The name of the command's law parameter.

    Returns
    -------
    str
        The law's name.
    """
    from click.core import ParameterSource

    from mavaug.laws import OFF_LAW
    given = ctx.get_parameter_source(param) not in (ParameterSource.DEFAULT,
                                                    ParameterSource.DEFAULT_MAP, None)
    if given and law not in (kind, OFF_LAW):
        fail(f"--law {law} and --law-file {path} ([law] kind = {kind!r}) disagree: give "
             f"--law {kind}, --law {OFF_LAW} (the baseline alone) or no --law")
    if given:
        return law
    opt = next((p for p in ctx.command.params if p.name == param), None)
    allowed = tuple(getattr(getattr(opt, "type", None), "choices", None) or ())
    if allowed and kind not in allowed:
        fail(f"--law-file {path}: [law] kind = {kind!r}; this command flies " +
             ", ".join(repr(a) for a in allowed))
    return kind


def study_law_file(law: str, sc):
    """The law file a study flies for ``law`` on ``sc``: the scenario's (``--law-file`` in
    place), and with ``--law off`` beside a law file that file's augmenter with the law switched
    off (as connect does: :func:`mavaug.config.as_off`).

    Parameters
    ----------
    law : str
        The law flown (:func:`study_law`).
    sc : mavaug.config.Scenario
        From :func:`study_scenario`.

    Returns
    -------
    LawFile
        The law and augmenter settings.
    """
    from mavaug.config import as_off, law_for
    from mavaug.laws import OFF_LAW
    files = _law_files(sc)
    if law == OFF_LAW and files and files[0][0] != OFF_LAW:
        return as_off(law_for(files[0][0], sc))
    return law_for(law, sc)


def study_inputs_json(sc) -> dict:
    """``{"inputs": ...}`` for a study's JSON: the files that replaced ``sc``'s own (``{}`` when
    none, so the output without ``--vehicle`` and ``--law-file`` is unchanged).

    Parameters
    ----------
    sc : mavaug.config.Scenario
        From :func:`study_scenario`.

    Returns
    -------
    dict
        The key to merge into the JSON.
    """
    return {"inputs": sc.source.inputs()} if sc.source and sc.source.replaced else {}


def study_label(sc) -> str:
    """``sc``'s name, and the files that replaced its own: ``paper-load, vehicle
    quad-450.toml``.

    Parameters
    ----------
    sc : mavaug.config.Scenario
        From :func:`study_scenario`.

    Returns
    -------
    str
        The label.
    """
    extra = sc.source.label() if sc.source is not None else ""
    return f"{sc.config.name}, {extra}" if extra else sc.config.name
