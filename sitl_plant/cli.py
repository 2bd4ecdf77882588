"""``sitl-plant``: the bundled SITL multirotor as a MAVLink vehicle over UDP, TCP or a serial line.

    sitl-plant [--config F] [--scenario F] [--out URL ...] [--lockstep | --realtime]
               [--duration S] [--log F.tlog] [--csv F.csv] [--wait-companion S]
               [--signing-key KEY]

Defaults follow PX4's habit: ``--out udpout:127.0.0.1:14540`` (companion) and
``--out udpout:127.0.0.1:14550`` (ground station). ``--out udp:HOST:PORT`` binds a port and
answers whoever is heard there (handy for ``mavaug inject ... udpout:HOST:PORT``).
``--out tcpin:127.0.0.1:5760`` listens for TCP clients; ``--out pty:921600`` makes a
pseudo-terminal pair, prints the device the companion opens as its serial port, and paces the
vehicle's writes to 921600 baud (docs/INTEGRATION.md, Links). The wire
contract and the parameter names are in :mod:`sitl_plant.endpoint`.

Bad input ends in one line on stderr and exit status 2 before the vehicle starts: a float option
that is not finite or out of its range (the shared :class:`~mavaug.config.cli_types.FiniteFloat`),
an output file (``--log``, ``--csv``, ``--stats-json``) that could not be written, a bad config.
"""

from __future__ import annotations

import json
import sys

import click

from mavaug.config import cli_types

DEFAULT_OUTS = ("udpout:127.0.0.1:14540", "udpout:127.0.0.1:14550")


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(cli_types.distribution_version(), "--version", prog_name="sitl-plant")
@click.option("--config", "config_path", type=cli_types.Path(dir_okay=False),
              help="Vehicle TOML (default: the scenario's vehicle, else configs/vehicle.toml).")
@click.option("--scenario", "scenario_name",
              help="Scenario name in configs/ or TOML path (reference and timed events).")
@click.option("--out", "outs", multiple=True, metavar="URL",
              help="udpout:HOST:PORT, udp:HOST:PORT, tcpin:[HOST:]PORT (listen), tcp:HOST:PORT, "
                   "serial:DEVICE[:BAUD], or pty:[BAUD] (a pseudo-terminal, writes paced to "
                   "BAUD/10 bytes/s, default 921600; its device is printed); repeatable. "
                   f"Default: {' '.join(DEFAULT_OUTS)}.")
@click.option("--lockstep/--realtime", default=False,
              help="Lockstep: the plant owns time and waits for the companion's u_a each tick "
                   "(deterministic, faster than real time). Default: real time.")
@click.option("--duration", "duration_s", type=cli_types.duration_type(), default=None,
              help="Vehicle seconds to run (default: the scenario's duration, else forever).")
@click.option("--log", "tlog_path", type=cli_types.Path(),
              help="Write every frame sent and received to this .tlog.")
@click.option("--csv", "csv_path", type=cli_types.Path(),
              help="Write one row per tick (true attitude, reference, u_b, u_a, u_cmd).")
@click.option("--wait-companion", "wait_s", type=cli_types.wait_type(lo_open=False), default=0.0,
              show_default=True,
              help="Before tick 0, wait this many wall seconds for a companion heartbeat.")
@click.option("--ua-timeout", "ua_timeout_s", type=cli_types.wait_type(), default=0.02,
              show_default=True,
              help="Real time: drop u_a older than this (vehicle s).")
@click.option("--lockstep-timeout", "ls_timeout_s", type=cli_types.wait_type(), default=0.5,
              show_default=True,
              help="Lockstep: bounded wait for each tick's u_a (wall s).")
@click.option("--stats-json", "stats_path", type=cli_types.Path(dir_okay=False),
              help="Write the run's counters as JSON here at exit.")
@click.option("--can", "can_spec", metavar="IFACE[:CHANNEL]",
              help="Put the motors on a DroneCAN bus (python-can interface: virtual, "
                   "udp_multicast, socketcan): RawCommand from the FC node, esc.Status and a "
                   "thr_offset_pct (d) parameter from four ESC nodes.")
@click.option("--signing-key", "key_path", type=cli_types.Path(dir_okay=False),
              help="MAVLink 2 signing key file (32 raw bytes or 64 hex digits): sign every "
              "frame, and accept only frames signed with this key (docs/MAVLINK.md).")
@click.option("--quiet", is_flag=True, help="Only errors and the final summary.")
def main(config_path, scenario_name, outs, lockstep, duration_s, tlog_path, csv_path, wait_s,
         ua_timeout_s, ls_timeout_s, stats_path, can_spec, key_path, quiet):
    """Run the SITL plant and serve it over MAVLink 2 (sysid 1, compid 1)."""
    from sitl_plant.endpoint import PlantEndpoint
    from sitl_plant.session import EndpointConfig
    from sitl_plant.sim import Plant

    scenario, vehicle = _vehicle(config_path, scenario_name)
    if duration_s is None and scenario is not None:
        duration_s = scenario.config.duration_s
    cli_types.check_output("--stats-json", stats_path)  # written at exit: checked before the run
    cli_types.check_output("--log", tlog_path)
    cli_types.check_output("--csv", csv_path)
    signing = _signing(key_path) if key_path else None
    links = _open_links(outs or DEFAULT_OUTS)
    tlog, csv = _open_logs(tlog_path, csv_path, PlantEndpoint.CSV_COLUMNS)
    plant = Plant(vehicle, scenario.config if scenario else None)
    can_bus = _can_bus(plant, can_spec) if can_spec else None
    cfg = EndpointConfig(lockstep=lockstep, duration_s=duration_s, ua_timeout_s=ua_timeout_s,
                         lockstep_timeout_s=ls_timeout_s, wait_companion_s=wait_s)
    log = (lambda s: None) if quiet else (lambda s: click.echo(s, err=True))
    ep = PlantEndpoint(plant, links, cfg, tlog=tlog, csv=csv, log=log, can_bus=can_bus,
                       signing=signing)
    ep.install_signal_handlers()
    mode = "lockstep" if lockstep else "realtime"
    log(f"sitl-plant: {mode}, {1.0 / plant.dt_s:g} Hz control, {vehicle.mode} mode, "
        f"scenario {scenario.config.name if scenario else '-'}, duration "
        f"{'forever' if duration_s is None else f'{duration_s:g} s'}; links: "
        + ", ".join(f"{ln.url} (local {ln.local_address[0]}:{ln.local_address[1]})"
                    for ln in links))
    try:
        ep.run()
    finally:
        _close(tlog, csv, links, can_bus, signing)
    click.echo(ep.summary(), err=True)
    if stats_path:
        d = ep.stats.as_dict()
        if signing is not None:
            d["signing"] = signing.stats()
        with open(stats_path, "w") as fh:
            json.dump(d, fh)
    sys.exit(0)


def _fail(msg: str):
    """Bad input: one line on stderr, exit status 2."""
    click.echo(f"sitl-plant: error: {msg}", err=True)
    sys.exit(2)


def _vehicle(config_path, scenario_name):
    """The scenario (or None) and the vehicle of ``--config`` / ``--scenario`` (the scenario's
    vehicle overrides applied to ``--config``; else the scenario's, else configs/vehicle.toml)."""
    from mavaug.config import ConfigError, load_scenario, load_vehicle
    try:
        scenario = load_scenario(scenario_name) if scenario_name else None
        if config_path:
            vehicle = load_vehicle(config_path,
                                   scenario.config.vehicle_overrides if scenario else None)
        else:
            vehicle = scenario.vehicle if scenario else load_vehicle("vehicle")
    except ConfigError as exc:
        _fail(str(exc))
    return scenario, vehicle


def _signing(key_path):
    """The plant's signing of ``--signing-key`` (link 0); its warnings on stderr."""
    from mavaug.mavlink import codec
    from mavaug.mavlink.codec.signing import RESERVED_IDENTITIES, SigningKeyError, from_key_file
    try:
        signing = from_key_file(key_path, *codec.PLANT, link_id=0, reserved=RESERVED_IDENTITIES)
    except SigningKeyError as exc:
        _fail(str(exc))
    for w in signing.warnings:
        click.echo(f"sitl-plant: warning: {w}", err=True)
    return signing


def _open_links(urls) -> list:
    """The ``--out`` links, opened (all closed again if one fails); a pty's device printed."""
    from mavaug.mavlink.links.base import LinkError
    from mavaug.mavlink.links.connect import open_link
    links = []
    try:
        for url in urls:
            links.append(open_link(url))
    except LinkError as exc:
        for ln in links:
            ln.close()
        _fail(str(exc))
    for ln in links:  # even with --quiet: the companion needs the device to open
        if ln.endpoint.scheme == "pty":
            click.echo(f"sitl-plant: pty {ln.slave_path} ({ln.baud} baud): connect with "
                       f"serial:{ln.slave_path}:{ln.baud}", err=True)
    return links


def _open_logs(tlog_path, csv_path, csv_columns):
    """The ``--log`` and ``--csv`` writers (each None when not asked for)."""
    from mavaug.mavlink.logs.tlog import CsvWriter, LogError, TlogWriter
    tlog = csv = None

    def log_failed(msg):  # even with --quiet: the run goes on without that log
        click.echo(f"sitl-plant: {msg}", err=True)

    try:
        if tlog_path:
            tlog = TlogWriter(tlog_path, on_error=log_failed)
        if csv_path:
            csv = CsvWriter(csv_path, csv_columns, on_error=log_failed)
    except LogError as exc:
        _fail(str(exc))
    return tlog, csv


def _can_bus(plant, can_spec: str):
    """The motors on the DroneCAN bus of ``--can``."""
    from mavaug.can import CanIfaceError
    from sitl_plant.can_bus import CanEscBus
    try:
        return CanEscBus(plant, can_spec)
    except (CanIfaceError, OSError) as exc:
        _fail(f"--can {can_spec!r}: {exc}")


def _close(tlog, csv, links, can_bus, signing) -> None:
    """At exit: the logs (a log's error reported), the links, the CAN bus, the signing."""
    for w in (tlog, csv):
        if w is not None:
            w.close()
            if w.error:
                click.echo(f"sitl-plant: log error: {w.error} ({w.dropped} records dropped)",
                           err=True)
    for ln in links:
        ln.close()
    if can_bus is not None:
        can_bus.close()
    if signing is not None:
        signing.close()


if __name__ == "__main__":
    main(prog_name="sitl-plant")  # as the console script, also under python -m
