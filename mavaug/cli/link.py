"""The companion commands of the ``mavaug`` CLI: connect, engage, disengage.

Parsing and one call each; the work is in :mod:`mavaug.companion` and
:mod:`mavaug.mavlink.links.client`. Exit codes as in :mod:`mavaug.cli.options`.
"""

from __future__ import annotations

import signal
import sys

import click

from mavaug.cli.options import (LawChoice, check_output, client, duration_type, fail, signing_for,
                                signing_opt, timeout_opt, url_arg, wait_type)
from mavaug.config import cli_types
from mavaug.laws import DEFAULT_LAW, OFF_LAW


def _load_config(config_path, law: str, law_file_path):
    """(vehicle, law_file) from a scenario or vehicle TOML (default configs/vehicle.toml)."""
    from mavaug.config import (
        ConfigError,
        as_off,
        law_for,
        load_law,
        load_scenario_or_vehicle,
        load_vehicle,
    )
    try:
        scenario = None
        if config_path:
            scenario, vehicle = load_scenario_or_vehicle(config_path)
        else:
            vehicle = load_vehicle("vehicle")
        if law_file_path:
            lf = load_law(law_file_path)
            if law == OFF_LAW:
                lf = as_off(lf)
        else:
            lf = law_for(law, scenario)
    except ConfigError as exc:
        fail(str(exc))
    return vehicle, lf


@click.command("connect")
@click.argument("url")
@click.option("--law", type=LawChoice(), default=DEFAULT_LAW, show_default=True)
@click.option("--config", "config_path", help="Scenario or vehicle TOML the law is built for "
              "(default configs/vehicle.toml).")
@click.option("--law-file", "law_file_path", help="Law TOML (default: the scenario's, else "
              "configs/<law>.toml).")
@click.option("--log", "tlog_path", type=cli_types.Path(), help="Write a .tlog.")
@click.option("--csv", "csv_path", type=cli_types.Path(), help="One row per tick.")
@click.option("--duration", "duration_s", type=duration_type(),
              help="Wall seconds to run (default: until Ctrl-C).")
@click.option("--disengaged", is_flag=True, help="Start with the adaptive layer off "
              "(engage later with mavaug engage).")
@click.option("--heartbeat-timeout", "hb_timeout_s", type=wait_type(), default=10.0,
              show_default=True, help="Seconds to wait for the vehicle.")
@click.option("--status-period", type=wait_type(), default=1.0, show_default=True,
              help="Seconds between status lines.")
@click.option("--vehicle-timeout", "vehicle_timeout_s", type=wait_type(), default=10.0,
              show_default=True, help="Exit (status 3) once no tick has come from the vehicle "
              "for this many seconds.")
@click.option("--quiet", is_flag=True, help="No status lines.")
@click.option("--force", is_flag=True, help="Fly a law the preflight check refuses (its "
              "discrete adaptation unstable at the tick, or the L1 certificate not holding).")
@click.option("--baud", type=cli_types.IntRange(1200, 20_000_000), default=None,
              help="A serial link's baud when URL is a plain device path (default 921600).")
@signing_opt
@click.option("--can", "can_spec", metavar="IFACE[:CHANNEL]",
              help="Also listen to the ESCs' DroneCAN esc.Status on this python-can interface "
                   "(virtual, udp_multicast, socketcan) and estimate each motor's d_hat.")
def connect_cmd(url, law, config_path, law_file_path, tlog_path, csv_path, duration_s,
                disengaged, hb_timeout_s, status_period, vehicle_timeout_s, quiet, force, baud,
                can_spec):
    """Run the adaptive augmentation against the vehicle at URL: udp:HOST:PORT binds and
    answers the vehicle; udpout:HOST:PORT sends to it; tcp:HOST:PORT connects (and
    reconnects); tcpin:[HOST:]PORT listens; serial:DEVICE[:BAUD] or a device path with
    --baud opens a serial port (docs/INTEGRATION.md, Links).

    Exit status: 0 at the vehicle's end of run or a stop; 2 for bad input, no vehicle, a law
    the preflight refuses, or another companion holding the vehicle (one line, never
    engaged); 3 once the vehicle is gone (--vehicle-timeout)."""
    from mavaug.companion import Companion
    from mavaug.mavlink import codec
    from mavaug.mavlink.logs.tlog import LogError

    vehicle, lf = _load_config(config_path, law, law_file_path)
    check_output("--log", tlog_path)  # before the link is bound
    check_output("--csv", csv_path)
    signing = signing_for(codec.COMPANION)
    link, esc = _open(url, baud, can_spec, vehicle)
    try:
        comp = Companion(link, lf, vehicle, engaged=not disengaged, tlog_path=tlog_path,
                         csv_path=csv_path, status_period_s=status_period, quiet=quiet,
                         esc_listener=esc, signing=signing,
                         law_check=None if force or lf.law.kind == OFF_LAW else _law_check)
    except LogError as exc:
        link.close()
        if esc is not None:
            esc.close()
        fail(str(exc))
    comp.install_signal_handlers()
    click.echo(f"mavaug: {law} on {link.url} (local {link.local_address[0]}:"
               f"{link.local_address[1]}): waiting for the vehicle's heartbeat "
               f"(up to {hb_timeout_s:g} s)")
    info = _find_vehicle(comp, hb_timeout_s)
    click.echo(f"mavaug: vehicle at {info.addr[0]}:{info.addr[1]}, "
               f"{'lockstep' if info.lockstep else 'real time'}"
               f"{'' if info.lockstep_known else ' (SIM_LOCKSTEP unknown: probing)'}, "
               f"{info.rate_hz or vehicle.control_rate_hz:g} Hz, torque limits "
               f"{'/'.join(f'{x:g}' for x in info.torque_limit_nm)} N m; "
               f"{'engaging' if not disengaged else 'disengaged'}")
    _preflight(comp, lf, force)
    try:
        st = comp.run(duration_s, vehicle_timeout_s=vehicle_timeout_s)
        # the run is over (the vehicle ended it, or a stop): a Ctrl-C or SIGTERM now, as the
        # process exits, is moot; Python's exit would restore the default handlers, and such a
        # late signal would kill the exit code
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    finally:
        comp.close()
    _summary(comp, st)
    if st.vehicle_gone:
        click.echo(f"mavaug: error: no tick from the vehicle for {vehicle_timeout_s:g} s: it is "
                   "gone (u_a had faded to 0)", err=True)
        sys.exit(3)
    # another companion holds the vehicle: this one never flew (its one line is out already)
    sys.exit(2 if comp.session is not None and comp.session.held_by is not None else 0)


def _open(url: str, baud, can_spec, vehicle):
    """The link to ``url`` and, with ``--can``, the ESC bus listener (else None); a failure
    is one line and exit 2 (the link closed again)."""
    from mavaug.mavlink.links.base import LinkError
    from mavaug.mavlink.links.connect import open_link

    try:
        link = open_link(url, baud=baud)
    except LinkError as exc:
        fail(str(exc))
    esc = None
    if can_spec:
        from mavaug.can import CanIfaceError, EscBusListener, EstimatorParams
        try:
            esc = EscBusListener(can_spec, EstimatorParams.from_vehicle(vehicle))
        except (CanIfaceError, OSError) as exc:
            link.close()
            fail(f"--can {can_spec!r}: {exc}")
    return link, esc


def _find_vehicle(comp, hb_timeout_s: float):
    """The vehicle's :meth:`~mavaug.companion.Companion.connect` answer; no vehicle (or a
    log that cannot be written) is one line and exit 2, a stop before it exit 0."""
    from mavaug.companion import Interrupted, VehicleNotFound
    from mavaug.mavlink.logs.tlog import LogError

    try:
        return comp.connect(hb_timeout_s)
    except VehicleNotFound as exc:
        comp.close()
        fail(str(exc))
    except LogError as exc:
        comp.close()
        fail(str(exc))
    except Interrupted:
        comp.close()
        click.echo("mavaug: stopped before the vehicle was found")
        sys.exit(0)


def _summary(comp, st) -> None:
    """The run's last lines: a log's error, then the ticks, latency, misses and drops."""
    for w in (comp.tlog, comp.csv):
        if w is not None and w.error:
            click.echo(f"mavaug: log error: {w.error} ({w.dropped} records dropped)", err=True)
    d = st.as_dict()
    drops = ", ".join(f"{k} {v}" for k, v in sorted(st.drops.items()) if v)
    click.echo(f"mavaug: done: {st.ticks} ticks in {st.wall_s:.2f} s, latency p50 "
               f"{d['latency_p50_us']:.0f} us p99 {d['latency_p99_us']:.0f} us, missed ticks "
               f"{st.missed_ticks}, stale events {st.stale_events}, drops "
               f"{sum(st.drops.values())}" + (f" ({drops})" if drops else "")
               + (f", datagrams {comp.dec.datagrams}" if drops else "")
               + (f", signing {comp.signing.stats()}" if comp.signing is not None else ""))


def _law_check(law_file, vehicle) -> list:
    """The preflight's failure lines for ``law_file`` on ``vehicle`` (the companion runs it
    again when it rebuilds the law for a measured rate)."""
    from mavaug.analysis.preflight import preflight
    return list(preflight(law_file, vehicle).lines)


def _preflight(comp, law_file, force: bool) -> None:
    """Check the law on the vehicle as the companion now knows it (its torque limits and rate),
    before the first engage (mavaug/analysis/preflight.py): refuse an unfit law with its first
    failure line, exit 2, unless ``force``."""
    if law_file.law.kind == OFF_LAW:
        return
    from mavaug.analysis.preflight import preflight
    pf = preflight(law_file, comp.vehicle)
    for note in pf.notes:
        click.echo(f"mavaug: note: {note}")
    if pf.ok:
        click.echo(f"mavaug: {pf.summary()}")
        return
    more = f" ({len(pf.lines) - 1} more)" if len(pf.lines) > 1 else ""
    if not force:
        comp.close()
        fail(f"{pf.lines[0]}{more}; --force flies it anyway")
    click.echo(f"mavaug: --force: flying a law the preflight refused: {pf.lines[0]}{more}",
               err=True)


def _engage(url, on: bool, timeout_s: float):
    from mavaug.mavlink import codec
    from mavaug.mavlink.links.client import NoAnswer
    from mavaug.mavlink import mavlink2
    c = client(url, timeout_s, codec.COMPANION)
    try:
        ack = c.command(codec.COMPANION, codec.CMD_MAVAUG_ENGAGE, (1.0 if on else 0.0,), timeout_s)
    except NoAnswer as exc:
        c.close()
        fail(f"{exc}: mavaug did not acknowledge", 1)
    c.poll(0.05)
    texts = c.texts_from(codec.COMPANION)  # control characters escaped
    c.close()
    if ack.result != mavlink2.MAV_RESULT_ACCEPTED:
        fail(f"mavaug refused (MAV_RESULT {ack.result})" + (f": {texts[-1]}" if texts else ""), 1)
    state = "engaged" if ack.result_param2 == 1 else "disengaged"
    click.echo(f"mavaug: {state} (acknowledged" + (f": {texts[-1]}" if texts else "") + ")")


@click.command("engage")
@timeout_opt
@url_arg
def engage_cmd(timeout_s, url):
    """Ramp the running companion's adaptive layer in (URL: the companion's port, or a vehicle
    port; the SITL routes the command to its companion)."""
    _engage(url, True, timeout_s)


@click.command("disengage")
@timeout_opt
@url_arg
def disengage_cmd(timeout_s, url):
    """Ramp the running companion's adaptive layer out; the baseline keeps flying."""
    _engage(url, False, timeout_s)
