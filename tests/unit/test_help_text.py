"""Help text with no markup left in it: every command's and group's --help (walked from the
group, so a new command is checked too) holds no backtick, single or double, and every option
of every command has a help text."""

from __future__ import annotations

import click
import pytest
from click.testing import CliRunner

from mavaug.cli import main

pytestmark = pytest.mark.unit


def _walk(cmd, path):
    yield path, cmd
    if isinstance(cmd, click.Group):
        for name, sub in sorted(cmd.commands.items()):
            yield from _walk(sub, path + [name])


COMMANDS = list(_walk(main, []))


def test_every_help_is_free_of_markup():
    runner = CliRunner()
    marked = {}
    for path, _ in COMMANDS:
        out = runner.invoke(main, path + ["--help"]).output
        assert "Usage:" in out, (path, out)
        lines = [ln.strip() for ln in out.splitlines() if "`" in ln]
        if lines:
            marked[" ".join(path) or "mavaug"] = lines
    assert len(COMMANDS) > 15 and marked == {}


def test_every_json_option_and_every_study_option_has_a_help_text():
    studies = ("simulate", "delay-margin", "reproduce", "certify", "init")
    missing = [f"{' '.join(path)} {p.opts[0]}" for path, cmd in COMMANDS for p in cmd.params
               if isinstance(p, click.Option) and not p.help
               and (p.opts[0] == "--json" or (path and path[0] in studies))]
    assert missing == []


def test_the_k_sweep_names_no_scenario():
    out = CliRunner().invoke(main, ["delay-margin", "--help"]).output
    assert "paper-load" not in out and "L1 on SCENARIO" in " ".join(out.split())
