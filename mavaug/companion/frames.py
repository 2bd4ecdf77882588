"""What the companion says, frame by frame: pure functions of the encoder and the augmenter.

- :func:`heartbeat`: MAV_TYPE_ONBOARD_CONTROLLER, MAV_STATE_BOOT while connecting and
  MAV_STATE_ACTIVE once it answers ticks (a lockstep vehicle waits only for an active companion).
- :data:`normalised`: a torque in N m as the wire carries it, divided per axis by the vehicle's
  torque limit and clipped to [-1, 1] (:func:`mavaug.mavlink.codec.params.normalise_torque`).
- :func:`telemetry`: DEBUG_VECT of the law's estimates (:data:`ESTIMATE_VECTS`) and u_a (N m),
  NAMED_VALUE_FLOAT ``mvg_gain`` (engage ramp 0..1), ``mvg_eng``, ``mvg_stale``, ``mvg_fault``
  and, with a DroneCAN ESC listener, ``mvg_dhat1..n`` and ``mvg_dfault``.
- :func:`for_companion` and :func:`engage_command`: COMMAND_LONG
  :data:`~mavaug.mavlink.codec.CMD_MAVAUG_ENGAGE` (param1 1 engage, 0 disengage; the augmenter
  ramps) is answered by COMMAND_ACK (result_param2 1 when engaged after it) and a STATUSTEXT;
  another command to the companion by MAV_RESULT_UNSUPPORTED.
"""

from __future__ import annotations

from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.codec.params import normalise_torque

ESTIMATE_VECTS = ("alpha1", "alpha2", "lam", "sigma", "omega_hat", "e")


def heartbeat(enc, active: bool = True) -> bytes:
    """The companion's HEARTBEAT (MAV_STATE_ACTIVE, or MAV_STATE_BOOT while connecting).

    Parameters
    ----------
    enc : Encoder
        The companion's encoder.
    active : bool
        Connected (False: MAV_STATE_BOOT).

    Returns
    -------
    bytes
        The frame.
    """
    return enc.heartbeat(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                         mavlink2.MAV_STATE_ACTIVE if active else mavlink2.MAV_STATE_BOOT)


#: ``(u_nm, limit_nm) -> tuple``: the wire's torque normalisation (the vehicle's parameter table)
normalised = normalise_torque


def telemetry(enc, aug, t_us: int, esc_status=None) -> tuple:
    """The estimates telemetry of the tick at ``t_us`` (``esc_status``: the ESC listener's).

    Parameters
    ----------
    enc : Encoder
        The companion's encoder.
    aug : Augmenter
        The augmenter (its estimates, u_a in N m, gain, flags).
    t_us : int
        The tick's ``time_usec``.
    esc_status : callable, optional
        The ESC listener's ``status`` (d per motor %, the faulty motor).

    Returns
    -------
    tuple of bytes
        DEBUG_VECT per estimate and u_a, NAMED_VALUE_FLOAT per flag and ESC value.
    """
    est = aug.estimates()
    frames = []
    for name in ESTIMATE_VECTS:
        v = est.get(name)
        if v is not None:
            frames.append(enc.debug_vect(name, t_us, v))
    frames.append(enc.debug_vect("u_a", t_us, aug.u_a_nm))
    ms = t_us // 1000
    frames.append(enc.named_value_float(ms, "mvg_gain", aug.gain))
    frames.append(enc.named_value_float(ms, "mvg_eng", 1.0 if aug.engaged else 0.0))
    frames.append(enc.named_value_float(ms, "mvg_stale", 1.0 if aug.stale else 0.0))
    frames.append(enc.named_value_float(ms, "mvg_fault", 1.0 if aug.fault_latched else 0.0))
    if esc_status is not None:
        es = esc_status()
        for i, d in enumerate(es["d_hat_pct"]):
            frames.append(enc.named_value_float(ms, f"mvg_dhat{i + 1}", d))
        frames.append(enc.named_value_float(ms, "mvg_dfault", float(es["faulty_motor"] or 0)))
    return tuple(frames)


def for_companion(ev: codec.CommandLong) -> bool:
    """Addressed to the companion: to 1/191, or the engage command to its system (or all).

    Parameters
    ----------
    ev : CommandLong
        The command.

    Returns
    -------
    bool
        The companion carries it out.
    """
    ts, tc = ev.target_system, ev.target_component
    return (ts, tc) == codec.COMPANION or (ts in (0, codec.COMPANION[0]) and tc == 0
                                           and ev.command == codec.CMD_MAVAUG_ENGAGE)


def engage_command(enc, aug, ev: codec.CommandLong):
    """Carry out a command :func:`for_companion` on ``aug``.

    Parameters
    ----------
    enc : Encoder
        The companion's encoder.
    aug : Augmenter
        The augmenter (engaged or disengaged by the command).
    ev : CommandLong
        The command.

    Returns
    -------
    frames : tuple of bytes
        The COMMAND_ACK to the sender (and a STATUSTEXT for the engage command).
    note : str or None
        A line for the operator when the engagement was switched.
    """
    to = (ev.sysid, ev.compid)
    if ev.command != codec.CMD_MAVAUG_ENGAGE:
        return (enc.command_ack(ev.command, mavlink2.MAV_RESULT_UNSUPPORTED, to),), None
    p1 = ev.params[0]
    if p1 not in (0.0, 1.0):  # also refuses NaN / inf
        return (enc.command_ack(ev.command, mavlink2.MAV_RESULT_DENIED, to,
                                1 if aug.engaged else 0),
                enc.statustext(mavlink2.MAV_SEVERITY_WARNING,
                               "mavaug: engage param1 must be 0 or 1")), None
    if p1 == 1.0:
        aug.engage()
    else:
        aug.disengage()
    state = "engaged" if aug.engaged else "disengaged"
    note = (f"mavaug: {state} by command from {ev.sysid}/{ev.compid} "
            f"(ramp {aug.ramp_s:g} s)")
    return (enc.command_ack(ev.command, mavlink2.MAV_RESULT_ACCEPTED, to, 1 if aug.engaged else 0),
            enc.statustext(mavlink2.MAV_SEVERITY_INFO, f"mavaug: {aug.kind} {state}")), note
