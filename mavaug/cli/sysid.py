"""``mavaug sysid``: inject an excitation through u_a while the baseline holds attitude, and log
it at the full tick rate for ``mavaug identify`` (docs/SYSID.md).

Parsing and one call; the work is in :mod:`mavaug.companion.sysid` and
:mod:`mavaug.laws.excitation`. Exit codes: 0 the schedule was played; 2 usage, config or
connection error; 3 the vehicle went silent; 4 aborted (attitude limit, stale link, stop
request ...; u_a ramped out, the logs complete).
"""

from __future__ import annotations

import sys
import time

import click

from mavaug.cli.options import check_output, fail, signing_for, signing_opt, wait_type
from mavaug.config import cli_types

_AXES = {"roll": (0,), "pitch": (1,), "yaw": (2,), "all": (0, 1, 2)}


@click.command("sysid")
@click.argument("url")
@click.option("--axis", type=cli_types.Choice(tuple(_AXES)), required=True,
              help="The axis to excite; all: roll, then pitch, then yaw, with 3 s of rest "
              "between.")
@click.option("--amplitude", "frac", type=cli_types.FiniteFloat(0.0, 0.3, lo_open=True),
              default=0.1,
              show_default=True, help="FRAC: the amplitude as a fraction of the vehicle's torque "
              "limit on the axis, 0 < FRAC <= 0.3.")
@click.option("--f-min", "f_min_hz", type=cli_types.FiniteFloat(0.0, 1000.0, lo_open=True),
              default=0.5,
              show_default=True, help="Lowest frequency, Hz.")
@click.option("--f-max", "f_max_hz", type=cli_types.FiniteFloat(0.0, 1000.0, lo_open=True),
              default=10.0, show_default=True,
              help="Highest frequency, Hz (at most a tenth of the control rate).")
@click.option("--duration", "duration_s", type=cli_types.FiniteFloat(0.0, 3600.0, lo_open=True),
              default=20.0, show_default=True,
              help="Seconds of excitation per axis (the chirp's 1 s tapers included).")
@click.option("--signal", type=cli_types.Choice(("chirp", "3211")), default="chirp",
              show_default=True,
              help="chirp: a logarithmic sweep f-min to f-max; 3211: 3-2-1-1 multisteps whose "
              "half-power band is centred on the band.")
@click.option("--max-attitude-deg", "max_att_deg",
              type=cli_types.FiniteFloat(0.0, 90.0, lo_open=True),
              default=15.0, show_default=True,
              help="Abort (u_a ramped out, exit 4) when roll or pitch leaves this, deg.")
@click.option("--log", "csv_path", type=cli_types.Path(dir_okay=False),
              help="The tick CSV for mavaug identify (default sysid-AXIS-DATE-TIME.csv).")
@click.option("--tlog", "tlog_path", type=cli_types.Path(dir_okay=False),
              help="Also write every frame to this .tlog.")
@click.option("--config", "config_path", help="Scenario or vehicle TOML of the nominal vehicle "
              "(default configs/vehicle.toml); the torque limits are the vehicle's.")
@click.option("--law-file", "law_file_path", help="Law TOML whose [augmenter] limits apply "
              "(default: those of configs/l1.toml).")
@click.option("--heartbeat-timeout", "hb_timeout_s", type=wait_type(), default=10.0,
              show_default=True, help="Seconds to wait for the vehicle.")
@click.option("--vehicle-timeout", "vehicle_timeout_s", type=wait_type(), default=10.0,
              show_default=True, help="Exit (status 3) once no tick has come for this long.")
@click.option("--quiet", is_flag=True, help="No status lines.")
@click.option("--baud", type=cli_types.IntRange(1200, 20_000_000), default=None,
              help="A serial link's baud when URL is a plain device path (default 921600).")
@signing_opt
def sysid_cmd(url, axis, frac, f_min_hz, f_max_hz, duration_s, signal, max_att_deg, csv_path,
              tlog_path, config_path, law_file_path, hb_timeout_s, vehicle_timeout_s, quiet,
              baud):
    """Excite the vehicle at URL through u_a, one axis at a time, while its baseline holds
    attitude; log every tick for mavaug identify LOG (docs/SYSID.md). URL as for connect."""
    from mavaug.cli.link import _load_config
    from mavaug.companion import sysid
    from mavaug.config import as_kind
    from mavaug.laws import OFF_LAW
    from mavaug.laws import excitation

    # the augmenter's limits: those of configs/l1.toml (as the off law takes them) or --law-file
    vehicle, lf = _load_config(config_path, OFF_LAW, law_file_path)
    plan = excitation.ExcitationPlan(axes=_AXES[axis], signal=signal, amplitude_frac=frac,
                                     f_min_hz=f_min_hz, f_max_hz=f_max_hz, duration_s=duration_s,
                                     lead_s=max(1.0, lf.augmenter.ramp_s + 0.5))
    try:
        plan.check()
    except excitation.PlanError as exc:
        fail(_option_text(exc))
    if csv_path is None:
        csv_path = f"sysid-{axis}-{time.strftime('%Y%m%d-%H%M%S')}.csv"
    check_output("--log", csv_path)
    check_output("--tlog", tlog_path)
    with sysid.excitation_law(plan):
        _fly(url, baud, as_kind(lf, excitation.ExcitationLaw.kind), vehicle, plan, axis, csv_path,
             tlog_path, quiet, hb_timeout_s, vehicle_timeout_s, max_att_deg)


def _fly(url, baud, lf, vehicle, plan, axis, csv_path, tlog_path, quiet, hb_timeout_s,
         vehicle_timeout_s, max_att_deg):
    """Connect, fly the plan, print what happened and exit with its status."""
    from mavaug.companion import Companion, Interrupted, VehicleNotFound
    from mavaug.companion import sysid
    from mavaug.mavlink import codec
    from mavaug.mavlink.links.base import LinkError
    from mavaug.mavlink.links.connect import open_link
    from mavaug.mavlink.logs.tlog import LogError

    signing = signing_for(codec.COMPANION)
    try:
        link = open_link(url, baud=baud)
    except LinkError as exc:
        fail(str(exc))
    try:
        comp = Companion(link, lf, vehicle, engaged=True, tlog_path=tlog_path,
                         csv_path=csv_path, quiet=quiet, record=True, signing=signing)
    except LogError as exc:
        link.close()
        fail(str(exc))
    comp.install_signal_handlers()      # until the run: a stop before the vehicle is found
    band = plan.band_hz()
    click.echo(f"sysid: plan: {axis}, {plan.signal} {band[0]:.3g}-{band[1]:.3g} Hz at "
               f"{100 * plan.amplitude_frac:g} % of the torque limit, {plan.duration_s:g} s per "
               f"axis, {plan.total_s:g} s in all; on {link.url}: waiting for the vehicle's "
               f"heartbeat (up to {hb_timeout_s:g} s)")
    try:
        info = comp.connect(hb_timeout_s)
    except (VehicleNotFound, LogError) as exc:
        comp.close()
        fail(str(exc))
    except Interrupted:
        comp.close()
        click.echo("sysid: stopped before the vehicle was found")
        sys.exit(0)
    rate_hz = info.rate_hz or comp.vehicle.control_rate_hz
    bad = sysid.plan_errors(plan, rate_hz, comp.vehicle.torque_limit_nm, comp.aug.limit_nm)
    if bad is not None:
        comp.close()
        fail(bad)
    lim = comp.vehicle.torque_limit_nm
    click.echo(f"sysid: vehicle at {info.addr[0]}:{info.addr[1]}, "
               f"{'lockstep' if info.lockstep else 'real time'}, {rate_hz:g} Hz, torque limits "
               f"{'/'.join(f'{x:g}' for x in lim)} N m; engaging the excitation")
    try:
        res = sysid.run_sysid(comp, max_att_deg, vehicle_timeout_s)
    finally:
        comp.close()
    for w in (comp.tlog, comp.csv):
        if w is not None and w.error:
            click.echo(f"sysid: log error: {w.error} ({w.dropped} records dropped)", err=True)
    st = res.stats
    log_text = (f"log {csv_path} ({res.ticks} ticks" + (f", missed ticks {st.missed_ticks}"
                                                         if st.missed_ticks else "") + ")"
                + (f", tlog {tlog_path}" if tlog_path else ""))
    if res.vehicle_gone:
        click.echo(sysid.abort_line(res, log_text), err=True)
        sys.exit(3)
    if res.aborted:
        click.echo(sysid.abort_line(res, log_text), err=True)
        sys.exit(sysid.EXIT_ABORTED)
    for r in res.axes:
        click.echo(sysid.axis_line(r, lim[r.axis]))
    click.echo(f"sysid: done: {log_text}; next: mavaug identify {csv_path}")
    sys.exit(0)


_OPTION_OF = {"amplitude_frac": "--amplitude", "f_min_hz": "--f-min", "f_max_hz": "--f-max",
              "duration_s": "--duration", "signal": "--signal", "axes": "--axis"}


def _option_text(exc) -> str:
    """A plan error in the command line's words: the option, the value and what is allowed."""
    return f"{_OPTION_OF.get(exc.key, exc.key)} {exc.value!r}: {exc.allowed}"
