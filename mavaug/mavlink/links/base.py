"""What every link shares: connection strings, :class:`LinkError` and the monotonic clock.

The transports of this wing (:mod:`~mavaug.mavlink.links.udp`,
:mod:`~mavaug.mavlink.links.tcp`, :mod:`~mavaug.mavlink.links.serial_port`, and
:mod:`~mavaug.mavlink.links.stream` under the last two) import this module and never one
another; :mod:`~mavaug.mavlink.links.connect` picks the transport for a string
(``pyproject.toml``'s import-linter contracts keep it so).

Connection strings (the MAVProxy / mavutil spelling; docs/INTEGRATION.md, Links):

- ``udp:HOST:PORT`` (alias ``udpin:``): bind HOST:PORT and answer whoever is heard;
- ``udpout:HOST:PORT``: send to HOST:PORT from an ephemeral local port;
- ``tcp:HOST:PORT``: connect, and reconnect with backoff when the peer goes;
- ``tcpin:[HOST:]PORT``: listen (one or more clients);
- ``serial:DEVICE[:BAUD]``, or a plain device path (``/dev/ttyACM0``) with the baud apart;
- ``pty:[BAUD]``: a pseudo-terminal pair, the vehicle's side (``sitl-plant``).

The clock is :func:`time.monotonic` (s), the one both programs run on; :func:`sleep_until`
waits for a deadline on it. No sockets and no MAVLink here.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

monotonic = time.monotonic
monotonic_ns = time.monotonic_ns

SCHEMES = {"udp": "bind", "udpin": "bind", "udpout": "out", "tcp": "out", "tcpin": "bind",
           "serial": "out", "pty": "bind"}
STREAM_SCHEMES = ("tcp", "tcpin", "serial", "pty")
#: a serial link's baud when none is given (the usual companion port's)
DEFAULT_BAUD = 921600
#: the bauds a serial URL may name (pyserial takes any on Linux; these bound typos)
BAUD_RANGE = (1200, 20_000_000)


class LinkError(ConnectionError):
    """A connection string is malformed, or its socket cannot be opened."""


@dataclass(frozen=True)
class Endpoint:
    """A parsed connection string."""

    scheme: str  # "udp" (bind), "udpout", "tcp", "tcpin", "serial", "pty"
    host: str    # serial: the device; pty: ""
    port: int    # serial and pty: the baud

    @property
    def binds(self) -> bool:
        return SCHEMES[self.scheme] == "bind"

    @property
    def stream(self) -> bool:
        return self.scheme in STREAM_SCHEMES

    def __str__(self) -> str:
        if self.scheme == "pty":
            return f"pty:{self.port}"
        return f"{self.scheme}:{self.host}:{self.port}"


_FORMS = ("udp:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:[HOST:]PORT, "
          "serial:DEVICE[:BAUD] or a device path")


def _baud(url, text, baud) -> int:
    if text is None or text == "":
        return DEFAULT_BAUD if baud is None else _baud(url, str(baud), None)
    try:
        b = int(text)
    except ValueError:
        raise LinkError(f"connection string {url!r}: baud {text!r} is not a number") from None
    lo, hi = BAUD_RANGE
    if not lo <= b <= hi:
        raise LinkError(f"connection string {url!r}: baud {b} outside {lo}..{hi}")
    return b


def parse_url(url: str, baud: int | None = None) -> Endpoint:
    """A connection string (module docstring) -> :class:`Endpoint`.

    Parameters
    ----------
    url : str
        The connection string.
    baud : int, optional
        A serial link's baud when the string names none (``--baud``); default 921600.

    Returns
    -------
    Endpoint
        The scheme, host (a serial link's device) and port (a serial link's baud).

    Raises
    ------
    LinkError
        The string is not one of those forms, the port is not in 1..65535 (0 is allowed for
        ``udp:`` and ``tcpin:`` and means any free port), or the baud is not a number in
        1200..20000000.
    """
    url = str(url)
    low = url.lower()
    if url.startswith("/") or low.startswith("serial:"):
        dev = url[7:] if low.startswith("serial:") else url
        head, sep, tail = dev.rpartition(":")
        if sep and tail.isdigit():
            dev, b = head, _baud(url, tail, None)
            if baud is not None and b != baud:
                raise LinkError(f"connection string {url!r}: baud {b} differs from --baud {baud}")
        else:
            b = _baud(url, None, baud)
        if not dev:
            raise LinkError(f"connection string {url!r}: no serial device named")
        return Endpoint("serial", dev, b)
    if low.startswith("pty:") or low == "pty":
        return Endpoint("pty", "", _baud(url, url[4:], baud))
    parts = url.split(":")
    if parts[0].lower() == "tcpin" and len(parts) == 2:
        parts = ["tcpin", "0.0.0.0", parts[1]]
    if len(parts) != 3 or parts[0].lower() not in SCHEMES:
        raise LinkError(f"connection string {url!r}: expected {_FORMS}")
    scheme, host, port_s = parts[0].lower(), parts[1] or "0.0.0.0", parts[2]
    if scheme == "udpin":
        scheme = "udp"
    try:
        port = int(port_s)
    except ValueError:
        raise LinkError(f"connection string {url!r}: port {port_s!r} is not a number") from None
    lo = 0 if scheme in ("udp", "tcpin") else 1
    if not lo <= port <= 65535:
        raise LinkError(f"connection string {url!r}: port {port} outside {lo}..65535")
    return Endpoint(scheme, host, port)




def sleep_until(deadline_s: float, clock=monotonic) -> None:
    """Sleep until the monotonic clock reaches ``deadline_s`` (coarse sleep, then a short spin).

    Parameters
    ----------
    deadline_s : float
        The deadline on ``clock``, s.
    clock : callable
        The clock, s.
    """
    while True:
        left = deadline_s - clock()
        if left <= 0.0:
            return
        if left > 0.0015:
            time.sleep(left - 0.001)
