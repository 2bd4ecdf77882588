"""Set a motor's throttle offset d on its ESC over DroneCAN (uavcan.protocol.param.GetSet).

``mavaug inject thrust-loss --via can:IFACE --motor N --d PCT`` calls :func:`set_esc_d`: a GetSet
write of ``thr_offset_pct`` to the ESC of motor N, then a GetSet read, and returns what the ESC
now holds. The ESC of motor N has node id ``ESC_NODE_BASE + N`` unless told otherwise.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import dronecan

from mavaug.can.wire import PRIORITY_SERVICE, CanEndpoint

GET_SET = dronecan.uavcan.protocol.param.GetSet
PARAM_D_NAME = "thr_offset_pct"
ESC_NODE_BASE = 10
#: node id the injector uses for its requests (high, away from vehicle nodes)
INJECT_NODE_ID = 126


class EscParamError(RuntimeError):
    """The ESC did not answer, or answered without the parameter."""


def _exchange(ep: CanEndpoint, dest: int, req, deadline: float,
              pump: Callable[[], None] | None) -> object:
    tid, frames = ep.writer.request(req, dest, PRIORITY_SERVICE)
    ep.send_frames(frames)
    while True:
        if pump is not None:
            pump()
        remaining = deadline - time.monotonic()
        for tr in ep.receive(timeout_s=0.0 if pump is not None else max(min(remaining, 0.01), 0.0)):
            if (tr.service_not_message and not tr.request_not_response
                    and tr.source_node_id == dest and tr.dest_node_id == ep.writer.node_id
                    and tr.data_type_id == GET_SET.default_dtid and tr.transfer_id == tid):
                return tr.payload
        if remaining <= 0.0:
            raise EscParamError(f"ESC node {dest}: no GetSet response within the timeout")


def _value_of(resp, dest: int) -> float:
    name = bytes(resp.name).decode("utf-8", "replace")
    kind = dronecan.get_active_union_field(resp.value)
    if name != PARAM_D_NAME or kind not in ("real_value", "integer_value"):
        raise EscParamError(f"ESC node {dest} has no parameter {PARAM_D_NAME!r} "
                            f"(answered name={name!r}, value={kind})")
    return float(getattr(resp.value, kind))


def get_esc_d(iface_spec: str, motor: int, timeout_s: float = 1.0, *,
              esc_node_id: int | None = None, client_node_id: int = INJECT_NODE_ID,
              pump: Callable[[], None] | None = None) -> float:
    """Read the throttle offset d (%) the ESC of ``motor`` holds. See :func:`set_esc_d`.

    Parameters
    ----------
    iface_spec : str
        The bus (as :func:`set_esc_d` takes it).
    motor : int
        1-based motor.
    timeout_s : float
        Wall-clock budget for the exchange, s.
    esc_node_id : int or None
        Node id of that ESC; default ``ESC_NODE_BASE + motor``.
    client_node_id : int
        Our node id for the request.
    pump : callable or None
        Called while waiting.

    Returns
    -------
    float
        d, %.

    Raises
    ------
    ValueError
        ``motor`` < 1.
    EscParamError
        No answer within ``timeout_s``, or the ESC has no such parameter.
    """
    return _set_or_get(iface_spec, motor, None, timeout_s, esc_node_id, client_node_id, pump)


def set_esc_d(iface_spec: str, motor: int, d_pct: float, timeout_s: float = 1.0, *,
              esc_node_id: int | None = None, client_node_id: int = INJECT_NODE_ID,
              pump: Callable[[], None] | None = None) -> float:
    """Write d = ``d_pct`` to the ESC of ``motor``, read it back, return the value read.

    Parameters
    ----------
    iface_spec : str
        ``virtual[:CHANNEL]``, ``udp_multicast[:GROUP][@PORT]`` or ``socketcan:IFACE``
        (a leading ``can:`` is accepted).
    motor : int
        1-based motor.
    d_pct : float
        Throttle offset, % in [-100, 100] (Eq. 39).
    timeout_s : float
        Wall-clock budget for each of the two exchanges.
    esc_node_id : int or None
        Node id of that ESC; default ``ESC_NODE_BASE + motor``.
    client_node_id : int
        Our node id for the requests.
    pump : callable or None
        Called while waiting (single-threaded tests step the plant and its bus with it).

    Returns
    -------
    float
        The value the ESC holds after the write (its GetSet read).

    Raises
    ------
    ValueError
        ``motor`` < 1 or ``d_pct`` not finite / outside [-100, 100].
    EscParamError
        No answer within ``timeout_s``, or the ESC has no such parameter.
    """
    if not (math.isfinite(d_pct) and -100.0 <= d_pct <= 100.0):
        raise ValueError(f"d_pct {d_pct!r} out of range: allowed [-100, 100]")
    return _set_or_get(iface_spec, motor, float(d_pct), timeout_s, esc_node_id, client_node_id,
                       pump)


def _set_or_get(iface_spec, motor, d_pct, timeout_s, esc_node_id, client_node_id, pump) -> float:
    if motor < 1:
        raise ValueError(f"motor {motor} out of range: allowed 1..")
    dest = ESC_NODE_BASE + motor if esc_node_id is None else esc_node_id
    ep = CanEndpoint(iface_spec, node_id=client_node_id)
    try:
        if d_pct is not None:
            req = GET_SET.Request(index=0, name=PARAM_D_NAME)
            req.value.real_value = d_pct
            _exchange(ep, dest, req, time.monotonic() + timeout_s, pump)
        resp = _exchange(ep, dest, GET_SET.Request(index=0, name=PARAM_D_NAME),
                         time.monotonic() + timeout_s, pump)
        return _value_of(resp, dest)
    finally:
        ep.close()
