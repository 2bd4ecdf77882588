"""TCP links: ``tcp:HOST:PORT`` (a client that reconnects) and ``tcpin:[HOST:]PORT`` (a server).

Both are :class:`~mavaug.mavlink.links.stream.StreamLink`: whole frames out of the byte stream,
non-blocking writes with a bounded TX queue (see that module). TCP_NODELAY is set, so a tick's
frames leave in one segment instead of waiting for the previous segment's ACK.
"""

from __future__ import annotations

import errno
import select
import socket
import time

from mavaug.mavlink.links.base import LinkError, monotonic
from mavaug.mavlink.links.stream import BACKOFF_FIRST_S, BACKOFF_MAX_S, StreamConn, StreamLink

#: a TCP server's connection that sent no valid frame within this is closed, s
HELLO_TIMEOUT_S = 3.0
#: connections a TCP server holds at most while they have sent no valid frame
MAX_PENDING = 32
#: the listen backlog: a full one drops a SYN, and the client retries only after 1 s, so it is
#: kept deep enough for a connect flood (the accept loop empties it, closing what it must)
LISTEN_BACKLOG = 1024
#: connections one service call accepts at most (a connect flood cannot stall a tick)
ACCEPTS_PER_SERVICE = 64


class TcpClientLink(StreamLink):
    """``tcp:HOST:PORT``: connect to a TCP server (ArduPilot's SITL on 5760, ``sitl-plant --out
    tcpin:...``); when the peer goes, reconnect after 0.1 s, doubling to 2 s between tries."""

    def __init__(self, endpoint, tx_queue_bytes: int = 65536):
        super().__init__(tx_queue_bytes)
        self.endpoint = endpoint
        self.addr = ("tcp", endpoint.host, endpoint.port)
        try:
            self._target = (socket.gethostbyname(endpoint.host), endpoint.port)
        except OSError as exc:
            raise LinkError(f"{endpoint}: cannot resolve host {endpoint.host!r}: {exc}") from None
        self._pending = None      # a socket whose connect is under way
        self._next_try = 0.0
        self._backoff = BACKOFF_FIRST_S
        self.service()

    @property
    def connected(self) -> bool:
        return bool(self.conns)

    @property
    def local_address(self) -> tuple:
        if self.conns:
            return self.conns[0].sock.getsockname()
        return ("0.0.0.0", 0)

    def peers(self, now: float | None = None) -> list:
        return [self.addr] if self.conns else []

    def _extra_wait(self) -> list:
        return []

    def _lost(self, conn: StreamConn) -> None:
        self._drop_conn(conn)
        self._next_try = monotonic() + self._backoff
        self._backoff = min(BACKOFF_MAX_S, self._backoff * 2.0)

    def service(self, now: float | None = None) -> None:
        if not self.conns:
            now = monotonic() if now is None else now
            if self._pending is None and now >= self._next_try:
                s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                s.setblocking(False)
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                rc = s.connect_ex(self._target)
                if rc in (0, errno.EINPROGRESS, errno.EALREADY, errno.EWOULDBLOCK):
                    self._pending = s
                else:
                    s.close()
                    self._next_try = now + self._backoff
                    self._backoff = min(BACKOFF_MAX_S, self._backoff * 2.0)
            if self._pending is not None:
                s = self._pending
                if select.select((), (s,), (), 0.0)[1]:
                    self._pending = None
                    err = s.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
                    if err:
                        s.close()
                        self._next_try = now + self._backoff
                        self._backoff = min(BACKOFF_MAX_S, self._backoff * 2.0)
                    else:
                        self._backoff = BACKOFF_FIRST_S
                        self._add_conn(s.fileno(), self.addr, sock=s)
        self._flush_all()

    def wait_fds(self) -> list:
        if self.conns:
            return super().wait_fds()
        return []   # nothing to read while (re)connecting: recv sleeps in short steps

    def recv(self, timeout_s: float | None = 0.0):
        if self.conns:
            return super().recv(timeout_s)
        end = None if timeout_s is None else monotonic() + max(0.0, timeout_s)
        while not self.conns:
            self.service()
            left = None if end is None else end - monotonic()
            if left is not None and left <= 0.0:
                return None
            if self._pending is not None:
                select.select((), (self._pending,), (), min(left or 0.05, 0.05))
            elif not self.conns:
                time.sleep(min(left if left is not None else 0.05, 0.05,
                               max(0.0, self._next_try - monotonic()) + 1e-4))
        return super().recv(None if end is None else max(0.0, end - monotonic()))

    def close(self) -> None:
        super().close()
        if self._pending is not None:
            self._pending.close()
            self._pending = None


class TcpServerLink(StreamLink):
    """``tcpin:[HOST:]PORT``: listen, and keep slots free for real MAVLink peers.

    A new connection is *pending* until the caller says a valid frame came from it
    (:meth:`note_peer`: the decoder accepted something); then it is *proven*. Slots:

    - at most ``max_pending`` pending connections; a newcomer beyond that closes the oldest
      pending one that never sent a byte, else the oldest (``pending_evicted``), so idle or
      churning connections cannot lock a real peer out, they only push each other out;
    - a pending connection that sent no valid frame within ``hello_timeout_s`` is closed
      (``idle_closed``);
    - at most ``max_clients - 1`` proven peers that are not the companion; one more slot (two
      connections: a reconnect may overlap the old one) is kept for the companion, which the
      caller names (:meth:`note_companion`: its HEARTBEAT, type and identity) before it notes
      the peer; a peer proven beyond its slots is closed (``refused_full``).

    ``greet``: a callable returning bytes written to every accepted connection at once (the
    vehicle's HEARTBEAT, so a client that waits for it answers at once and proves itself).
    Every refusal is counted in :attr:`stats` (``refused`` is their sum).
    """

    def __init__(self, endpoint, max_clients: int = 8, tx_queue_bytes: int = 65536,
                 max_pending: int = MAX_PENDING, hello_timeout_s: float = HELLO_TIMEOUT_S):
        super().__init__(tx_queue_bytes)
        self.endpoint = endpoint
        self.max_clients = max(2, int(max_clients))
        self.max_pending = max(1, int(max_pending))
        self.hello_timeout_s = float(hello_timeout_s)
        self.greet = None
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((socket.gethostbyname(endpoint.host), endpoint.port))
            s.listen(LISTEN_BACKLOG)
            s.setblocking(False)
        except OSError as exc:
            s.close()
            raise LinkError(f"{endpoint}: cannot listen: {exc.strerror or exc}") from None
        self.listener = s
        self.stats.update(pending_evicted=0, idle_closed=0, refused_full=0)
        self._pending: dict = {}        # pending connection -> accepted at (s), oldest first
        self._proven: set = set()
        self._companion: set = set()    # addresses the caller named the companion's

    @property
    def refused(self) -> int:
        """Connections closed by the slot rules (pending evicted, idle, over the limit)."""
        st = self.stats
        return st["pending_evicted"] + st["idle_closed"] + st["refused_full"]

    @property
    def local_address(self) -> tuple:
        return self.listener.getsockname()

    def _extra_wait(self) -> list:
        return [self.listener.fileno()]

    def _drop_conn(self, conn: StreamConn) -> None:
        self._pending.pop(conn, None)
        self._proven.discard(conn)
        super()._drop_conn(conn)

    def note_companion(self, addr) -> None:
        """The peer at ``addr`` is the companion (its HEARTBEAT): it may take the kept slot.

        Parameters
        ----------
        addr : tuple
            The connection's address.
        """
        if len(self._companion) > 64:
            self._companion.clear()
        self._companion.add(addr)

    def note_peer(self, addr, now: float | None = None) -> bool:
        for c in self.conns:
            if c.addr == addr and c in self._pending:
                comp = addr in self._companion
                n_comp = sum(1 for p in self._proven if p.addr in self._companion)
                if (n_comp < 2) if comp else (len(self._proven) - n_comp < self.max_clients - 1):
                    del self._pending[c]
                    self._proven.add(c)
                else:
                    self.stats["refused_full"] += 1
                    self._drop_conn(c)
                    return False
                break
        return super().note_peer(addr, now)

    def _make_room(self) -> None:
        """Free a pending slot: read what the pending connections sent (one that has closed
        goes, uncounted: it left), else close the oldest that never sent a byte, else the
        oldest (``pending_evicted``). So idle and connect-and-close churn push out each other,
        not a peer that answered the greeting."""
        pending, st = self._pending, self.stats
        for c in tuple(pending):
            before = st["rx_bytes"]
            if not c.read(st):
                self._drop_conn(c)
            elif st["rx_bytes"] > before:
                c.spoke = True
        if len(pending) < self.max_pending:
            return
        victim = next((c for c in pending if not getattr(c, "spoke", False)), None)
        st["pending_evicted"] += 1
        self._drop_conn(victim if victim is not None else next(iter(pending)))

    def _read_ready(self, fds) -> None:
        st = self.stats
        for c in tuple(self.conns):
            if c.fd in fds:
                before = st["rx_bytes"]
                if not c.read(st):
                    self._lost(c)
                elif st["rx_bytes"] > before:
                    c.spoke = True

    def service(self, now: float | None = None) -> None:
        now = monotonic() if now is None else now
        pending = self._pending
        for _ in range(ACCEPTS_PER_SERVICE):
            try:
                c, addr = self.listener.accept()
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            if len(pending) >= self.max_pending:
                self._make_room()
            c.setblocking(False)
            c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            conn = self._add_conn(c.fileno(), addr, sock=c)
            pending[conn] = now
            if self.greet is not None:
                conn.write(self.greet(), self.stats)
        while pending:
            conn, t = next(iter(pending.items()))
            if now - t < self.hello_timeout_s:
                break
            self.stats["idle_closed"] += 1
            self._drop_conn(conn)
        self._flush_all()

    def close(self) -> None:
        super().close()
        self.listener.close()
