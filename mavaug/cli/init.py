"""``mavaug init vehicle|scenario|law PATH``: a commented template from the installed package.

The templates are the bundled config files (:func:`mavaug.config.config_dir`, found in a wheel
as in a checkout), with a header naming where they came from; their own comments say what each
key means. The file written is read back through its schema before the command says so. An
existing PATH is never overwritten (one line, exit status 2).
"""

from __future__ import annotations

import os

import click

from mavaug.cli.options import config_errors, fail
from mavaug.config import cli_types

#: what each kind copies from the bundled configs/
TEMPLATES = {"vehicle": "vehicle.toml", "scenario": "paper-load.toml",
             "law": {"l1": "l1.toml", "mrac": "mrac.toml"}}


def template_text(kind: str, law: str = "l1") -> tuple[str, str]:
    """The template of ``kind`` (``vehicle``, ``scenario``, ``law``) and its source file name.

    A scenario's vehicle and law files are named as in configs/; a name that is not next to the
    written file is found in the bundled configs/ (:func:`mavaug.config.loader.resolve`).

    Parameters
    ----------
    kind : {"vehicle", "scenario", "law"}
        The template.
    law : str
        The law of a law template.

    Returns
    -------
    text : str
        The file's text with its header.
    source : str
        The bundled file it is made from.
    """
    from mavaug.config import config_dir
    name = TEMPLATES[kind][law] if kind == "law" else TEMPLATES[kind]
    body = (config_dir() / name).read_text(encoding="utf-8")
    version = cli_types.distribution_version()
    head = (f"# A {kind} file written by `mavaug init {kind}` (mavaug {version}) "
            f"from the bundled configs/{name}.\n"
            "# Edit the values; the comments below say what each key means. Check it with\n"
            f"# {_check_command(kind)}.\n#\n")
    return head + body, name


def _check_command(kind: str) -> str:
    return {"vehicle": "mavaug tune THIS_FILE (or sitl-plant --config THIS_FILE)",
            "scenario": "mavaug simulate THIS_FILE",
            "law": "mavaug connect URL --law-file THIS_FILE (its preflight checks it)"}[kind]


@click.command("init")
@click.argument("kind", type=cli_types.Choice(["vehicle", "scenario", "law"]))
@click.argument("path", type=cli_types.Path(dir_okay=False))
@click.option("--law", type=cli_types.Choice(["l1", "mrac"]), default="l1", show_default=True,
              help="For KIND law: which law's template.")
@config_errors
def init_cmd(kind, path, law):
    """Write a commented template of a vehicle, scenario or law file to PATH (never over an
    existing file), from the configs installed with mavaug."""
    from mavaug.config import load_law, load_scenario, load_vehicle
    if os.path.lexists(path):
        cli_types.refuse_path("PATH", path, "exists; mavaug init does not overwrite a file")
    text, name = template_text(kind, law)
    try:
        with open(path, "x", encoding="utf-8") as fh:
            fh.write(text)
    except OSError as exc:
        fail(f"PATH {path}: cannot write: {exc.strerror or exc}")
    {"vehicle": load_vehicle, "scenario": load_scenario, "law": load_law}[kind](path)
    click.echo(f"wrote {kind} template: {path} (from configs/{name})")
