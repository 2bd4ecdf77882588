"""TCP links: ``tcp:HOST:PORT`` (a client that reconnects) and ``tcpin:[HOST:]PORT`` (a server).

Both are :class:`~mavaug.mavlink.link_stream.StreamLink`: whole frames out of the byte stream,
non-blocking writes with a bounded TX queue (see that module). TCP_NODELAY is set, so a tick's
frames leave in one segment instead of waiting for the previous segment's ACK.
"""

from __future__ import annotations

import errno
import select
import socket
import time

from mavaug.mavlink.link_stream import (BACKOFF_FIRST_S, BACKOFF_MAX_S, StreamConn, StreamLink,
                                        monotonic)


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
            from mavaug.mavlink.link import LinkError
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
    """``tcpin:[HOST:]PORT``: listen; serve up to ``max_clients`` clients at once (the oldest is
    not dropped: a client beyond the limit is refused by closing it)."""

    def __init__(self, endpoint, max_clients: int = 8, tx_queue_bytes: int = 65536):
        super().__init__(tx_queue_bytes)
        self.endpoint = endpoint
        self.max_clients = max_clients
        from mavaug.mavlink.link import LinkError
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((socket.gethostbyname(endpoint.host), endpoint.port))
            s.listen(8)
            s.setblocking(False)
        except OSError as exc:
            s.close()
            raise LinkError(f"{endpoint}: cannot listen: {exc.strerror or exc}") from None
        self.listener = s
        self.refused = 0

    @property
    def local_address(self) -> tuple:
        return self.listener.getsockname()

    def _extra_wait(self) -> list:
        return [self.listener.fileno()]

    def service(self, now: float | None = None) -> None:
        while True:
            try:
                c, addr = self.listener.accept()
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            if len(self.conns) >= self.max_clients:
                c.close()
                self.refused += 1
                continue
            c.setblocking(False)
            c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._add_conn(c.fileno(), addr, sock=c)
        self._flush_all()

    def close(self) -> None:
        super().close()
        self.listener.close()
