"""``mavaug identify LOG``: the rate-loop model fitted from a flight log (docs/IDENTIFY.md).

Reads mavaug's own logs (the companion's tick CSV and .tlog, the vehicle's ``--csv``), PX4 ULog
and ArduPilot dataflash (:mod:`mavaug.flightlogs`), fits every axis (:mod:`mavaug.identify`),
and prints the model with its intervals or the reasons it refuses one. ``--out`` writes a vehicle
file, ``--plot`` the figure.

Exit codes: 0 a model on every axis; 1 an axis was refused (and ``--out`` was not written
unless ``--force``); 2 a bad option, an unreadable log or a bad vehicle file.
"""

from __future__ import annotations

import json
import math
import os
import sys

import click

from mavaug.cli.options import check_output, check_plot, config_errors, fail


def _limit_option(_ctx, _param, value):
    if value is None:
        return None
    parts = str(value).replace(" ", "").split(",")
    try:
        lim = tuple(float(p) for p in parts)
    except ValueError:
        lim = ()
    if len(lim) != 3 or not all(math.isfinite(x) and x > 0 for x in lim):
        from mavaug.config.cli_types import OneLineBadParameter
        raise OneLineBadParameter(f"{value!r}: allowed three finite numbers > 0 (N m), "
                                  "roll,pitch,yaw, e.g. 2,2,0.3")
    return lim


@click.command("identify")
@click.argument("log", type=click.Path(dir_okay=True))
@click.option("--out", "out_path", type=click.Path(dir_okay=False), default=None,
              help="Write a vehicle file (the schema of configs/vehicle.toml) with the fit.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Write the figure: held-out traces, and Bode and coherence for a chirp.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of the table.")
@click.option("--force", is_flag=True,
              help="Write --out even when an axis was refused (the file says so).")
@click.option("--torque-limit-nm", "torque_limit_nm", callback=_limit_option, default=None,
              metavar="R,P,Y",
              help="The vehicle's torque limit [N m]: normalises mavaug's CSVs (N m), and gives "
                   "the inertia for logs that do not carry it (PX4, ArduPilot).")
@click.option("--vehicle", "vehicle_path", default="vehicle",
              help="A vehicle file or a name in configs/ (default: vehicle, configs/vehicle.toml): "
                   "the template of --out, and the torque limit of a mavaug CSV when "
                   "--torque-limit-nm is not given.")
@config_errors
def identify_cmd(log, out_path, plot_path, as_json, force, torque_limit_nm, vehicle_path):
    """Fit d omega/dt = b G(s) u + a omega on each axis of LOG, or refuse with the reasons."""
    from mavaug.config import load_vehicle
    from mavaug.flightlogs import FlightLogError, read_flight_log
    from mavaug.identify import identify
    from mavaug.identify.output import fitted_vehicle, plot, text_table, vehicle_toml

    check_plot("--plot", plot_path)
    out_existed = out_path is not None and os.path.lexists(out_path)
    check_output("--out", out_path)
    template = load_vehicle(vehicle_path)
    vehicle_name = "configs/vehicle.toml" if vehicle_path == "vehicle" else vehicle_path
    lim = torque_limit_nm
    extra = []
    if lim is None and os.path.splitext(os.fspath(log))[1].lower() == ".csv":
        lim = tuple(template.torque_limit_nm)
        extra.append(f"a mavaug CSV logs N m, not the limit: normalised by the torque limit of "
                     f"{vehicle_name}, {', '.join(f'{x:g}' for x in lim)} N m (the inertia "
                     "does not depend on it; pass --torque-limit-nm for the vehicle's)")
    try:
        flight = read_flight_log(log, lim)
    except FlightLogError as exc:
        _drop(out_path, out_existed)
        fail(str(exc))
    ident = identify(flight)
    ident.notes[:0] = extra
    written = None
    refusal = None
    if out_path is not None:
        if not ident.ok and not force:
            bad = [f.axis for f in ident.axes if not f.ok]
            refusal = (f"not writing {out_path}: {', '.join(bad)} refused (the reasons above); "
                       "--force writes it anyway")
        else:
            try:
                veh = fitted_vehicle(ident, template, torque_limit_nm)
            except ValueError as exc:
                refusal = f"not writing {out_path}: {exc}"
            else:
                text = vehicle_toml(ident, veh, vehicle_name, forced=not ident.ok)
                with open(out_path, "w") as fh:
                    fh.write(text)
                load_vehicle(os.path.abspath(out_path))   # it reads back in the schema
                written = out_path
        if written is None:
            _drop(out_path, out_existed)
    if plot_path is not None:
        plot(ident, plot_path)
    if as_json:
        d = ident.as_dict()
        d["vehicle_file"] = written
        d["vehicle_file_refused"] = refusal
        d["plot"] = plot_path
        click.echo(json.dumps(d, indent=2))
    else:
        click.echo(text_table(ident))
        if written:
            click.echo(f"wrote {written}")
        if plot_path:
            click.echo(f"wrote {plot_path}")
    if refusal:
        click.echo(f"mavaug identify: {refusal}", err=True)
    sys.exit(0 if ident.ok and refusal is None else 1)


def _drop(path, existed: bool) -> None:
    """Remove the empty file the --out check created, when nothing was written to it."""
    if path is not None and not existed:
        try:
            os.unlink(path)
        except OSError:
            pass
