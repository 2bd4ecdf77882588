"""``mavaug demo``: paper-load over MAVLink in lockstep against a SITL subprocess.

The study itself is :mod:`mavaug.demo`; this module parses, calls it and prints.
"""

from __future__ import annotations

import click

from mavaug.cli.options import LawChoice, check_plot, fail
from mavaug.config import cli_types
from mavaug.laws import DEFAULT_LAW, OFF_LAW


@click.command("demo")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
@click.option("--plot", "plot_path", type=cli_types.Path(dir_okay=False), help="Write the figure.")
@click.option("--scenario", default="paper-load", show_default=True)
@click.option("--law", type=LawChoice(exclude=(OFF_LAW,)), default=DEFAULT_LAW,
              show_default=True)
def demo_cmd(as_json, plot_path, scenario, law):
    """Start the SITL as a subprocess and fly paper-load over MAVLink in lockstep, first with the
    adaptation off, then with L1; print the table and write the figure."""
    from mavaug.config import ConfigError
    from mavaug.demo import DemoError, format_table, run_demo
    check_plot("--plot", plot_path)  # before both runs, not after them
    try:
        res = run_demo(scenario, law=law, plot_path=plot_path,
                       progress=None if as_json else (lambda s: click.echo(s, err=True)))
    except ConfigError as exc:  # a bad scenario or law file: exit 2, as for every command
        fail(str(exc))
    except DemoError as exc:
        fail(str(exc), 1)
    if as_json:
        import json
        click.echo(json.dumps(res, indent=2))
    else:
        click.echo(format_table(res))
        if plot_path:
            click.echo(f"figure: {plot_path}")
