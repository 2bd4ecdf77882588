"""The one place where dronecan 1.0.27 meets python-can 4.6: interface strings and a driver.

dronecan's own python-can driver (``dronecan.driver.python_can.PythonCAN``) clashes with
python-can 4.6 in two ways (docs/DESIGN.md §3); :class:`PythonCanDriver` replaces it:

1. **flush_tx_buffer.** Its writer thread calls ``bus.flush_tx_buffer()`` after every send. The
   ``virtual`` and ``udp_multicast`` buses raise ``NotImplementedError`` there; the writer thread
   puts the exception in its feedback queue and the *next* ``send_frame``/``receive`` re-raises it.
   Fix: send synchronously and call ``flush_tx_buffer`` only while the bus supports it (the first
   ``NotImplementedError`` switches it off for that bus; it is kept for socketcan and friends).
2. **Timeouts in ms.** ``receive(timeout)`` passes ``timeout * 1000`` to ``bus.recv``, which takes
   seconds, so ``spin(0.01)`` blocks 10 s; ``timeout=None`` becomes ``-1``, which the virtual bus
   rejects. Fix: ``receive(timeout_s)`` hands seconds through unchanged (``None`` blocks).

Besides those, the stock driver needs ``bustype`` and ``bitrate`` keywords (a KeyError without
``bitrate``) and stamps every frame as extended; this driver takes the bus from an interface
string, reports the real ``extended`` flag, and counts remote and error frames it skips.

Interface strings (an optional leading ``can:`` is accepted, as in ``--via can:IFACE``):

======================================  =========================================================
string                                  bus
======================================  =========================================================
``virtual`` / ``virtual:CHANNEL``       python-can ``virtual`` bus, one process (default channel
                                        ``mavaug``)
``udp_multicast[:GROUP][@PORT]``        python-can ``udp_multicast``, across processes (default
                                        group 239.74.163.2, port 43113); needs ``msgpack``
``socketcan:IFACE``                     Linux SocketCAN (``can0``, ``vcan0``)
======================================  =========================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import can
import dronecan
from dronecan.driver.common import AbstractDriver, CANFrame

#: python-can's default IPv4 multicast group and port for ``udp_multicast``
DEFAULT_MCAST_GROUP = "239.74.163.2"
DEFAULT_MCAST_PORT = 43113
DEFAULT_VIRTUAL_CHANNEL = "mavaug"

_INTERFACES = ("virtual", "udp_multicast", "socketcan")


class CanIfaceError(ValueError):
    """An interface string that cannot be parsed."""


@dataclass(frozen=True)
class IfaceSpec:
    """A parsed interface string.

    Attributes
    ----------
    interface : str
        python-can interface name: ``virtual``, ``udp_multicast`` or ``socketcan``.
    channel : str
        Virtual channel name, multicast group address, or kernel interface name.
    port : int or None
        UDP port (``udp_multicast`` only).
    """

    interface: str
    channel: str
    port: int | None = None

    def __str__(self) -> str:
        s = f"{self.interface}:{self.channel}"
        return s + (f"@{self.port}" if self.port is not None else "")


def parse_iface(spec: str) -> IfaceSpec:
    """Parse ``virtual[:CHANNEL]``, ``udp_multicast[:GROUP][@PORT]`` or ``socketcan:IFACE``.

    Parameters
    ----------
    spec : str
        The interface string; a leading ``can:`` is dropped.

    Returns
    -------
    IfaceSpec

    Raises
    ------
    CanIfaceError
        Unknown interface, missing socketcan interface name, or a bad port.
    """
    s = spec.strip()
    if s.startswith("can:"):
        s = s[4:]
    name, _, rest = s.partition(":")
    if name not in _INTERFACES:
        raise CanIfaceError(f"CAN interface {spec!r}: unknown interface {name!r}; allowed: "
                            "virtual[:CHANNEL], udp_multicast[:GROUP][@PORT], socketcan:IFACE")
    if name == "virtual":
        return IfaceSpec("virtual", rest or DEFAULT_VIRTUAL_CHANNEL)
    if name == "socketcan":
        if not rest:
            raise CanIfaceError(f"CAN interface {spec!r}: socketcan needs an interface, "
                                "e.g. socketcan:can0")
        return IfaceSpec("socketcan", rest)
    group, at, port_text = rest.partition("@")
    port = DEFAULT_MCAST_PORT
    if at:
        try:
            port = int(port_text)
        except ValueError:
            port = -1
        if not 1 <= port <= 65535:
            raise CanIfaceError(f"CAN interface {spec!r}: port {port_text!r} is not in 1..65535")
    return IfaceSpec("udp_multicast", group or DEFAULT_MCAST_GROUP, port)


def open_bus(spec: str | IfaceSpec) -> can.BusABC:
    """Open the python-can bus named by ``spec`` (see the module table).

    Parameters
    ----------
    spec : str or IfaceSpec
        ``virtual[:CHANNEL]``, ``udp_multicast[:GROUP][@PORT]`` or ``socketcan:IFACE``.

    Returns
    -------
    can.BusABC
        The open bus.
    """
    p = spec if isinstance(spec, IfaceSpec) else parse_iface(spec)
    if p.interface == "udp_multicast":
        return can.Bus(interface="udp_multicast", channel=p.channel, port=p.port)
    return can.Bus(interface=p.interface, channel=p.channel)


class PythonCanDriver(AbstractDriver):
    """A dronecan CAN driver on a python-can bus, without the two clashes (module docstring).

    Synchronous: ``send_frame`` puts the frame on the bus before it returns (no writer thread),
    so in lockstep a frame sent in one tick is readable by every other node in that tick.

    Parameters
    ----------
    bus : can.BusABC or str
        An open python-can bus, or an interface string to open one with :func:`open_bus`.

    Attributes
    ----------
    flush_supported : bool
        False once the bus raised NotImplementedError from ``flush_tx_buffer`` (clash 1).
    skipped_non_data_frames : int
        Remote and error frames received and not handed on.
    frames_sent, frames_received : int
        Data frames through this driver.
    """

    def __init__(self, bus: can.BusABC | str):
        super().__init__()
        self.bus = open_bus(bus) if isinstance(bus, (str, IfaceSpec)) else bus
        self.flush_supported = True
        self.skipped_non_data_frames = 0
        self.frames_sent = 0
        self.frames_received = 0

    # -- clash 1 ---------------------------------------------------------------------------
    def send_frame(self, frame: CANFrame) -> None:
        """Put ``frame`` on the bus now; flush only where the bus supports it.

        Parameters
        ----------
        frame : CANFrame
            The frame.
        """
        self.bus.send(can.Message(arbitration_id=frame.id, is_extended_id=frame.extended,
                                  is_fd=bool(frame.canfd), data=bytes(frame.data)))
        if self.flush_supported:
            try:
                self.bus.flush_tx_buffer()
            except NotImplementedError:
                self.flush_supported = False
        self.frames_sent += 1
        self._tx_hook(frame)

    # -- clash 2 ---------------------------------------------------------------------------
    def receive(self, timeout: float | None = None) -> CANFrame | None:
        """The next data frame, waiting at most ``timeout`` seconds (None: block; 0: poll).

        Remote and error frames are skipped and counted in ``skipped_non_data_frames``.

        Parameters
        ----------
        timeout : float, optional
            The wait, s.

        Returns
        -------
        CANFrame or None
            The frame, or None when none came in time.
        """
        msg = self.bus.recv(timeout=timeout)
        while msg is not None and (msg.is_remote_frame or msg.is_error_frame):
            self.skipped_non_data_frames += 1
            msg = self.bus.recv(timeout=0.0)
        if msg is None:
            return None
        self.frames_received += 1
        frame = CANFrame(msg.arbitration_id, bytearray(msg.data), msg.is_extended_id,
                         ts_real=msg.timestamp or None, canfd=msg.is_fd)
        self._rx_hook(frame)
        return frame

    def close(self) -> None:
        """Shut the bus down (idempotent)."""
        self.bus.shutdown()


def make_driver(spec: str | IfaceSpec | can.BusABC) -> PythonCanDriver:
    """A :class:`PythonCanDriver` on the bus named by ``spec``.

    Parameters
    ----------
    spec : str, IfaceSpec or can.BusABC
        The bus, or its spec.

    Returns
    -------
    PythonCanDriver
        The driver.
    """
    return PythonCanDriver(spec)


def make_node(spec: str | IfaceSpec | can.BusABC, node_id: int | None = None,
              **node_kwargs) -> dronecan.node.Node:
    """A stock ``dronecan.node.Node`` on :class:`PythonCanDriver` (``spin(timeout_s)`` works).

    Parameters
    ----------
    spec : str, IfaceSpec or can.BusABC
        The bus.
    node_id : int or None
        1..127, or None for a passive (anonymous) node.
    **node_kwargs
        Passed to ``dronecan.node.Node``.

    Returns
    -------
    dronecan.node.Node
        The node.
    """
    return dronecan.node.Node(make_driver(spec), node_id=node_id, **node_kwargs)
