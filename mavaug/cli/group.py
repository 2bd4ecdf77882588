"""The ``mavaug`` click group itself: the name, ``--version`` and the top-level help.

The commands are attached to :data:`main` in :mod:`mavaug.cli` (``main.add_command``); nothing
here imports them, so every command module may import this one.
"""

from __future__ import annotations

import click

from mavaug.config.cli_types import distribution_version


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(distribution_version(), "--version", prog_name="mavaug")
def main():
    """Adaptive (L1 / observer-based MRAC) augmentation of a multirotor attitude controller.

    In-process studies: simulate, delay-margin, reproduce. Over MAVLink against the bundled
    SITL (sitl-plant): connect, inject, engage, disengage, demo.
    """
