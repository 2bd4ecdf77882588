"""Links from connection strings, UDP here, and the monotonic clock both programs run on.

Connection strings (the MAVProxy / mavutil spelling); the byte-stream ones open the links of
:mod:`mavaug.mavlink.link_stream` and :mod:`mavaug.mavlink.link_serial` (docs/INTEGRATION.md,
Links):

- ``tcp:HOST:PORT``: connect, and reconnect with backoff when the peer goes;
- ``tcpin:[HOST:]PORT``: listen (one or more clients);
- ``serial:DEVICE[:BAUD]``, or a plain device path (``/dev/ttyACM0``) with the baud apart;
- ``pty:[BAUD]``: a pseudo-terminal pair, the vehicle's side (``sitl-plant``);

- ``udp:HOST:PORT`` (alias ``udpin:``): bind HOST:PORT and answer whoever is heard. A peer is
  *learned* only when the caller says a datagram from it was valid (:meth:`UdpLink.note_peer`),
  so garbage from a stranger never turns into a telemetry stream towards it. Peers not heard for
  ``peer_ttl_s`` are forgotten; at most ``max_peers`` are kept.
- ``udpout:HOST:PORT``: send to HOST:PORT from an ephemeral local port; replies from anywhere are
  received (like mavutil's ``udpout``).

Unlike mavutil's ``udpin``, nothing sent before a peer is known is silently lost: :meth:`send`
returns how many peers it reached (0 = none known yet). Sockets are non-blocking; waiting is
``select`` with a (sub-millisecond capable) timeout. No MAVLink here: bytes in, bytes out.
"""

from __future__ import annotations

import errno
import select
import socket
import time
from dataclasses import dataclass

monotonic = time.monotonic
monotonic_ns = time.monotonic_ns

SCHEMES = {"udp": "bind", "udpin": "bind", "udpout": "out", "tcp": "out", "tcpin": "bind",
           "serial": "out", "pty": "bind"}
STREAM_SCHEMES = ("tcp", "tcpin", "serial", "pty")
MAX_DATAGRAM = 65535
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
    baud : int, optional
        A serial link's baud when the string names none (``--baud``); default 921600.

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


class UdpLink:
    """One UDP socket, bound (``udp:``) or aimed at a fixed peer (``udpout:``).

    Parameters
    ----------
    url : str or Endpoint
        The connection string.
    rcvbuf_bytes : int
        SO_RCVBUF to ask for (bursts and floods must not overflow the kernel queue quietly).
    peer_ttl_s : float
        A bound link forgets a peer not heard for this long.
    max_peers : int
        A bound link keeps at most this many peers (the least recently heard goes first).

    Attributes
    ----------
    stats : dict
        ``rx``, ``tx`` datagrams, ``rx_bytes``, ``tx_bytes``, ``tx_errors``.
    """

    def __init__(self, url, rcvbuf_bytes: int = 1 << 21, peer_ttl_s: float = 10.0,
                 max_peers: int = 8):
        self.endpoint = url if isinstance(url, Endpoint) else parse_url(url)
        self.peer_ttl_s = peer_ttl_s
        self.max_peers = max_peers
        self._peers: dict = {}  # addr -> last heard (monotonic s)
        self.stats = {"rx": 0, "tx": 0, "rx_bytes": 0, "tx_bytes": 0, "tx_errors": 0}
        ep = self.endpoint
        try:
            addr = (socket.gethostbyname(ep.host), ep.port)
        except OSError as exc:
            raise LinkError(f"{ep}: cannot resolve host {ep.host!r}: {exc}") from None
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf_bytes)
            except OSError:
                pass
            if ep.binds:
                sock.bind(addr)
                self._fixed = None
            else:
                sock.bind(("0.0.0.0" if addr[0] != "127.0.0.1" else "127.0.0.1", 0))
                self._fixed = addr
            sock.setblocking(False)
        except OSError as exc:
            sock.close()
            raise LinkError(f"{ep}: cannot open the socket: {exc.strerror or exc}") from None
        self.sock = sock
        self._rl = (sock,)

    # -- introspection
    @property
    def url(self) -> str:
        return str(self.endpoint)

    @property
    def local_address(self) -> tuple:
        return self.sock.getsockname()

    def fileno(self) -> int:
        return self.sock.fileno()

    def peers(self, now: float | None = None) -> list:
        """Addresses this link sends to: the fixed one (udpout), or the live learned ones."""
        if self._fixed is not None:
            return [self._fixed]
        now = monotonic() if now is None else now
        dead = [a for a, t in self._peers.items() if now - t > self.peer_ttl_s]
        for a in dead:
            del self._peers[a]
        return list(self._peers)

    def note_peer(self, addr, now: float | None = None) -> bool:
        """Tell a bound link that ``addr`` sent something valid: answer it from now on.
        True if ``addr`` is a new peer."""
        if self._fixed is not None or addr is None:
            return False
        now = monotonic() if now is None else now
        peers = self._peers
        new = addr not in peers
        if new and len(peers) >= self.max_peers:
            del peers[min(peers, key=peers.get)]
        peers[addr] = now
        return new

    # -- I/O
    def recv(self, timeout_s: float | None = 0.0):
        """One datagram as ``(bytes, addr)``, or None if none came within ``timeout_s``
        (0 = do not wait, None = wait forever)."""
        try:
            data, addr = self.sock.recvfrom(MAX_DATAGRAM)
        except BlockingIOError:
            if timeout_s == 0.0:
                return None
            if timeout_s is not None and timeout_s < 0.0:
                return None
            if not select.select(self._rl, (), (), timeout_s)[0]:
                return None
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, ConnectionRefusedError):
                return None
        except ConnectionRefusedError:  # an ICMP error from an earlier send; nothing to read
            return None
        self.stats["rx"] += 1
        self.stats["rx_bytes"] += len(data)
        return data, addr

    def recv_polling(self, until_s: float):
        """One datagram as ``(bytes, addr)``, polling the socket without sleeping until the
        monotonic clock reaches ``until_s`` (:mod:`mavaug.mavlink.spin`); None if none came."""
        recvfrom, stats = self.sock.recvfrom, self.stats
        while True:
            try:
                data, addr = recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, ConnectionRefusedError):
                if monotonic() >= until_s:
                    return None
                continue
            stats["rx"] += 1
            stats["rx_bytes"] += len(data)
            return data, addr

    def sendto(self, data: bytes, addr) -> bool:
        """Send one datagram to ``addr``; False (counted) if the kernel refused it."""
        try:
            self.sock.sendto(data, addr)
        except OSError as exc:
            if exc.errno not in (errno.ECONNREFUSED, errno.EAGAIN, errno.ENOBUFS,
                                 errno.EHOSTUNREACH, errno.ENETUNREACH, errno.EPERM):
                raise
            self.stats["tx_errors"] += 1
            return False
        self.stats["tx"] += 1
        self.stats["tx_bytes"] += len(data)
        return True

    def send(self, data: bytes, now: float | None = None) -> int:
        """Send one datagram to every peer (:meth:`peers`); returns how many it reached."""
        k = 0
        for addr in self.peers(now):
            k += self.sendto(data, addr)
        return k

    def close(self) -> None:
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self) -> str:
        return f"UdpLink({self.url!s}, local={self.local_address})"

    def wait_fds(self) -> list:
        return [self.sock]

    def has_pending(self) -> bool:
        return False

    def wants_flush(self) -> bool:
        return False

    def service(self, now: float | None = None) -> None:
        pass


def open_link(url, baud: int | None = None, **kw):
    """The link for a connection string: :class:`UdpLink`, or a stream link (TCP client or
    server, serial port, pseudo-terminal); raises :class:`LinkError` with the reason.
    ``kw`` goes to :class:`UdpLink`."""
    ep = url if isinstance(url, Endpoint) else parse_url(url, baud)
    if not ep.stream:
        return UdpLink(ep, **kw)
    from mavaug.mavlink import link_serial, link_tcp
    if ep.scheme == "tcp":
        return link_tcp.TcpClientLink(ep)
    if ep.scheme == "tcpin":
        return link_tcp.TcpServerLink(ep)
    if ep.scheme == "serial":
        return link_serial.SerialLink(ep)
    return link_serial.PtyLink(ep)


class Poller:
    """Wait on several links at once (the plant's ``--out`` links), datagram or stream."""

    def __init__(self, links):
        self.links = list(links)
        self._static = all(type(ln) is UdpLink for ln in self.links)
        self._socks = [ln.sock for ln in self.links] if self._static else []
        self._by_fd = {ln.sock: ln for ln in self.links} if self._static else {}

    def wait(self, timeout_s: float | None) -> list:
        """The links with something to read (empty list on timeout); sub-millisecond timeouts
        are honoured (select, not poll). A stream link with whole frames in user space is
        ready at once; one with a TX queue to pace out wakes the wait every millisecond."""
        if timeout_s is not None and timeout_s < 0.0:
            timeout_s = 0.0
        if self._static:
            return [self._by_fd[s] for s in select.select(self._socks, (), (), timeout_s)[0]]
        end = None if timeout_s is None else monotonic() + timeout_s
        while True:
            flushing = False
            for ln in self.links:
                if ln.wants_flush():
                    ln.service()  # a paced TX queue goes out while we wait
                    flushing = flushing or ln.wants_flush()
            ready = [ln for ln in self.links if ln.has_pending()]
            if ready:
                return ready
            by_fd = {}
            for ln in self.links:
                for fd in ln.wait_fds():
                    by_fd[fd] = ln
            left = None if end is None else max(0.0, end - monotonic())
            if flushing:
                left = 0.001 if left is None else min(left, 0.001)
            got = select.select(list(by_fd), (), (), left)[0]
            if got:
                out = []
                for fd in got:
                    if by_fd[fd] not in out:
                        out.append(by_fd[fd])
                return out
            if end is not None and monotonic() >= end:
                return []


def sleep_until(deadline_s: float, clock=monotonic) -> None:
    """Sleep until the monotonic clock reaches ``deadline_s`` (coarse sleep, then a short spin)."""
    while True:
        left = deadline_s - clock()
        if left <= 0.0:
            return
        if left > 0.0015:
            time.sleep(left - 0.001)


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port that was free a moment ago (for tests and the demo)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind((host, 0))
        return s.getsockname()[1]
    finally:
        s.close()
