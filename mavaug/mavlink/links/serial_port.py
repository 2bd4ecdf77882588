"""Serial links: a serial port through pyserial, and the pseudo-terminal of ``sitl-plant``.

- ``serial:DEVICE[:BAUD]`` (or a plain device path with a baud given apart):
  :class:`SerialLink`, a port opened with pyserial (raw 8N1 at BAUD, default 921600), read and
  written non-blocking on its descriptor. If the device goes (a USB adapter unplugged, the other
  side of a pty closed) the link reopens it, first after 0.1 s, doubling to 2 s.
- ``pty:[BAUD]``: :class:`PtyLink`, a pseudo-terminal pair made by ``os.openpty``; the vehicle
  holds the master and prints the slave's path for the companion to open as a serial port. A
  pty moves bytes as fast as they are written, so the vehicle's writes are paced to a UART's
  BAUD / 10 bytes/s (8N1: ten bits a byte) with a TX queue of ``tx_queue_s`` of that rate; a
  write that does not fit the queue is dropped whole, as a flight controller skips a message its
  serial TX buffer has no room for. Only the vehicle-to-companion direction is paced (the heavy
  one; the companion's answers are a quarter of it).

The capacity, BAUD / 10 bytes/s, is :attr:`~mavaug.mavlink.links.stream.StreamLink.
capacity_bytes_s`: the companion's status line shows the bytes moved against it.
"""

from __future__ import annotations

import fcntl
import os
import struct
import termios
import time
import tty

from mavaug.mavlink.links.base import DEFAULT_BAUD, LinkError, monotonic
from mavaug.mavlink.links.stream import BACKOFF_FIRST_S, BACKOFF_MAX_S, LINGER_S, StreamLink

#: bits a byte takes on an 8N1 UART (start, 8 data, stop)
BITS_PER_BYTE = 10
#: the vehicle's pty TX queue, in seconds of the link's rate
PTY_TX_QUEUE_S = 0.01
#: at close, how long the slave must have had nothing unread before the master closes, s
PTY_QUIET_S = 0.02


class SerialLink(StreamLink):
    """A serial port (pyserial), raw 8N1 at ``baud``; see the module docstring."""

    def __init__(self, endpoint, tx_queue_bytes: int = 8192):
        super().__init__(tx_queue_bytes)
        self.endpoint = endpoint
        self.device = endpoint.host
        self.baud = int(endpoint.port)
        self.capacity_bytes_s = self.baud / BITS_PER_BYTE
        self.addr = ("serial", self.device)
        self._port = None
        self._next_try = 0.0
        self._backoff = BACKOFF_FIRST_S
        self._open(first=True)

    def _open(self, first: bool = False) -> None:
        try:
            import serial
        except ImportError:  # a runtime dependency; only a broken install lacks it
            raise LinkError(f"{self.endpoint}: pyserial is not installed") from None
        try:
            port = serial.Serial(self.device, self.baud, timeout=0, write_timeout=0)
        except (serial.SerialException, OSError, ValueError) as exc:
            if first:
                code = getattr(exc, "errno", None)
                why = os.strerror(code) if isinstance(code, int) and code > 0 else str(exc)
                raise LinkError(f"{self.endpoint}: cannot open the serial port "
                                  f"{self.device}: {why}") from None
            self._next_try = monotonic() + self._backoff
            self._backoff = min(BACKOFF_MAX_S, self._backoff * 2.0)
            return
        os.set_blocking(port.fileno(), False)
        self._port = port
        self._backoff = BACKOFF_FIRST_S
        self._add_conn(port.fileno(), self.addr)

    def _lost(self, conn) -> None:
        if conn in self.conns:
            self.conns.remove(conn)
        conn.closed = True
        if self._port is not None:
            try:
                self._port.close()
            except OSError:
                pass
            self._port = None
        self._next_try = monotonic() + self._backoff

    def service(self, now: float | None = None) -> None:
        if self._port is None and monotonic() >= self._next_try:
            self._open()
        self._flush_all()

    @property
    def local_address(self) -> tuple:
        return (self.device, self.baud)

    def peers(self, now: float | None = None) -> list:
        return [self.addr] if self._port is not None else []

    def close(self) -> None:
        for c in tuple(self.conns):
            if c.out:
                c.flush(self.stats)
            c.closed = True
        self.conns.clear()
        if self._port is not None:
            self._port.close()
            self._port = None


class PtyLink(StreamLink):
    """A pseudo-terminal pair; the vehicle's side, paced to ``baud``. :attr:`slave_path` is the
    device the companion opens (``mavaug connect serial:<slave_path>:<baud>``)."""

    def __init__(self, endpoint, tx_queue_s: float = PTY_TX_QUEUE_S):
        self.baud = int(endpoint.port) or DEFAULT_BAUD
        rate = self.baud / BITS_PER_BYTE
        super().__init__(max(512, int(rate * tx_queue_s)), bytes_per_s=rate)
        self.endpoint = endpoint
        self.capacity_bytes_s = rate
        try:
            master, slave = os.openpty()
        except OSError as exc:
            raise LinkError(f"{endpoint}: cannot open a pseudo-terminal: {exc}") from None
        tty.setraw(slave, termios.TCSANOW)  # no echo, no line discipline: bytes as written
        tty.setraw(master, termios.TCSANOW)
        os.set_blocking(master, False)
        self.slave_path = os.ttyname(slave)
        # the vehicle keeps the slave open too: the master then never reads EIO while no
        # companion has it open, and a companion may come and go
        self._slave_fd = slave
        self.addr = ("pty", self.slave_path)
        self._add_conn(master, self.addr)

    @property
    def url(self) -> str:
        return f"pty:{self.slave_path}:{self.baud}"

    @property
    def local_address(self) -> tuple:
        return (self.slave_path, self.baud)

    def _lost(self, conn) -> None:
        pass  # the master stays: EIO only while no slave is open, and the vehicle holds one

    def close(self) -> None:
        """Close the pair, once the companion has read what was written (at most
        :data:`~mavaug.mavlink.links.stream.LINGER_S`): closing the master discards what the
        slave's reader has not read, the vehicle's end-of-run frames among them."""
        end = monotonic() + LINGER_S
        self._linger(end)
        quiet = None        # since when nothing waits: the kernel moves a master's writes to
        while monotonic() < end:    # the slave a little later, so nothing for 20 ms it must be
            now = monotonic()
            if _unread(self._slave_fd) > 0:
                quiet = None
            elif quiet is None:
                quiet = now
            elif now - quiet >= PTY_QUIET_S:
                break
            time.sleep(self.flush_poll_s)
        super().close()
        try:
            os.close(self._slave_fd)
        except OSError:
            pass


def _unread(fd: int) -> int:
    """Bytes waiting to be read on the terminal ``fd`` (FIONREAD; 0 if it cannot say)."""
    try:
        return struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0"))[0]
    except OSError:
        return 0
