"""A TCP relay between a client and a server on 127.0.0.1, that can cut the client's link, and
a connection churner: for tests/system/test_attacks_e2e.py.

:class:`TcpRelay` listens on a free port; each client it accepts gets its own connection to the
server, and bytes are copied both ways by one thread. :meth:`TcpRelay.cut` closes the pairs as
a broken link would (both ends see the connection go). It reads the server's vehicle time as it
passes: the ``time_usec`` of every HIGHRES_IMU (MAVLink 2, 1/1, id 105, unsigned or signed)
found whole in a chunk, against ``time.monotonic()``, so a test can put a wall moment it saw
(an accept, a cut) on the vehicle's clock (:meth:`TcpRelay.vehicle_time_s`).

:func:`churn` opens and closes connections to a port in a loop until told to stop; run as a
script (``python tcp_relay.py churn PORT STOP_FILE``) it is a churning attacker in a process of
its own (it prints how many connections it made when STOP_FILE appears).
"""

from __future__ import annotations

import re
import selectors
import socket
import struct
import threading
import time

#: a MAVLink 2 HIGHRES_IMU from 1/1: magic, len, incompat, compat, seq, sysid, compid, msgid;
#: its payload starts with time_usec (uint64, little-endian)
_HIGHRES_IMU = re.compile(rb"\xfd.[\x00\x01]\x00.\x01\x01\x69\x00\x00(.{8})", re.S)
#: the header of a PARAM_VALUE (id 22) from 1/1: the vehicle answers the client's requests
_PARAM_VALUE = re.compile(rb"\xfd.[\x00\x01]\x00.\x01\x01\x16\x00\x00", re.S)


class TcpRelay:
    """Relay ``127.0.0.1:<port>`` to ``target`` (host, port); see the module.

    Attributes
    ----------
    port : int
        Where clients connect.
    accepts : list of float
        ``time.monotonic()`` of each client accepted, s.
    cuts : list of float
        ``time.monotonic()`` of each :meth:`cut`, s.
    samples : list of (float, float)
        ``(monotonic s, vehicle time s)`` of the HIGHRES_IMUs relayed to the clients.
    answered : list of float
        ``time.monotonic()`` of the first PARAM_VALUE the server sent on each connection, s:
        it took the client's requests (the connection passed its slot rules).
    """

    def __init__(self, target: tuple):
        self.target = target
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.listener.setblocking(False)
        self.port = self.listener.getsockname()[1]
        self.accepts: list = []
        self.cuts: list = []
        self.samples: list = []
        self.answered: list = []
        self._pairs: dict = {}          # socket -> its peer socket
        self._upstream: set = set()     # the sockets to the server
        self._answered: set = set()     # those on which a PARAM_VALUE came
        self._sel = selectors.DefaultSelector()
        self._sel.register(self.listener, selectors.EVENT_READ)
        self._lock = threading.Lock()
        self._cut = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def cut(self) -> None:
        """Close every relayed connection, both ends, now (the relay keeps listening)."""
        self._cut.set()
        end = time.monotonic() + 10.0
        while self._cut.is_set() and time.monotonic() < end:
            time.sleep(0.001)

    def vehicle_time_s(self, t_mono: float, span_s: float = 1.0) -> float:
        """The vehicle time (s) at monotonic ``t_mono``: from the samples within ``span_s`` of
        it, the least delayed (the smallest monotonic - vehicle time), vehicle time at rate 1."""
        with self._lock:
            near = [m - v for m, v in self.samples if abs(m - t_mono) <= span_s]
        if not near:
            raise AssertionError(f"no vehicle time relayed within {span_s} s of {t_mono}")
        return t_mono - min(near)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        for s in list(self._pairs):
            s.close()
        self.listener.close()
        self._sel.close()

    # -- the relay's thread
    def _run(self) -> None:
        while not self._stop.is_set():
            if self._cut.is_set():
                self._close_all()
                self.cuts.append(time.monotonic())
                self._cut.clear()
            for key, _ in self._sel.select(0.005):
                if key.fileobj is self.listener:
                    self._accept()
                else:
                    self._copy(key.fileobj)

    def _accept(self) -> None:
        try:
            c, _ = self.listener.accept()
        except BlockingIOError:
            return
        self.accepts.append(time.monotonic())
        try:
            up = socket.create_connection(self.target, timeout=2.0)
        except OSError:
            c.close()
            return
        for s in (c, up):
            s.setblocking(False)
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._sel.register(s, selectors.EVENT_READ)
        self._pairs[c], self._pairs[up] = up, c
        self._upstream.add(up)

    def _copy(self, s) -> None:
        peer = self._pairs.get(s)
        try:
            data = s.recv(1 << 16)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data or peer is None:
            self._close_pair(s)
            return
        if s in self._upstream:                     # from the server: its vehicle time
            now = time.monotonic()
            if s not in self._answered and _PARAM_VALUE.search(data):
                self._answered.add(s)
                self.answered.append(now)
            found = [(now, struct.unpack("<Q", t)[0] * 1e-6) for t in _HIGHRES_IMU.findall(data)]
            if found:
                with self._lock:
                    self.samples.extend(found)
                    del self.samples[:-5000]
        try:
            peer.setblocking(True)                  # a test's volumes: a blocking copy is fine
            peer.settimeout(2.0)
            peer.sendall(data)
            peer.setblocking(False)
        except OSError:
            self._close_pair(s)

    def _close_pair(self, s) -> None:
        for x in (s, self._pairs.pop(s, None)):
            if x is None:
                continue
            self._pairs.pop(x, None)
            self._upstream.discard(x)
            self._answered.discard(x)
            try:
                self._sel.unregister(x)
            except (KeyError, ValueError):
                pass
            try:
                x.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            x.close()

    def _close_all(self) -> None:
        for s in list(self._pairs):
            if s in self._pairs:
                self._close_pair(s)


def churn(port: int, stop, counter: list, pause_s: float = 0.002) -> None:
    """Open a connection to ``127.0.0.1:port`` and close it, again and again, ``pause_s``
    apart, until ``stop()`` is true; ``counter[0]`` counts the connections made. (Without a
    pause, a loop on the same 2 CPUs as the vehicle takes its CPU time: that is a CPU attack,
    not one on the slots.)"""
    while not stop():
        try:
            s = socket.create_connection(("127.0.0.1", port), timeout=0.05)
            counter[0] += 1
            s.close()
        except OSError:
            pass
        time.sleep(pause_s)


if __name__ == "__main__":
    import os
    import sys
    if sys.argv[1:2] == ["churn"]:
        n = [0]
        stop_file = sys.argv[3]
        k = [0]

        def _stop() -> bool:        # look for the file every 64 connections
            k[0] += 1
            return k[0] % 16 == 0 and os.path.exists(stop_file)

        churn(int(sys.argv[2]), _stop, n)
        print(f"churned {n[0]}", flush=True)
