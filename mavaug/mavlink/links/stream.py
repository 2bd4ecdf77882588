"""Byte-stream links (TCP, serial ports, pseudo-terminals) with the datagram links' interface.

A stream link looks to its caller like :class:`~mavaug.mavlink.links.udp.UdpLink`: :meth:`recv`
returns ``(data, addr)`` where ``data`` is whole MAVLink frames (found by
:class:`~mavaug.mavlink.codec.stream_framer.StreamFramer`, at most one of each message per call, so
one call holds at most one of the vehicle's ticks), and :meth:`send` / :meth:`sendto` /
:meth:`peers` / :meth:`note_peer` mean what they mean there. The decoder is handed those frames
unchanged: its counters, allow-list, signing and field validation apply as on UDP.

- ``addr`` is fixed per connection: ``("tcp", HOST, PORT)`` for a TCP client (the same across
  reconnects), the client's ``(HOST, PORT)`` on a TCP server, ``("serial", DEVICE)`` on a port.
- Writes are non-blocking. What the kernel does not take waits in a per-connection queue of at
  most ``tx_queue_bytes``; a write that would overflow it is dropped whole (``tx_dropped``), as
  a flight controller's MAVLink sender skips a message its TX buffer has no room for. The
  queue goes out on the next call of any method (and :meth:`service`).
- A paced link (``bytes_per_s``) hands the kernel at most that many bytes a second (a token
  bucket of ``tx_queue_bytes``) and takes at most that many from it (a bucket of 4 ms of the
  rate; the rest waits in the kernel, whose buffer then fills, so the peer's writes back up):
  the pseudo-terminal of ``sitl-plant --out pty:BAUD`` uses it to move bytes no faster than a
  UART at BAUD (8N1: BAUD/10 bytes/s) either way, because a pty itself has no speed.

Subclasses: the TCP client and server in :mod:`mavaug.mavlink.links.tcp`, the serial port and
the pseudo-terminal in :mod:`mavaug.mavlink.links.serial_port`.
"""

from __future__ import annotations

import errno
import os
import select
import time
from collections import Counter

from mavaug.mavlink.codec.stream_framer import MAX_BUFFER_BYTES, StreamFramer
from mavaug.mavlink.links.base import monotonic

#: how much one read takes from the kernel at most (bytes)
READ_BYTES = 1 << 16
#: TCP client reconnect: first wait and the longest (s)
BACKOFF_FIRST_S = 0.1
BACKOFF_MAX_S = 2.0
_WOULD_BLOCK = (errno.EAGAIN, errno.EWOULDBLOCK, errno.EINTR)
#: at close, how long a paced link goes on handing its queue to the kernel (and a pty waits
#: for its reader) at most, s
LINGER_S = 0.25


class StreamConn:
    """One byte stream (a socket or a descriptor): its framer, its TX queue and its pacing."""

    def __init__(self, fd: int, addr, drops: Counter, tx_queue_bytes: int,
                 bytes_per_s: float | None = None, sock=None):
        self.fd = fd
        self.sock = sock
        self.addr = addr
        self.framer = StreamFramer(drops=drops, max_buffer_bytes=MAX_BUFFER_BYTES)
        self.out = bytearray()
        self.tx_queue_bytes = int(tx_queue_bytes)
        self.bytes_per_s = bytes_per_s
        self._tokens = float(tx_queue_bytes)
        self._t_tokens = monotonic()
        self._rx_depth = None if bytes_per_s is None else max(64.0, bytes_per_s * 0.004)
        self._rx_tokens = self._rx_depth
        self._t_rx = self._t_tokens
        self.closed = False

    def rx_allowance(self) -> int:
        """Bytes a read may take now (a paced link's bucket; else :data:`READ_BYTES`).

        Returns
        -------
        int
            Bytes.
        """
        if self._rx_depth is None:
            return READ_BYTES
        now = monotonic()
        self._rx_tokens = min(self._rx_depth,
                              self._rx_tokens + (now - self._t_rx) * self.bytes_per_s)
        self._t_rx = now
        return int(self._rx_tokens)

    def read(self, stats: dict) -> bool:
        """Take what the kernel has into the framer; False once the peer has gone (EOF, EIO).

        Parameters
        ----------
        stats : dict
            The link's counters, updated.

        Returns
        -------
        bool
            The connection is still up.
        """
        n = self.rx_allowance()
        if n <= 0:
            return True
        try:
            data = os.read(self.fd, n)
        except BlockingIOError:
            return True
        except OSError as exc:
            if exc.errno in _WOULD_BLOCK:
                return True
            return False       # EIO: a pty whose other side closed; ECONNRESET
        if not data:
            return False
        if self._rx_depth is not None:
            self._rx_tokens -= len(data)
        stats["rx_bytes"] += len(data)
        self.framer.feed(data)
        return True

    def write(self, data: bytes, stats: dict) -> bool:
        """Queue ``data`` whole, or drop it whole if the queue has no room; then flush.

        Parameters
        ----------
        data : bytes
            Whole frames.
        stats : dict
            The link's counters, updated.

        Returns
        -------
        bool
            Queued (False: dropped, counted in ``tx_dropped``).
        """
        if len(self.out) + len(data) > self.tx_queue_bytes:
            stats["tx_dropped"] += 1
            stats["tx_dropped_bytes"] += len(data)
            self.flush(stats)
            return False
        self.out += data
        stats["tx"] += 1
        self.flush(stats)
        return True

    def flush(self, stats: dict) -> bool:
        """Hand the queue to the kernel (as far as it and the pacing allow); False when the
        connection failed.

        Parameters
        ----------
        stats : dict
            The link's counters, updated.

        Returns
        -------
        bool
            The connection is still up.
        """
        out = self.out
        if not out:
            return True
        n = len(out)
        if self.bytes_per_s is not None:
            now = monotonic()
            self._tokens = min(float(self.tx_queue_bytes),
                               self._tokens + (now - self._t_tokens) * self.bytes_per_s)
            self._t_tokens = now
            n = min(n, int(self._tokens))
            if n <= 0:
                return True
        try:
            k = os.write(self.fd, out[:n])
        except BlockingIOError:
            return True
        except OSError as exc:
            if exc.errno in _WOULD_BLOCK:
                return True
            stats["tx_errors"] += 1
            return False
        del out[:k]
        if self.bytes_per_s is not None:
            self._tokens -= k
        stats["tx_bytes"] += k
        return True


class StreamLink:
    """The common part of the stream links: connections, framing, rates; see the module.

    Attributes
    ----------
    stats : dict
        ``rx`` calls that returned frames, ``tx`` writes queued, ``rx_bytes``, ``tx_bytes``,
        ``tx_errors``, ``tx_dropped`` writes (and their ``tx_dropped_bytes``), ``connects``.
    drops : collections.Counter
        Where the framers count ``stream_resync`` / ``stream_overflow`` bytes; the caller may
        replace it with its decoder's ``drops`` before the first read (:meth:`use_drops`).
    capacity_bytes_s : float or None
        The link's nominal capacity (a serial port: baud / 10), for the status line.
    """

    endpoint = None
    capacity_bytes_s: float | None = None
    #: the larger of rx and tx over the capacity at the last :meth:`rate_text` (0..)
    last_use = 0.0
    #: the longest a wait sleeps while a TX queue waits for its tokens (s)
    flush_poll_s = 0.001

    def __init__(self, tx_queue_bytes: int = 4096, bytes_per_s: float | None = None):
        self.tx_queue_bytes = int(tx_queue_bytes)
        self.bytes_per_s = bytes_per_s
        self.drops: Counter = Counter()
        self.stats = {"rx": 0, "tx": 0, "rx_bytes": 0, "tx_bytes": 0, "tx_errors": 0,
                      "tx_dropped": 0, "tx_dropped_bytes": 0, "connects": 0}
        self.conns: list = []
        self._noted: set = set()
        self._rr = 0
        self._rate_mark = (monotonic(), 0, 0)

    # -- what subclasses provide
    def service(self, now: float | None = None) -> None:
        """Accept, reconnect, flush the TX queues (called by every I/O method).

        Parameters
        ----------
        now : float, optional
            Monotonic time, s.
        """
        self._flush_all()

    def _extra_wait(self) -> list:
        """Descriptors to wait on besides the connections (a listening socket)."""
        return []

    def _lost(self, conn: StreamConn) -> None:
        """A connection has gone."""
        self._drop_conn(conn)

    # -- introspection
    @property
    def url(self) -> str:
        return str(self.endpoint)

    @property
    def local_address(self) -> tuple:
        return (str(self.endpoint), 0)

    def use_drops(self, drops: Counter) -> None:
        """Count the framing drops in ``drops`` (e.g. the decoder's) from now on.

        Parameters
        ----------
        drops : collections.Counter
            The counter (what this link counted so far is added to it).
        """
        drops.update(self.drops)
        self.drops = drops
        for c in self.conns:
            c.framer.drops = drops

    def peers(self, now: float | None = None) -> list:
        """The open connections' addresses (a stream link sends to each).

        Parameters
        ----------
        now : float, optional
            Monotonic time, s (not used: a connection does not expire).

        Returns
        -------
        list
            The addresses.
        """
        return [c.addr for c in self.conns if not c.closed]

    def note_peer(self, addr, now: float | None = None) -> bool:
        """Note that ``addr`` sent something valid (a connection is a peer already).

        Parameters
        ----------
        addr : tuple or None
            The connection's address.
        now : float, optional
            Monotonic time, s (not used).

        Returns
        -------
        bool
            The first valid frame from that connection.
        """
        if addr is None or addr in self._noted or addr not in self.peers():
            return False
        self._noted.add(addr)
        return True

    def wait_fds(self) -> list:
        """What a poller waits on for this link (not a paced connection whose read bucket is
        empty: it would be ready at once and read nothing).

        Returns
        -------
        list of int
            File descriptors.
        """
        return [c.fd for c in self.conns
                if not c.closed and c.rx_allowance() > 0] + self._extra_wait()

    def has_pending(self) -> bool:
        """A whole frame waits in user space (a poller must not sleep on the descriptors).

        Returns
        -------
        bool
            A frame is buffered.
        """
        return any(c.framer.has_frames() for c in self.conns)

    def wants_flush(self) -> bool:
        """A TX queue waits, or a paced read bucket is empty: wake again within 1 ms.

        Returns
        -------
        bool
            Wake within 1 ms.
        """
        return any(c.out or c.rx_allowance() <= 0 for c in self.conns)

    def rate(self) -> tuple:
        """``(rx_bytes_s, tx_bytes_s)`` since the last call.

        Returns
        -------
        rx_bytes_s, tx_bytes_s : float
            The rates, bytes/s.
        """
        t0, rx0, tx0 = self._rate_mark
        now = monotonic()
        rx, tx = self.stats["rx_bytes"], self.stats["tx_bytes"]
        self._rate_mark = (now, rx, tx)
        dt = max(now - t0, 1e-9)
        return (rx - rx0) / dt, (tx - tx0) / dt

    def rate_text(self) -> str:
        """``link rx 113.9 kB/s tx 31.0 kB/s of 92.2 kB/s (124 %)``, the status line's part.

        Returns
        -------
        str
            The text (the capacity's share when the link has one, and the TX drops).
        """
        rx, tx = self.rate()
        s = f"link rx {rx / 1000:.1f} kB/s tx {tx / 1000:.1f} kB/s"
        cap = self.capacity_bytes_s
        if cap:
            self.last_use = max(rx, tx) / cap
            s += f" of {cap / 1000:.1f} kB/s ({100.0 * self.last_use:.0f} %)"
        if self.stats["tx_dropped"]:
            s += f" tx dropped {self.stats['tx_dropped']}"
        return s

    def too_slow(self, missed: int) -> str | None:
        """The line the companion prints once when this link is too slow: 95 % of the capacity
        in use at the last :meth:`rate_text` and ``missed`` vehicle ticks lost; else None.

        Parameters
        ----------
        missed : int
            Vehicle ticks missed in the period.

        Returns
        -------
        str or None
            The line.
        """
        if not self.capacity_bytes_s or self.last_use < 0.95 or missed <= 0:
            return None
        return (f"mavaug: the link is too slow: {self.last_use:.0%} of {self.url}'s capacity in "
                f"use and {missed} vehicle ticks missed in the period; the augmentation goes "
                "stale and the vehicle flies its baseline")

    # -- I/O
    def _add_conn(self, fd: int, addr, sock=None) -> StreamConn:
        c = StreamConn(fd, addr, self.drops, self.tx_queue_bytes, self.bytes_per_s, sock=sock)
        self.conns.append(c)
        self.stats["connects"] += 1
        return c

    def _drop_conn(self, conn: StreamConn) -> None:
        if conn in self.conns:
            self.conns.remove(conn)
        self._noted.discard(conn.addr)
        conn.closed = True
        try:
            if conn.sock is not None:
                conn.sock.close()
            else:
                os.close(conn.fd)
        except OSError:
            pass

    def _flush_all(self) -> None:
        for c in tuple(self.conns):
            if c.out and not c.flush(self.stats):
                self._lost(c)

    def _take(self):
        conns = self.conns
        k = len(conns)
        for j in range(k):
            c = conns[(self._rr + j) % k]
            frames = c.framer.take()
            if frames:
                self._rr = (self._rr + j + 1) % max(k, 1)
                self.stats["rx"] += 1
                return b"".join(frames), c.addr
        return None

    def _read_ready(self, fds) -> None:
        for c in tuple(self.conns):
            if c.fd in fds and not c.read(self.stats):
                self._lost(c)

    def recv(self, timeout_s: float | None = 0.0):
        """Whole frames as ``(bytes, addr)``, or None if none came within ``timeout_s``
        (0 = do not wait, None = wait forever).

        Parameters
        ----------
        timeout_s : float or None
            The wait, s.

        Returns
        -------
        (bytes, tuple) or None
            The frames of one connection (a round robin over them) and its address.
        """
        end = None if timeout_s is None else monotonic() + max(0.0, timeout_s)
        while True:
            self.service()
            got = self._take()
            if got is not None:
                return got
            fds = self.wait_fds()
            left = None if end is None else end - monotonic()
            if left is not None and left < 0.0:
                left = 0.0
            if self.wants_flush():
                left = self.flush_poll_s if left is None else min(left, self.flush_poll_s)
            ready = select.select(fds, (), (), left)[0] if fds else (
                time.sleep(left if left is not None else 0.05) or [])
            if ready:
                self._read_ready(set(ready))
                self.service()
                got = self._take()
                if got is not None:
                    return got
            if end is not None and monotonic() >= end:
                return None

    def sendto(self, data: bytes, addr) -> bool:
        """Queue ``data`` on the connection ``addr``.

        Parameters
        ----------
        data : bytes
            Whole frames.
        addr : tuple
            The connection's address.

        Returns
        -------
        bool
            Queued (False: no such connection, or its queue is full).
        """
        self.service()
        for c in self.conns:
            if c.addr == addr:
                return c.write(data, self.stats)
        self.stats["tx_errors"] += 1
        return False

    def send(self, data: bytes, now: float | None = None) -> int:
        """Queue ``data`` on every connection.

        Parameters
        ----------
        data : bytes
            Whole frames.
        now : float, optional
            Monotonic time, s (not used).

        Returns
        -------
        int
            The connections that queued it.
        """
        self.service()
        return sum(c.write(data, self.stats) for c in tuple(self.conns))

    def _linger(self, end: float) -> None:
        """Flush every TX queue once; a paced one again until it is empty or monotonic ``end``
        (s): the last frames of a run (the vehicle's end of run) are not cut off by the pacing."""
        for c in tuple(self.conns):
            while c.out and c.flush(self.stats) and c.bytes_per_s is not None and c.out \
                    and monotonic() < end:
                time.sleep(self.flush_poll_s)

    def close(self) -> None:
        """Flush what is queued (up to LINGER_S for a paced link), then close every connection."""
        self._linger(monotonic() + LINGER_S)
        for c in tuple(self.conns):
            self._drop_conn(c)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.url})"
