"""The fault commands of the ``mavaug`` CLI: inject thrust-loss, load, clear.

PARAM_SET / COMMAND_LONG through :mod:`mavaug.mavlink.links.client` (or DroneCAN through
:mod:`mavaug.can` with ``--via``), each waiting for the acknowledgement. Exit codes as in
:mod:`mavaug.cli.options`.

The motor and arm numbers and the ranges of d and of the mass are the vehicle's parameter table
(:mod:`mavaug.mavlink.codec.params`): a value the vehicle would refuse, NaN and inf included, is
refused here before anything is sent. What the vehicle answers (a STATUSTEXT reason) is printed
with its control characters escaped (:func:`mavaug.mavlink.codec.peer_text.printable`).
"""

from __future__ import annotations

import sys

import click

from mavaug.cli.options import FiniteFloat, client, fail, timeout_opt, url_arg, wait_type
from mavaug.config import cli_types
from mavaug.mavlink.codec import params

#: motors (and arms) of the quad the vehicle flies, and what MAVAUG_D<i> / MAVAUG_LOAD<i> take
N_MOTORS = params.N_MOTORS
D_RANGE = params.settable_range("MAVAUG_D{i}")
LOAD_RANGE = params.settable_range("MAVAUG_LOAD{i}")


def _set(c, name, value, timeout_s, param_type=None):
    from mavaug.mavlink.links.client import NoAnswer
    from mavaug.mavlink import mavlink2
    try:
        pv, texts = c.set_param(name, value, timeout_s,
                                param_type=param_type or mavlink2.MAV_PARAM_TYPE_REAL32)
    except NoAnswer as exc:
        c.close()
        fail(f"{exc}: the vehicle did not acknowledge", 1)
    ok = abs(pv.value - value) <= 1e-6 * max(1.0, abs(value))
    reason = "; ".join(texts)  # the client made them printable
    click.echo(f"vehicle: {name} = {pv.value:g}"
               + ("" if ok else f" (REJECTED: {reason or 'the value was not taken'})"))
    if not ok:
        c.close()
        sys.exit(1)
    return pv


@click.group("inject")
def inject_group():
    """Inject a fault into the vehicle (PARAM_SET / COMMAND_LONG; waits for the acknowledgement)."""


@inject_group.command("thrust-loss")
@click.option("--motor", type=cli_types.IntRange(1, N_MOTORS), required=True,
              help=f"Motor 1..{N_MOTORS}.")
@click.option("--d", "d_pct", type=FiniteFloat.within(D_RANGE), required=True,
              help=f"Throttle offset d, percentage points in {D_RANGE} (paper Eq. 39).")
@click.option("--for", "for_s", type=wait_type(),
              help="Remove it again after this many seconds of vehicle time.")
@click.option("--via", "via", metavar="can:IFACE[:CHANNEL]",
              help="Set d at the ESC over DroneCAN (param thr_offset_pct via GetSet, read back) "
                   "instead of over MAVLink; then URL is not needed.")
@timeout_opt
@click.argument("url", required=False)
def thrust_loss_cmd(motor, d_pct, for_s, via, timeout_s, url):
    """Throttle offset d on one motor: MAVAUG_D<motor> over MAVLink, or the ESC's parameter over
    DroneCAN with --via can:IFACE."""
    if via:
        _thrust_loss_can(via, motor, d_pct, for_s, timeout_s)
        return
    if not url:
        fail("missing URL (or use --via can:IFACE)")
    from mavaug.mavlink import codec
    c = client(url, timeout_s, codec.PLANT)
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
        fail(f"--via {via!r}: expected can:IFACE[:CHANNEL], e.g. can:virtual or "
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
        fail(f"--via {via!r}: {exc}")
    except EscParamError as exc:
        fail(f"{exc}: the ESC did not acknowledge", 1)
    if abs(held - (0.0 if for_s else d_pct)) > 1e-3:
        click.echo(f"ESC of motor {motor}: REJECTED (holds {held:g})", err=True)
        sys.exit(1)


@inject_group.command("load")
@click.option("--arm", type=cli_types.IntRange(1, N_MOTORS), required=True,
              help=f"Arm 1..{N_MOTORS}.")
@click.option("--mass", "mass_kg", type=FiniteFloat.within(LOAD_RANGE), required=True,
              help=f"Point mass at the arm tip, kg in {LOAD_RANGE} (0 removes it).")
@timeout_opt
@url_arg
def load_cmd(arm, mass_kg, timeout_s, url):
    """A point mass on an arm (MAVAUG_LOAD<arm>)."""
    from mavaug.mavlink import codec
    c = client(url, timeout_s, codec.PLANT)
    _set(c, f"MAVAUG_LOAD{arm}", mass_kg, timeout_s)
    c.close()


@inject_group.command("clear")
@timeout_opt
@url_arg
def clear_cmd(timeout_s, url):
    """Remove every fault (COMMAND_LONG MAV_CMD_USER_2), then print what the vehicle holds."""
    from mavaug.mavlink import codec
    from mavaug.mavlink.links.client import NoAnswer
    from mavaug.mavlink import mavlink2
    c = client(url, timeout_s, codec.PLANT)
    try:
        ack = c.command(codec.PLANT, codec.CMD_SIM_CLEAR_FAULTS, (), timeout_s)
    except NoAnswer as exc:
        c.close()
        fail(f"{exc}: the vehicle did not acknowledge", 1)
    if ack.result != mavlink2.MAV_RESULT_ACCEPTED:
        c.close()
        fail(f"the vehicle refused to clear faults (MAV_RESULT {ack.result})", 1)
    names = ([f"MAVAUG_D{i}" for i in range(1, N_MOTORS + 1)]
             + [f"MAVAUG_LOAD{i}" for i in range(1, N_MOTORS + 1)]
             + ["SIM_ENGINE_FAIL", "SIM_ENGINE_MUL"])
    vals = {}
    try:
        for n in names:
            vals[n] = c.get_param(n, timeout_s).value
    except NoAnswer as exc:
        c.close()
        fail(str(exc), 1)
    c.close()
    click.echo("vehicle: faults cleared: " + ", ".join(f"{k} = {v:g}" for k, v in vals.items()))
