"""``mavaug tune VEHICLE.toml``: a law fitted to one vehicle and checked (mavaug/analysis/tune.py).

The vocabulary of the study commands: ``--vehicle FILE`` is the same as the VEHICLE argument,
``--law-file FILE`` the law file the grid starts from (--law defaults to its kind).

Exit codes: 0 a law was chosen (and ``--out`` written); 1 no candidate passes every check;
2 a bad option or vehicle file.
"""

from __future__ import annotations

import json
import math
import sys

import click

from mavaug.cli.options import check_output, check_plot, config_errors, fail
from mavaug.cli.study_inputs import file_law, study_inputs_with


def _grid_option(_ctx, _param, value):
    if value is None:
        return None
    try:
        grid = tuple(float(p) for p in str(value).replace(" ", "").split(","))
    except ValueError:
        grid = ()
    if not grid or not all(math.isfinite(x) and 0.0 < x <= 100.0 for x in grid):
        from mavaug.config.cli_types import OneLineBadParameter
        raise OneLineBadParameter(f"{value!r}: allowed a comma-separated list of numbers in "
                                  "(0, 100], multiples of the shipped knob, e.g. 0.5,1,1.5")
    return tuple(sorted(set(grid)))


def _vehicle(vehicle, vehicle_path) -> str:
    """The vehicle file of VEHICLE or --vehicle (the same file if both; else one line, exit 2)."""
    from mavaug.config import resolve
    if vehicle is None and vehicle_path is None:
        fail("mavaug tune needs a vehicle file: VEHICLE or --vehicle FILE")
    if vehicle is not None and vehicle_path is not None and \
            resolve(vehicle).absolute() != resolve(vehicle_path).absolute():
        fail(f"VEHICLE {vehicle} and --vehicle {vehicle_path} name different files: give one")
    return vehicle if vehicle is not None else vehicle_path


@click.command("tune")
@click.argument("vehicle", required=False)
@click.option("--law", type=click.Choice(["l1", "mrac"]), default="l1", show_default=True,
              help="The law to tune (with --law-file: that file's kind unless given).")
@click.option("--out", "out_path", type=click.Path(dir_okay=False), default=None,
              help="Write the chosen law file (the one it started from with the knob set, and "
                   "a header with the checks).")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Write the trade-off figure: delay margin and error cut against the knob.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of the table.")
@click.option("--workers", type=click.IntRange(1, 64), default=2, show_default=True,
              help="Processes for the grid.")
@click.option("--grid", callback=_grid_option, default=None, metavar="X,X,...",
              help="The candidates as multiples of the law file's knob (default "
                   "0.25,0.35,0.5,0.7,0.85,1,1.2,1.5,2).")
@study_inputs_with(vehicle_help="The vehicle file, as VEHICLE (give one, or both the same).",
                   law_file_help="The law file the candidates start from (default the shipped "
                                 "configs/<law>.toml); --law defaults to its [law] kind.")
@click.pass_context
@config_errors
def tune_cmd(ctx, vehicle, law, out_path, plot_path, as_json, workers, grid, vehicle_path,
             law_file_path):
    """Choose the law's gain for VEHICLE (a 3-DOF vehicle file, e.g. from mavaug identify
    --out; or --vehicle FILE): the strongest candidate that passes the preflight (the discrete
    adaptation at the tick; L1: the certificate) and keeps 2/3 of the baseline's delay margin.
    The candidates start from --law-file (default the shipped configs/<law>.toml)."""
    from mavaug.analysis.tune import format_table, law_file_text, plot, tune

    vehicle = _vehicle(vehicle, vehicle_path)
    if law_file_path is not None:
        from mavaug.config import load_law, resolve
        law = file_law(ctx, law, load_law(law_file_path).law.kind,
                       resolve(law_file_path).absolute())
    check_output("--out", out_path)
    check_plot("--plot", plot_path)
    from mavaug.analysis.tune import GRID
    t = tune(vehicle, law, workers=workers, grid=grid or GRID, law_file=law_file_path)
    if as_json:
        click.echo(json.dumps(t.as_dict(), indent=2))
    else:
        click.echo(format_table(t))
    if plot_path:
        plot(t, plot_path)
    if t.chosen is None:
        sys.exit(1)
    if out_path:
        with open(out_path, "w") as fh:
            fh.write(law_file_text(t))
        if not as_json:
            click.echo(f"  wrote {out_path}: fly it with mavaug connect URL --law-file "
                       f"{out_path} --config {vehicle}")
