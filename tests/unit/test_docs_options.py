"""Every option that README.md, docs/ and the examples' READMEs name on a ``mavaug`` or
``sitl-plant`` command line is an option of that command's real ``--help``.

A command line is an inline code span or a line of a fenced block that holds ``mavaug SUB`` or
``sitl-plant``; its options are the ``--name`` tokens after the program, up to a shell separator
(``&&``, ``|``, ``;``, ``#``, ``&``). A group's subcommand is read from the next word (``mavaug
campaign report DIR``); ``mavaug campaign SPEC`` is the group's default, ``run``. The help texts
come from click's own ``--help`` output, so an option that is hidden or renamed fails here.
"""

from __future__ import annotations

import re
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from mavaug.cli import main
from sitl_plant.cli import main as plant_main

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[2]
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md"),
               *(ROOT / "examples").glob("*/README.md")])
PROGRAM = re.compile(r"(?:^|[\s/(])(mavaug|sitl-plant)(?=\s)")
SEPARATOR = re.compile(r"&&|\|\||(?<!\\)\|(?![a-z])|;|\s#|\s&(?:\s|$)")
OPTION = re.compile(r"(?<![\w-])(--[a-z][a-z0-9-]*)")
#: a group invoked without a subcommand name runs this one (``mavaug campaign SPEC``)
GROUP_DEFAULT = {"campaign": "run"}


def _command_lines(text: str):
    """The code spans and fenced-block lines of a markdown text."""
    fenced = False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        if fenced:
            yield line
        else:
            yield from re.findall(r"`([^`]+)`", line)


def _resolve(words: list[str]) -> tuple[list[str], click.Command] | None:
    """(path, command) of ``mavaug WORDS...``: the deepest command the words name."""
    cmd, path = main, []
    for w in words:
        if not isinstance(cmd, click.Group):
            break
        if w in cmd.commands:
            cmd, path = cmd.commands[w], path + [w]
        elif path and path[-1] in GROUP_DEFAULT:
            cmd, path = cmd.commands[GROUP_DEFAULT[path[-1]]], path + [GROUP_DEFAULT[path[-1]]]
            break
        else:
            return None
    if isinstance(cmd, click.Group):
        if path and path[-1] in GROUP_DEFAULT:
            return path + [GROUP_DEFAULT[path[-1]]], cmd.commands[GROUP_DEFAULT[path[-1]]]
        return None
    return path, cmd


def named_options():
    """(doc, program, command path, option) for every option the docs name on a command line."""
    for doc in DOCS:
        for span in _command_lines(doc.read_text(encoding="utf-8")):
            for m in PROGRAM.finditer(span):
                rest = SEPARATOR.split(span[m.end():])[0]
                nxt = PROGRAM.search(rest)
                rest = rest[:nxt.start()] if nxt else rest
                if m.group(1) == "sitl-plant":
                    path = ["<sitl-plant>"]
                else:
                    words = [w for w in rest.split() if re.fullmatch(r"[a-z][a-z-]*", w)]
                    found = _resolve(words)
                    if found is None:
                        continue
                    path = found[0]
                for opt in OPTION.findall(rest):
                    yield doc.relative_to(ROOT).as_posix(), tuple(path), opt


def _help(path: tuple[str, ...]) -> str:
    if path == ("<sitl-plant>",):
        return CliRunner().invoke(plant_main, ["--help"]).output
    return CliRunner().invoke(main, [*path, "--help"]).output


def test_the_docs_name_enough_command_lines_to_mean_something():
    found = list(named_options())
    commands = {p for _, p, _ in found}
    assert len(found) > 80 and len(commands) > 12, (len(found), sorted(commands))


def test_every_option_the_docs_name_is_in_its_commands_help():
    helps: dict[tuple[str, ...], set[str]] = {}
    missing = []
    for doc, path, opt in named_options():
        if path not in helps:
            out = _help(path)
            assert "Usage:" in out, (path, out)
            helps[path] = set(OPTION.findall(out))
        if opt not in helps[path]:
            missing.append(f"{doc}: {' '.join(path) or 'mavaug'} {opt}")
    assert sorted(set(missing)) == []


def test_a_renamed_option_would_be_caught():
    """The check itself: an option no command has is reported against the command it follows."""
    span = "mavaug simulate paper-load --law l1 --no-such-option"
    m = PROGRAM.search(span)
    rest = span[m.end():]
    path, _ = _resolve([w for w in rest.split() if re.fullmatch(r"[a-z][a-z-]*", w)])
    out = set(OPTION.findall(_help(tuple(path))))
    assert path == ["simulate"] and "--law" in out and "--no-such-option" not in out
