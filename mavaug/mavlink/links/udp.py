"""UDP links: ``udp:HOST:PORT`` (bind and answer whoever is heard) and ``udpout:HOST:PORT``.

- ``udp:HOST:PORT`` (alias ``udpin:``): bind HOST:PORT and answer whoever is heard. A peer is
  *learned* only when the caller says a datagram from it was valid (:meth:`UdpLink.note_peer`),
  so garbage from a stranger never turns into a telemetry stream towards it. Peers not heard for
  ``peer_ttl_s`` are forgotten; at most ``max_peers`` are kept.
- ``udpout:HOST:PORT``: send to HOST:PORT from an ephemeral local port; replies from anywhere are
  received (like mavutil's ``udpout``).

Unlike mavutil's ``udpin``, nothing sent before a peer is known is silently lost: :meth:`send`
returns how many peers it reached (0 = none known yet). Sockets are non-blocking; waiting is
``select`` with a (sub-millisecond capable) timeout. No MAVLink here: bytes in, bytes out. The
connection strings, :class:`~mavaug.mavlink.links.base.LinkError` and the clock are
:mod:`mavaug.mavlink.links.base`; the other transports are not imported here.
"""

from __future__ import annotations

import errno
import select
import socket

from mavaug.mavlink.links.base import Endpoint, LinkError, monotonic, parse_url

MAX_DATAGRAM = 65535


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
        """The socket's file descriptor (for select).

        Returns
        -------
        int
            The descriptor.
        """
        return self.sock.fileno()

    def peers(self, now: float | None = None) -> list:
        """Addresses this link sends to: the fixed one (udpout), or the live learned ones.

        Parameters
        ----------
        now : float, optional
            Monotonic time, s (default: now).

        Returns
        -------
        list of tuple
            The addresses (learned ones unheard for ``peer_ttl_s`` dropped).
        """
        if self._fixed is not None:
            return [self._fixed]
        now = monotonic() if now is None else now
        dead = [a for a, t in self._peers.items() if now - t > self.peer_ttl_s]
        for a in dead:
            del self._peers[a]
        return list(self._peers)

    def note_peer(self, addr, now: float | None = None) -> bool:
        """Tell a bound link that ``addr`` sent something valid: answer it from now on.
        True if ``addr`` is a new peer.

        Parameters
        ----------
        addr : tuple or None
            The sender's address.
        now : float, optional
            Monotonic time, s (default: now).

        Returns
        -------
        bool
            ``addr`` is new (the oldest peer goes when ``max_peers`` are held).
        """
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
        (0 = do not wait, None = wait forever).

        Parameters
        ----------
        timeout_s : float or None
            The wait, s.

        Returns
        -------
        (bytes, tuple) or None
            The datagram and its sender.
        """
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
        monotonic clock reaches ``until_s`` (:mod:`mavaug.mavlink.links.spin`); None if none
        came.

        Parameters
        ----------
        until_s : float
            Monotonic deadline, s.

        Returns
        -------
        (bytes, tuple) or None
            The datagram and its sender.
        """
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
        """Send one datagram to ``addr``; False (counted) if the kernel refused it.

        Parameters
        ----------
        data : bytes
            The datagram.
        addr : tuple
            The receiver.

        Returns
        -------
        bool
            Sent.

        Raises
        ------
        OSError
            A send error other than the kernel refusing (ECONNREFUSED, EAGAIN, ENOBUFS, unreachable,
            EPERM).
        """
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
        """Send one datagram to every peer (:meth:`peers`).

        Parameters
        ----------
        data : bytes
            The datagram (whole MAVLink frames).
        now : float, optional
            The monotonic time, s, against which peers expire (default: now).

        Returns
        -------
        int
            How many peers it reached (0: none known yet, or the kernel refused it).
        """
        k = 0
        for addr in self.peers(now):
            k += self.sendto(data, addr)
        return k

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self) -> str:
        return f"UdpLink({self.url!s}, local={self.local_address})"

    def wait_fds(self) -> list:
        """What to select on for input.

        Returns
        -------
        list
            The socket.
        """
        return [self.sock]

    def has_pending(self) -> bool:
        """Whether input is buffered in the link beyond its socket's (never, for UDP).

        Returns
        -------
        bool
            False.
        """
        return False

    def wants_flush(self) -> bool:
        """Whether output waits in the link for :meth:`service` (never, for UDP).

        Returns
        -------
        bool
            False.
        """
        return False

    def service(self, now: float | None = None) -> None:
        """Nothing to do: a datagram leaves at :meth:`sendto`.

        Parameters
        ----------
        now : float, optional
            Monotonic time, s.
        """


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port that was free a moment ago (for tests and the demo).

    Parameters
    ----------
    host : str
        The address to bind.

    Returns
    -------
    int
        The port.
    """
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind((host, 0))
        return s.getsockname()[1]
    finally:
        s.close()
