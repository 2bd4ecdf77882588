"""The MAVLink commands of the ``mavaug`` CLI: connect, inject, engage, disengage, demo.

``mavaug.cli`` calls :func:`register` on its click group. Parsing and one call each; the work is in
:mod:`mavaug.companion`, :mod:`mavaug.mavlink.client` and :mod:`mavaug.demo_mavlink`.

Exit codes: 0 done; 1 the vehicle or companion refused or did not acknowledge; 2 usage, config or
connection error (no heartbeat within the timeout, a port that cannot be bound).
"""

from __future__ import annotations

import sys

import click

# A quad has four motors and four arms (both the plus and the x frame).
N_MOTORS = 4


def _fail(msg: str, code: int = 2):
    click.echo(f"mavaug: error: {msg}", err=True)
    sys.exit(code)


def _remember_key(ctx, _param, value):
    if value is not None:
        ctx.meta["mavaug_signing_key"] = value
    return value


#: ``--signing-key FILE`` on connect, inject *, engage, disengage (read by :func:`_signing`)
_signing_opt = click.option(
    "--signing-key", type=click.Path(dir_okay=False), expose_value=False, callback=_remember_key,
    help="MAVLink 2 signing key file (32 raw bytes or 64 hex digits): sign what is sent and "
         "accept only frames signed with this key (docs/MAVLINK.md, Signing).")


def _signing(identity, link_id: int = 0):
    """The Signing of ``--signing-key`` for ``identity`` (None without the option); a key file
    that is missing, unreadable or of the wrong size is a usage error (exit 2), its content is
    never shown."""
    path = click.get_current_context().meta.get("mavaug_signing_key")
    if path is None:
        return None
    from mavaug.mavlink.signing import SigningKeyError, from_key_file
    try:
        return from_key_file(path, identity[0], identity[1], link_id=link_id)
    except SigningKeyError as exc:
        _fail(str(exc))


def _load_config(config_path, law: str, law_file_path):
    """(vehicle, law_file) from a scenario or vehicle TOML (default configs/vehicle.toml)."""
    from mavaug.config import (ConfigError, as_off, law_for, load_law, load_scenario_or_vehicle,
                               load_vehicle)
    try:
        scenario = None
        if config_path:
            scenario, vehicle = load_scenario_or_vehicle(config_path)
        else:
            vehicle = load_vehicle("vehicle")
        if law_file_path:
            lf = load_law(law_file_path)
            if law == "off":
                lf = as_off(lf)
        else:
            lf = law_for(law, scenario)
    except ConfigError as exc:
        _fail(str(exc))
    return vehicle, lf


@click.command("connect")
@click.argument("url")
@click.option("--law", type=click.Choice(["l1", "mrac", "off"]), default="l1", show_default=True)
@click.option("--config", "config_path", help="Scenario or vehicle TOML the law is built for "
              "(default configs/vehicle.toml).")
@click.option("--law-file", "law_file_path", help="Law TOML (default: the scenario's, else "
              "configs/<law>.toml).")
@click.option("--log", "tlog_path", type=click.Path(), help="Write a .tlog.")
@click.option("--csv", "csv_path", type=click.Path(), help="One row per tick.")
@click.option("--duration", "duration_s", type=click.FloatRange(min=0, min_open=True),
              help="Wall seconds to run (default: until Ctrl-C).")
@click.option("--disengaged", is_flag=True, help="Start with the adaptive layer off "
              "(engage later with `mavaug engage`).")
@click.option("--heartbeat-timeout", "hb_timeout_s", type=click.FloatRange(min=0, min_open=True),
              default=10.0, show_default=True, help="Seconds to wait for the vehicle.")
@click.option("--status-period", type=click.FloatRange(min=0, min_open=True), default=1.0,
              show_default=True, help="Seconds between status lines.")
@click.option("--quiet", is_flag=True, help="No status lines.")
@_signing_opt
@click.option("--can", "can_spec", metavar="IFACE[:CHANNEL]",
              help="Also listen to the ESCs' DroneCAN esc.Status on this python-can interface "
                   "(virtual, udp_multicast, socketcan) and estimate each motor's d_hat.")
def connect_cmd(url, law, config_path, law_file_path, tlog_path, csv_path, duration_s,
                disengaged, hb_timeout_s, status_period, quiet, can_spec):
    """Run the adaptive augmentation against the vehicle at URL (udp:HOST:PORT binds and answers
    the vehicle; udpout:HOST:PORT sends to it)."""
    from mavaug.companion import Companion, Interrupted, VehicleNotFound
    from mavaug.mavlink.link import LinkError, UdpLink
    from mavaug.mavlink.tlog import LogError

    from mavaug.mavlink import codec as C

    vehicle, lf = _load_config(config_path, law, law_file_path)
    signing = _signing(C.COMPANION)
    try:
        link = UdpLink(url)
    except LinkError as exc:
        _fail(str(exc))
    esc = None
    if can_spec:
        from mavaug.can import CanIfaceError, EscBusListener, EstimatorParams
        try:
            esc = EscBusListener(can_spec, EstimatorParams.from_vehicle(vehicle))
        except (CanIfaceError, OSError) as exc:
            link.close()
            _fail(f"--can {can_spec!r}: {exc}")
    try:
        comp = Companion(link, lf, vehicle, engaged=not disengaged, tlog_path=tlog_path,
                         csv_path=csv_path, status_period_s=status_period, quiet=quiet,
                         esc_listener=esc, signing=signing)
    except LogError as exc:
        link.close()
        if esc is not None:
            esc.close()
        _fail(str(exc))
    comp.install_signal_handlers()
    click.echo(f"mavaug: {law} on {link.url} (local {link.local_address[0]}:"
               f"{link.local_address[1]}): waiting for the vehicle's heartbeat "
               f"(up to {hb_timeout_s:g} s)")
    try:
        info = comp.connect(hb_timeout_s)
    except VehicleNotFound as exc:
        comp.close()
        _fail(str(exc))
    except LogError as exc:
        comp.close()
        _fail(str(exc))
    except Interrupted:
        comp.close()
        click.echo("mavaug: stopped before the vehicle was found")
        sys.exit(0)
    click.echo(f"mavaug: vehicle at {info.addr[0]}:{info.addr[1]}, "
               f"{'lockstep' if info.lockstep else 'real time'}, "
               f"{info.rate_hz or vehicle.control_rate_hz:g} Hz, torque limits "
               f"{'/'.join(f'{x:g}' for x in info.torque_limit_nm)} N m; "
               f"{'engaging' if not disengaged else 'disengaged'}")
    try:
        st = comp.run(duration_s)
    finally:
        comp.close()
    for w in (comp.tlog, comp.csv):
        if w is not None and w.error:
            click.echo(f"mavaug: log error: {w.error} ({w.dropped} records dropped)", err=True)
    d = st.as_dict()
    drops = ", ".join(f"{k} {v}" for k, v in sorted(st.drops.items()) if v)
    click.echo(f"mavaug: done: {st.ticks} ticks in {st.wall_s:.2f} s, latency p50 "
               f"{d['latency_p50_us']:.0f} us p99 {d['latency_p99_us']:.0f} us, missed "
               f"{st.missed_ticks}, stale events {st.stale_events}, drops "
               f"{sum(st.drops.values())}" + (f" ({drops})" if drops else "")
               + (f", datagrams {comp.dec.datagrams}" if drops else "")
               + (f", signing {comp.signing.stats()}" if comp.signing is not None else ""))
    sys.exit(0)


# --------------------------------------------------------------------------------------------
# inject


def _client(url, timeout_s, who):
    from mavaug.mavlink import codec as C
    from mavaug.mavlink.client import GcsClient, NoAnswer
    from mavaug.mavlink.link import LinkError
    try:
        c = GcsClient(url, signing=_signing(C.GCS))
    except LinkError as exc:
        _fail(str(exc))
    try:
        c.wait_heartbeat(who, timeout_s)
    except NoAnswer as exc:
        c.close()
        _fail(str(exc))
    return c


def _set(c, name, value, timeout_s, param_type=None):
    from mavaug.mavlink.client import NoAnswer
    from mavaug.mavlink.codec import MSG as M
    try:
        pv, texts = c.set_param(name, value, timeout_s,
                                param_type=param_type or M.MAV_PARAM_TYPE_REAL32)
    except NoAnswer as exc:
        c.close()
        _fail(f"{exc}: the vehicle did not acknowledge", 1)
    ok = abs(pv.value - value) <= 1e-6 * max(1.0, abs(value))
    reason = "; ".join(texts)
    click.echo(f"vehicle: {name} = {pv.value:g}" + ("" if ok else f" (REJECTED: {reason or 'the value was not taken'})"))
    if not ok:
        c.close()
        sys.exit(1)
    return pv


@click.group("inject")
def inject_group():
    """Inject a fault into the vehicle (PARAM_SET / COMMAND_LONG; waits for the acknowledgement)."""


_url_arg = click.argument("url")
_timeout_only = click.option("--timeout", "timeout_s", type=click.FloatRange(min=0, min_open=True),
                             default=5.0, show_default=True, help="Seconds to wait for answers.")


def _timeout_opt(f):
    """--timeout and --signing-key: every command that talks to the vehicle or companion."""
    return _signing_opt(_timeout_only(f))


@inject_group.command("thrust-loss")
@click.option("--motor", type=click.IntRange(1, N_MOTORS), required=True, help="Motor 1..4.")
@click.option("--d", "d_pct", type=click.FloatRange(-100.0, 100.0), required=True,
              help="Throttle offset d, percentage points in [-100, 100] (paper Eq. 39).")
@click.option("--for", "for_s", type=click.FloatRange(min=0, min_open=True),
              help="Remove it again after this many seconds of vehicle time.")
@click.option("--via", "via", metavar="can:IFACE[:CHANNEL]",
              help="Set d at the ESC over DroneCAN (param thr_offset_pct via GetSet, read back) "
                   "instead of over MAVLink; then URL is not needed.")
@_timeout_opt
@click.argument("url", required=False)
def thrust_loss_cmd(motor, d_pct, for_s, via, timeout_s, url):
    """Throttle offset d on one motor: MAVAUG_D<motor> over MAVLink, or the ESC's parameter over
    DroneCAN with --via can:IFACE."""
    if via:
        _thrust_loss_can(via, motor, d_pct, for_s, timeout_s)
        return
    if not url:
        _fail("missing URL (or use --via can:IFACE)")
    from mavaug.mavlink import codec as C
    c = _client(url, timeout_s, C.PLANT)
    name = f"MAVAUG_D{motor}"
    _set(c, name, d_pct, timeout_s)
    if for_s:
        vt = c.wait_vehicle_time(for_s, wall_timeout_s=max(for_s * 2.0, for_s + 10.0))
        click.echo(f"after {for_s:g} s of {'vehicle' if vt else 'wall'} time: removing it")
        _set(c, name, 0.0, timeout_s)
    c.close()


def _thrust_loss_can(via, motor, d_pct, for_s, timeout_s):
    import time

    from mavaug.can import CanIfaceError, EscParamError, set_esc_d
    if not via.startswith("can:"):
        _fail(f"--via {via!r}: expected can:IFACE[:CHANNEL], e.g. can:virtual or "
              "can:udp_multicast")
    try:
        held = set_esc_d(via, motor, d_pct, timeout_s)
        click.echo(f"ESC of motor {motor}: thr_offset_pct = {held:g}")
        if for_s:
            time.sleep(for_s)
            click.echo(f"after {for_s:g} s of wall time: removing it")
            held = set_esc_d(via, motor, 0.0, timeout_s)
            click.echo(f"ESC of motor {motor}: thr_offset_pct = {held:g}")
    except CanIfaceError as exc:
        _fail(f"--via {via!r}: {exc}")
    except EscParamError as exc:
        _fail(f"{exc}: the ESC did not acknowledge", 1)
    if abs(held - (0.0 if for_s else d_pct)) > 1e-3:
        click.echo(f"ESC of motor {motor}: REJECTED (holds {held:g})", err=True)
        sys.exit(1)


@inject_group.command("load")
@click.option("--arm", type=click.IntRange(1, N_MOTORS), required=True, help="Arm 1..4.")
@click.option("--mass", "mass_kg", type=click.FloatRange(0.0, 10.0), required=True,
              help="Point mass at the arm tip, kg (0 removes it).")
@_timeout_opt
@_url_arg
def load_cmd(arm, mass_kg, timeout_s, url):
    """A point mass on an arm (MAVAUG_LOAD<arm>)."""
    from mavaug.mavlink import codec as C
    c = _client(url, timeout_s, C.PLANT)
    _set(c, f"MAVAUG_LOAD{arm}", mass_kg, timeout_s)
    c.close()


@inject_group.command("clear")
@_timeout_opt
@_url_arg
def clear_cmd(timeout_s, url):
    """Remove every fault (COMMAND_LONG MAV_CMD_USER_2), then print what the vehicle holds."""
    from mavaug.mavlink import codec as C
    from mavaug.mavlink.client import NoAnswer
    from mavaug.mavlink.codec import MSG as M
    c = _client(url, timeout_s, C.PLANT)
    try:
        ack = c.command(C.PLANT, C.CMD_SIM_CLEAR_FAULTS, (), timeout_s)
    except NoAnswer as exc:
        c.close()
        _fail(f"{exc}: the vehicle did not acknowledge", 1)
    if ack.result != M.MAV_RESULT_ACCEPTED:
        c.close()
        _fail(f"the vehicle refused to clear faults (MAV_RESULT {ack.result})", 1)
    names = ([f"MAVAUG_D{i}" for i in range(1, N_MOTORS + 1)]
             + [f"MAVAUG_LOAD{i}" for i in range(1, N_MOTORS + 1)]
             + ["SIM_ENGINE_FAIL", "SIM_ENGINE_MUL"])
    vals = {}
    try:
        for n in names:
            vals[n] = c.get_param(n, timeout_s).value
    except NoAnswer as exc:
        c.close()
        _fail(str(exc), 1)
    c.close()
    click.echo("vehicle: faults cleared: " + ", ".join(f"{k} = {v:g}" for k, v in vals.items()))


# --------------------------------------------------------------------------------------------
# engage / disengage


def _engage(url, on: bool, timeout_s: float):
    from mavaug.mavlink import codec as C
    from mavaug.mavlink.client import NoAnswer
    from mavaug.mavlink.codec import MSG as M
    c = _client(url, timeout_s, C.COMPANION)
    try:
        ack = c.command(C.COMPANION, C.CMD_MAVAUG_ENGAGE, (1.0 if on else 0.0,), timeout_s)
    except NoAnswer as exc:
        c.close()
        _fail(f"{exc}: mavaug did not acknowledge", 1)
    c.poll(0.05)
    texts = [s.text for s in c.statustexts if (s.sysid, s.compid) == C.COMPANION]
    c.close()
    if ack.result != M.MAV_RESULT_ACCEPTED:
        _fail(f"mavaug refused (MAV_RESULT {ack.result})" + (f": {texts[-1]}" if texts else ""), 1)
    state = "engaged" if ack.result_param2 == 1 else "disengaged"
    click.echo(f"mavaug: {state} (acknowledged" + (f": {texts[-1]}" if texts else "") + ")")


@click.command("engage")
@_timeout_opt
@_url_arg
def engage_cmd(timeout_s, url):
    """Ramp the running companion's adaptive layer in (URL: the companion's port, or a vehicle
    port; the SITL routes the command to its companion)."""
    _engage(url, True, timeout_s)


@click.command("disengage")
@_timeout_opt
@_url_arg
def disengage_cmd(timeout_s, url):
    """Ramp the running companion's adaptive layer out; the baseline keeps flying."""
    _engage(url, False, timeout_s)


# --------------------------------------------------------------------------------------------
# demo


@click.command("demo")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), help="Write the figure.")
@click.option("--scenario", default="paper-load", show_default=True)
@click.option("--law", type=click.Choice(["l1", "mrac"]), default="l1", show_default=True)
def demo_cmd(as_json, plot_path, scenario, law):
    """Start the SITL as a subprocess and fly paper-load over MAVLink in lockstep, first with the
    adaptation off, then with L1; print the table and write the figure."""
    from mavaug.config import ConfigError
    from mavaug.demo_mavlink import DemoError, format_table, run_demo
    try:
        res = run_demo(scenario, law=law, plot_path=plot_path,
                       progress=None if as_json else (lambda s: click.echo(s, err=True)))
    except (ConfigError, DemoError) as exc:
        _fail(str(exc), 1)
    if as_json:
        import json
        click.echo(json.dumps(res, indent=2))
    else:
        click.echo(format_table(res))
        if plot_path:
            click.echo(f"figure: {plot_path}")


def register(group) -> None:
    """Add connect, inject (thrust-loss, load, clear), engage, disengage and demo to ``group``."""
    for cmd in (connect_cmd, inject_group, engage_cmd, disengage_cmd, demo_cmd):
        group.add_command(cmd)
