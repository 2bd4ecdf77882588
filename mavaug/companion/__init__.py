"""The companion runtime: link -> codec -> augmenter -> codec -> link, plus its logs.

A protocol session and a runner (h11's manner: the protocol knows no I/O):

- :mod:`mavaug.companion.session`: :class:`~mavaug.companion.session.CompanionSession`, the
  protocol. Datagrams (decoded by its own Decoder) and the time in, frames to send out: tick
  pairing (HIGHRES_IMU and ACTUATOR_CONTROL_TARGET of one ``time_usec``), duplicate and missed
  ticks, vehicle restarts, stale input, the augmenter step and its SET_ACTUATOR_CONTROL_TARGET
  answer, the engage command, heartbeats and telemetry, the stop's ramp-out.
- :mod:`mavaug.companion.runner`: :class:`Companion`, the I/O around it: the UDP link,
  the tlog and CSV, status lines, signal handlers, connect (heartbeat wait, parameter reads) and
  the loop.
- :mod:`mavaug.companion.timing`: the vehicle's clock from its ticks' stamps (the period, the
  offset to local time, the burst allowance: the stale rule) and the probe of a vehicle whose
  SIM_LOCKSTEP is missing or implausible.
- :mod:`mavaug.companion.frames`: what the session says (heartbeat, telemetry, command replies).
- :mod:`mavaug.companion.vehicle_info`: the vehicle as read at connect (its parameters, its
  tick period) and the config the law is built for.
- :mod:`mavaug.companion.stats`: the counters of a run and the latency percentiles.
- :mod:`mavaug.companion.ticklog`: one answered tick, its CSV row and columns, in memory too.
- :mod:`mavaug.companion.status`: the status line's numbers and its text.
- :mod:`mavaug.companion.params`: the companion's own parameters (the law's gains and the
  augmenter's limits, read-only), answered to PARAM_REQUEST_LIST / READ / SET to 1/191.
- :mod:`mavaug.companion.console`: status lines redrawn in place on a terminal, one a line piped.

For a complete tick::

    u_a = augmenter.step(time_usec / 1e6, omega, u_b)
    send SET_ACTUATOR_CONTROL_TARGET(time_usec echoed, u_a / torque limit)

so the answer to tick k leaves within one receive-to-send latency. What the runtime publishes (to
the vehicle, which forwards to ground stations): HEARTBEAT 1 Hz (MAV_TYPE_ONBOARD_CONTROLLER), at
``estimates_hz`` of vehicle time DEBUG_VECT ``alpha1``, ``alpha2``, ``lam``, ``sigma``,
``omega_hat``, ``e``, ``u_a`` (N m) and NAMED_VALUE_FLOAT ``mvg_gain`` (engage ramp 0..1),
``mvg_eng`` (1 engaged), ``mvg_stale``, ``mvg_fault``.

Commands: COMMAND_LONG :data:`~mavaug.mavlink.codec.CMD_MAVAUG_ENGAGE` (param1 = 1 engage,
0 disengage; the augmenter ramps, no bump) is answered by COMMAND_ACK with result_param2 = 1
when now engaged, 0 when not, and a STATUSTEXT.

Stopping: :meth:`Companion.request_stop` (SIGINT / SIGTERM) disengages with the ramp, keeps
answering until u_a is 0 (or ``ramp_s`` + 1 s of wall time passed), flushes the logs and
returns; the CLI then exits 0.
"""

from mavaug.companion.frames import ESTIMATE_VECTS
from mavaug.companion.stats import CompanionStats
from mavaug.companion.status import StatusNumbers
from mavaug.companion.ticklog import Recorder, TickLog
from mavaug.companion.vehicle_info import PARAM_PLAUSIBLE, VehicleInfo
from mavaug.companion.runner import Companion, Interrupted, VehicleNotFound
from mavaug.companion.session import CompanionSession, Outgoing

__all__ = ["Companion", "CompanionSession", "CompanionStats", "ESTIMATE_VECTS", "Interrupted",
           "Outgoing", "PARAM_PLAUSIBLE", "Recorder", "StatusNumbers", "TickLog", "VehicleInfo",
           "VehicleNotFound"]
