"""The link for a connection string, and a wait on several links at once.

:func:`open_link` parses a connection string (:func:`~mavaug.mavlink.links.base.parse_url`)
and opens its transport: :class:`~mavaug.mavlink.links.udp.UdpLink`, the TCP client or server
(:mod:`~mavaug.mavlink.links.tcp`), the serial port or the pseudo-terminal
(:mod:`~mavaug.mavlink.links.serial_port`). :class:`Poller` waits on any mix of them. The only
module of the wing that knows every transport.
"""

from __future__ import annotations

import select

from mavaug.mavlink.links import serial_port, tcp
from mavaug.mavlink.links.base import Endpoint, monotonic, parse_url
from mavaug.mavlink.links.udp import UdpLink


def open_link(url, baud: int | None = None, **kw):
    """The link for a connection string: :class:`UdpLink`, or a stream link (TCP client or
    server, serial port, pseudo-terminal).

    Parameters
    ----------
    url : str or Endpoint
        The connection string (:mod:`mavaug.mavlink.links.base`), or one parsed already.
    baud : int, optional
        A serial link's baud when the string names none (``--baud``).
    **kw
        Passed to :class:`UdpLink` (ignored by the stream links).

    Returns
    -------
    UdpLink or StreamLink
        The open link.

    Raises
    ------
    LinkError
        The string is malformed, or its socket, port or pseudo-terminal cannot be opened.
    """
    ep = url if isinstance(url, Endpoint) else parse_url(url, baud)
    if not ep.stream:
        return UdpLink(ep, **kw)
    if ep.scheme == "tcp":
        return tcp.TcpClientLink(ep)
    if ep.scheme == "tcpin":
        return tcp.TcpServerLink(ep)
    if ep.scheme == "serial":
        return serial_port.SerialLink(ep)
    return serial_port.PtyLink(ep)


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
        ready at once; one with a TX queue to pace out wakes the wait every millisecond.

        Parameters
        ----------
        timeout_s : float or None
            The wait, s (None: forever).

        Returns
        -------
        list
            The links ready.
        """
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
