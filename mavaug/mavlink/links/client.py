"""A small ground-station client: the `mavaug inject / engage / disengage` commands and tests.

It speaks as :data:`~mavaug.mavlink.codec.GCS` (sysid 255, compid 190). On a ``udpout:`` URL it
sends from an ephemeral port to the vehicle's address, its heartbeat first so the peer learns
where to answer: a ground station or MAVProxy may hold 14550 meanwhile (docs/MAVLINK.md,
"Sharing the link"). On a ``udp:`` URL (e.g. the ground station port 14550 the SITL sends to) it
binds the port and listens until it hears the vehicle; a port another program holds is one line
that says how to reach the vehicle instead (:func:`held_port_text`). Requests are
retried (MAVLink's command protocol: same command, confirmation + 1) until answered or timed out.

Received text is kept as received (``statustexts``, ``heard``); what the client hands out for
display, the STATUSTEXT reasons of :meth:`GcsClient.set_param`, :meth:`GcsClient.texts_from`
and the messages of :class:`NoAnswer`, has its control characters escaped
(:func:`mavaug.mavlink.codec.peer_text.printable`).
"""

from __future__ import annotations

import math

from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.links.base import LinkError, monotonic, parse_url
from mavaug.mavlink.links.connect import open_link
from mavaug.mavlink.codec.peer_text import printable

#: characters of a received STATUSTEXT shown at most (the message holds 50)
TEXT_CHARS = 200


class NoAnswer(TimeoutError):
    """The peer did not answer in time."""


def held_port_text(url: str) -> str:
    """The line for a ``udp:HOST:PORT`` that another program (a ground station, MAVProxy) holds:
    how to reach the vehicle from an ephemeral port instead.

    Parameters
    ----------
    url : str
        The connection string that could not be bound.

    Returns
    -------
    str
        The line.

    Raises
    ------
    LinkError
        ``url`` is malformed.
    """
    ep = parse_url(url)
    return (f"{ep}: port {ep.port} is held by another program (a ground station or MAVProxy?); "
            "send to the vehicle from an ephemeral port instead: udpout:HOST:PORT of a port it "
            "answers on (sitl-plant --out udp:HOST:PORT, MAVProxy's output add; docs/MAVLINK.md, "
            "\"Sharing the link\")")


class GcsClient:
    """Parameters
    ----------
    url : str
        ``udp:HOST:PORT``, ``udpout:HOST:PORT``, ``tcp:HOST:PORT``, ``tcpin:PORT`` or
        ``serial:DEVICE[:BAUD]`` (:func:`mavaug.mavlink.links.connect.open_link`).
    retry_s : float
        Resend interval of an unanswered request.
    signing : mavaug.mavlink.codec.signing.Signing, optional
        Sign what is sent; accept only answers signed with the same key.
    """

    def __init__(self, url: str, retry_s: float = 0.5, identity=codec.GCS, signing=None):
        try:
            self.link = open_link(url)
        except LinkError as exc:
            if "in use" in str(exc) and parse_url(url).scheme == "udp":
                raise LinkError(held_port_text(url)) from None
            raise
        self.signing = signing
        self.enc = codec.Encoder(*identity, signer=signing.signer if signing else None)
        self.dec = codec.Decoder(codec.AllowList([(1, None)]),  # anything from system 1
                                 verifier=signing.verifier if signing else None)
        self.retry_s = retry_s
        self.addr_of: dict = {}        # (sysid, compid) -> address its heartbeat came from
        self.heard: list = []          # everything decoded, in order (bounded)
        self.statustexts: list = []
        self._next_hb = 0.0
        self.last_time_usec: int | None = None

    def close(self) -> None:
        """Close the link and the signing state files."""
        self.link.close()
        if self.signing is not None:
            self.signing.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- low level
    def _send(self, frame: bytes, addr=None) -> None:
        if addr is not None:
            self.link.sendto(frame, addr)
        else:
            self.link.send(frame)

    def poll(self, timeout_s: float) -> list:
        """Receive for up to ``timeout_s``; return the samples decoded (also kept in ``heard``).

        Parameters
        ----------
        timeout_s : float
            The wait, s.

        Returns
        -------
        list
            The samples, in order.
        """
        end = monotonic() + timeout_s
        out = []
        while True:
            now = monotonic()
            if not self.link.endpoint.binds and now >= self._next_hb:
                self._send(self.enc.heartbeat(mavlink2.MAV_TYPE_GCS,
                                              mavlink2.MAV_AUTOPILOT_INVALID))
                self._next_hb = now + 1.0
            left = end - now
            got = self.link.recv(max(0.0, min(left, 0.1)))
            if got is not None:
                data, addr = got
                evs = self.dec.decode(data)
                if evs:
                    self.link.note_peer(addr)
                for ev in evs:
                    if type(ev) is codec.Heartbeat:
                        self.addr_of[(ev.sysid, ev.compid)] = addr
                    elif type(ev) is codec.StatusText:
                        self.statustexts.append(ev)
                    elif type(ev) is codec.Imu and (ev.sysid, ev.compid) == codec.PLANT:
                        self.last_time_usec = ev.time_usec
                out += evs
                continue
            if left <= 0:
                break
        self.heard = (self.heard + out)[-10000:]
        return out

    def wait_heartbeat(self, who=codec.PLANT, timeout_s: float = 5.0):
        """Wait for a HEARTBEAT from ``who``; return the address it came from.

        Parameters
        ----------
        who : (int, int)
            The (system id, component id).
        timeout_s : float
            The wait, s.

        Returns
        -------
        tuple
            The address.

        Raises
        ------
        NoAnswer
            None within ``timeout_s``.
        """
        end = monotonic() + timeout_s
        while who not in self.addr_of:
            left = end - monotonic()
            if left <= 0:
                raise NoAnswer(f"no HEARTBEAT from sysid {who[0]} compid {who[1]} on "
                               f"{self.link.url} within {timeout_s:g} s")
            self.poll(min(0.1, left))
        return self.addr_of[who]

    # -- requests
    def _request(self, make_frame, match, timeout_s: float, addr):
        end = monotonic() + timeout_s
        attempt = 0
        next_send = 0.0
        while True:
            now = monotonic()
            if now >= end:
                return None
            if now >= next_send:
                self._send(make_frame(attempt), addr)
                attempt += 1
                next_send = now + self.retry_s
            for ev in self.poll(min(0.05, end - now)):
                if match(ev):
                    return ev

    def set_param(self, name: str, value: float, timeout_s: float = 5.0, target=codec.PLANT,
                  param_type: int = mavlink2.MAV_PARAM_TYPE_REAL32):
        """PARAM_SET and wait for the PARAM_VALUE of ``name`` (the value the vehicle now holds).

        Returns the PARAM_VALUE and the STATUSTEXTs that came with it (a refusal's reason),
        made printable.

        Parameters
        ----------
        name : str
            The parameter.
        value : float
            The value asked for, in its unit.
        timeout_s : float
            The wait, s (the request is resent every ``retry_s``).
        target : (int, int)
            The receiver's (system id, component id).
        param_type : int
            MAV_PARAM_TYPE.

        Returns
        -------
        value : ParamValue
            The PARAM_VALUE.
        texts : list of str
            The STATUSTEXTs.

        Raises
        ------
        NoAnswer
            No PARAM_VALUE within ``timeout_s``.
        """
        addr = self.addr_of.get(target)
        n0 = len(self.statustexts)
        ev = self._request(lambda _a: self.enc.param_set(target, name, value, param_type),
                           lambda e: type(e) is codec.ParamValue and e.param_id == name
                           and (e.sysid, e.compid) == target, timeout_s, addr)
        if ev is None:
            raise NoAnswer(f"no PARAM_VALUE for {printable(name)} from sysid {target[0]} compid "
                           f"{target[1]} within {timeout_s:g} s")
        self.poll(0.05)  # a rejection's STATUSTEXT may trail the PARAM_VALUE
        return ev, [printable(s.text, TEXT_CHARS) for s in self.statustexts[n0:]]

    def texts_from(self, who, start: int = 0) -> list[str]:
        """The STATUSTEXTs heard from ``who`` (sysid, compid) since index ``start`` of
        ``statustexts``, made printable for display.

        Parameters
        ----------
        who : (int, int)
            The sender.
        start : int
            The first index of ``statustexts`` looked at.

        Returns
        -------
        list of str
            The texts.
        """
        return [printable(s.text, TEXT_CHARS) for s in self.statustexts[start:]
                if (s.sysid, s.compid) == tuple(who)]

    def get_param(self, name: str, timeout_s: float = 5.0, target=codec.PLANT):
        """PARAM_REQUEST_READ ``name`` and wait for its PARAM_VALUE.

        Parameters
        ----------
        name : str
            The parameter.
        timeout_s : float
            The wait, s (the request is resent every ``retry_s``).
        target : (int, int)
            The receiver's (system id, component id).

        Returns
        -------
        ParamValue
            The PARAM_VALUE.

        Raises
        ------
        NoAnswer
            None within ``timeout_s``.
        """
        addr = self.addr_of.get(target)
        ev = self._request(lambda _a: self.enc.param_request_read(target, name),
                           lambda e: type(e) is codec.ParamValue and e.param_id == name
                           and (e.sysid, e.compid) == target, timeout_s, addr)
        if ev is None:
            raise NoAnswer(f"no PARAM_VALUE for {printable(name)} within {timeout_s:g} s")
        return ev

    def command(self, target, command: int, params=(), timeout_s: float = 5.0):
        """COMMAND_LONG to ``target`` and wait for its COMMAND_ACK (returned).

        Parameters
        ----------
        target : (int, int)
            The receiver's (system id, component id).
        command : int
            MAV_CMD.
        params : sequence of float
            param1.. (up to 7; the rest 0).
        timeout_s : float
            The wait, s (the command is resent every ``retry_s``, its confirmation counting).

        Returns
        -------
        CommandAck
            The COMMAND_ACK.

        Raises
        ------
        NoAnswer
            None within ``timeout_s``.
        """
        addr = self.addr_of.get(target)
        p = list(params) + [0.0] * (7 - len(params))
        ev = self._request(lambda a: self.enc.command_long(target, command, p, min(a, 255)),
                           lambda e: type(e) is codec.CommandAck and e.command == command
                           and (e.sysid, e.compid) == target, timeout_s, addr)
        if ev is None:
            raise NoAnswer(f"no COMMAND_ACK for command {command} from sysid {target[0]} compid "
                           f"{target[1]} within {timeout_s:g} s")
        return ev

    def wait_vehicle_time(self, seconds: float, wall_timeout_s: float) -> bool:
        """Wait until the vehicle's clock (HIGHRES_IMU time_usec) advanced ``seconds``; if no
        telemetry reaches this client, fall back to the wall clock. True if vehicle time was
        used.

        Parameters
        ----------
        seconds : float
            The vehicle time to wait, s.
        wall_timeout_s : float
            The most wall time waited, s.

        Returns
        -------
        bool
            Vehicle time was used.
        """
        self.poll(0.05)
        start_us = self.last_time_usec
        end_wall = monotonic() + wall_timeout_s
        if start_us is None:
            end = monotonic() + seconds
            while monotonic() < end:
                self.poll(min(0.1, max(0.0, end - monotonic())))
            return False
        while monotonic() < end_wall:
            self.poll(0.05)
            if self.last_time_usec is not None and self.last_time_usec - start_us >= seconds * 1e6:
                return True
            if self.last_time_usec is not None and self.last_time_usec < start_us:
                return True  # vehicle restarted
        return True


def finite(x: float) -> bool:
    """Whether ``x`` is finite.

    Parameters
    ----------
    x : float
        A value heard.

    Returns
    -------
    bool
        Neither NaN nor infinite.
    """
    return math.isfinite(x)
