"""The study commands' inputs: ``--vehicle FILE`` and ``--law-file FILE`` (:func:`study_inputs`),
the scenario and the law they make (:func:`study_scenario`, :func:`study_law`,
:func:`study_law_file`) and how a study's output names them (:func:`study_inputs_json`,
:func:`study_label`). A file that does not load or fit ends in one line and exit status 2
(:mod:`mavaug.cli.options`).
"""

from __future__ import annotations

import click

from mavaug.cli.options import fail

__all__ = ["LAW_FILE_HELP", "VEHICLE_HELP", "file_law", "study_inputs", "study_inputs_json",
           "study_inputs_with", "study_label", "study_law", "study_law_file", "study_scenario"]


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
        :func:`mavaug.cli.options.config_errors` it exits 2).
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
