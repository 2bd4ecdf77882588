"""DroneCAN transfers to and from CAN frames, with every rejected frame counted.

The DSDL coding and the framing (tail byte, toggle, transfer CRC) are dronecan's
(``dronecan.transport``). What this module adds:

- :class:`TransferReader` (pure, no I/O): frames in, decoded transfers out. dronecan's
  ``Node._recv_frame`` lets ``TransferError`` (bad toggle, bad CRC, unknown type) escape from
  ``spin()`` and silently drops orphan frames; here each rejected frame is classified and counted,
  and partial transfers are garbage-collected by frame count, never by wall clock.
- :class:`TransferWriter` (pure): payload -> ``(can_id, data)`` frames with per-key transfer ids.
- :class:`CanEndpoint`: a thin I/O shell, one bus + reader + writer.

Classification
--------------
========== ===================================================================================
foreign    a frame that is not DroneCAN traffic for us: 11-bit id, remote/error frame, unknown
           data type id, or (decided by the caller's ``accept`` filter) a source we do not know
malformed  DroneCAN framing or content that is wrong: empty frame, continuation without start,
           toggle / start / end / transfer-id errors, CRC mismatch, payload that does not decode,
           a partial transfer abandoned (too many frames or never finished)
========== ===================================================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from collections.abc import Callable

import can
import dronecan
from dronecan import transport

from mavaug.can.adapter import PythonCanDriver

#: DroneCAN default transfer priority (0 highest .. 31 lowest) for our traffic
PRIORITY_CONTROL = 2     # RawCommand: high, as ArduPilot and PX4 send it
PRIORITY_TELEMETRY = 16  # esc.Status
PRIORITY_SERVICE = 24    # param.GetSet
PRIORITY_LOW = 31        # NodeStatus

#: a partial transfer longer than this many frames is dropped as malformed
MAX_FRAMES_PER_TRANSFER = 64
#: partial transfers still open after this many received frames are dropped as malformed
PARTIAL_TTL_FRAMES = 2048


@dataclass
class RxCounters:
    """Receive-side counters of one :class:`TransferReader` (all cumulative)."""

    frames: int = 0
    transfers: int = 0
    malformed: int = 0
    foreign: int = 0
    reasons: dict = field(default_factory=dict)

    def count(self, kind: str, reason: str) -> None:
        """Count one bad or skipped frame under ``kind`` and ``kind:reason``.

        Parameters
        ----------
        kind : str
            The counter (an attribute of this class).
        reason : str
            Why, a short phrase.
        """
        setattr(self, kind, getattr(self, kind) + 1)
        key = f"{kind}:{reason}"
        self.reasons[key] = self.reasons.get(key, 0) + 1


def can_id_fields(can_id: int) -> tuple[bool, int, int, int | None]:
    """``(service, data_type_id, source_node_id, dest_node_id)`` from a 29-bit DroneCAN id.

    Parameters
    ----------
    can_id : int
        The frame's extended id.

    Returns
    -------
    service : bool
        A service frame, not a message.
    data_type_id : int
        The data type id (its low 2 bits for an anonymous message).
    source_node_id : int
        The sender, 0 for an anonymous one.
    dest_node_id : int or None
        The receiver of a service frame.
    """
    src = can_id & 0x7F
    if can_id & 0x80:
        return True, (can_id >> 16) & 0xFF, src, (can_id >> 8) & 0x7F
    if src == 0:
        return False, (can_id >> 8) & 0x3, 0, None
    return False, (can_id >> 8) & 0xFFFF, src, None


class TransferReader:
    """Frames in, decoded ``dronecan.transport.Transfer`` objects out; bad frames counted.

    Parameters
    ----------
    prefilter : callable(can_id) -> bool, optional
        Cheap check on the CAN id before reassembly (like a hardware acceptance filter); a frame it
        rejects is neither decoded nor counted as bad (``ignored`` in :attr:`ignored_frames`).
    accept : callable(Transfer) -> bool, optional
        Decides, after decoding, whether a transfer is ours; rejected ones count as foreign.
    """

    def __init__(self, prefilter: Callable[[int], bool] | None = None,
                 accept: Callable[[transport.Transfer], bool] | None = None):
        self._tm = transport.TransferManager()
        self._started: dict = {}  # transfer key -> frame counter when it started
        self._prefilter = prefilter
        self._accept = accept
        self.counters = RxCounters()
        self.ignored_frames = 0

    def feed(self, can_id: int, data: bytes, extended: bool = True,
             canfd: bool = False) -> transport.Transfer | None:
        """Feed one received data frame; return the transfer it completes, if any.

        Parameters
        ----------
        can_id : int
            Arbitration id.
        data : bytes
            Frame data (0..8 bytes, or 64 for CAN FD).
        extended : bool
            29-bit id (all DroneCAN traffic) or 11-bit.
        canfd : bool
            CAN FD frame.

        Returns
        -------
        dronecan.transport.Transfer or None
            A complete, decoded and accepted transfer (``.payload`` is the dronecan object).
        """
        c = self.counters
        if self._prefilter is not None and extended and not self._prefilter(can_id):
            self.ignored_frames += 1
            return None
        c.frames += 1
        if not extended:
            c.count("foreign", "standard_id")
            return None
        if not data:
            c.count("malformed", "empty_frame")
            return None
        frame = transport.Frame(can_id, data, canfd=canfd)
        key = frame.transfer_key
        if not frame.start_of_transfer and key not in self._tm.active_transfers:
            c.count("malformed", "orphan_frame")
            return None
        if frame.start_of_transfer:
            if key in self._tm.active_transfers:
                c.count("malformed", "restarted_transfer")
            self._started[key] = c.frames
        frames = self._tm.receive_frame(frame)
        if frames is None:
            if len(self._tm.active_transfers.get(key, ())) > MAX_FRAMES_PER_TRANSFER:
                self._drop(key, "too_long")
            if c.frames % 256 == 0:
                self._expire()
            return None
        self._started.pop(key, None)
        tr = transport.Transfer()
        try:
            tr.from_frames(frames)
        except transport.TransferError as exc:
            if "Unrecognised" in str(exc):
                c.count("foreign", "unknown_type")
            elif "CRC" in str(exc):
                c.count("malformed", "crc")
            else:
                c.count("malformed", "tail_byte")
            return None
        except Exception:  # noqa: BLE001 - any decode failure of foreign bytes is "malformed"
            c.count("malformed", "decode")
            return None
        if self._accept is not None and not self._accept(tr):
            c.count("foreign", "not_accepted")
            return None
        c.transfers += 1
        return tr

    def _drop(self, key, reason: str) -> None:
        self._tm.active_transfers.pop(key, None)
        self._tm.active_transfer_timestamps.pop(key, None)
        self._started.pop(key, None)
        self.counters.count("malformed", reason)

    def _expire(self) -> None:
        now = self.counters.frames
        for key, started in list(self._started.items()):
            if now - started > PARTIAL_TTL_FRAMES:
                self._drop(key, "unfinished")

    @property
    def open_partials(self) -> int:
        """Partial transfers being reassembled (bounded)."""
        return len(self._tm.active_transfers)


class TransferWriter:
    """dronecan payload -> list of ``(can_id, data)`` frames, keeping transfer ids per key."""

    def __init__(self, node_id: int):
        if not 1 <= node_id <= 127:
            raise ValueError(f"node id {node_id} is not in 1..127")
        self.node_id = node_id
        self._tid: dict = {}

    def next_transfer_id(self, key) -> int:
        """The transfer id to use for ``key``, then the next one (mod 32).

        Parameters
        ----------
        key : hashable
            The session: (kind, data type id, node id).

        Returns
        -------
        int
            0..31.
        """
        tid = self._tid.get(key, 0)
        self._tid[key] = (tid + 1) & 0x1F
        return tid

    def broadcast(self, payload, priority: int = PRIORITY_TELEMETRY,
                  source_node_id: int | None = None,
                  transfer_id: int | None = None) -> tuple[int, list[tuple[int, bytes]]]:
        """Frames of a message broadcast; returns ``(transfer_id, frames)``.

        Parameters
        ----------
        payload : dronecan message
            The message.
        priority : int
            The transfer priority, 0 (highest) to 31.
        source_node_id : int, optional
            The sender, default this writer's node.
        transfer_id : int, optional
            The transfer id, default the session's next.

        Returns
        -------
        transfer_id : int
            The id used.
        frames : list of (int, bytes)
            (CAN id, data) per frame.
        """
        src = self.node_id if source_node_id is None else source_node_id
        dtid = dronecan.get_dronecan_data_type(payload).default_dtid
        tid = self.next_transfer_id(("msg", dtid, src)) if transfer_id is None else transfer_id
        tr = transport.Transfer(payload=payload, source_node_id=src, transfer_id=tid,
                                transfer_priority=priority, service_not_message=False)
        return tid, [(f.message_id, bytes(f.bytes)) for f in tr.to_frames()]

    def request(self, payload, dest_node_id: int, priority: int = PRIORITY_SERVICE
                ) -> tuple[int, list[tuple[int, bytes]]]:
        """Frames of a service request to ``dest_node_id``; returns ``(transfer_id, frames)``.

        Parameters
        ----------
        payload : dronecan request
            The request.
        dest_node_id : int
            The server's node id.
        priority : int
            The transfer priority, 0 (highest) to 31.

        Returns
        -------
        transfer_id : int
            The id used (the response carries it).
        frames : list of (int, bytes)
            (CAN id, data) per frame.
        """
        dtid = dronecan.get_dronecan_data_type(payload).default_dtid
        tid = self.next_transfer_id(("req", dtid, dest_node_id))
        tr = transport.Transfer(payload=payload, source_node_id=self.node_id,
                                dest_node_id=dest_node_id, transfer_id=tid,
                                transfer_priority=priority, service_not_message=True,
                                request_not_response=True)
        return tid, [(f.message_id, bytes(f.bytes)) for f in tr.to_frames()]

    def response(self, payload, dest_node_id: int, transfer_id: int, priority: int,
                 source_node_id: int | None = None) -> list[tuple[int, bytes]]:
        """Frames of a service response answering ``transfer_id``.

        Parameters
        ----------
        payload : dronecan response
            The response.
        dest_node_id : int
            The client's node id.
        transfer_id : int
            The request's transfer id.
        priority : int
            The request's priority.
        source_node_id : int, optional
            The server, default this writer's node.

        Returns
        -------
        list of (int, bytes)
            (CAN id, data) per frame.
        """
        src = self.node_id if source_node_id is None else source_node_id
        tr = transport.Transfer(payload=payload, source_node_id=src, dest_node_id=dest_node_id,
                                transfer_id=transfer_id, transfer_priority=priority,
                                service_not_message=True, request_not_response=False)
        return [(f.message_id, bytes(f.bytes)) for f in tr.to_frames()]


class CanEndpoint:
    """One bus with a :class:`TransferReader` and a :class:`TransferWriter` (thin I/O shell).

    Parameters
    ----------
    bus : str or can.BusABC
        Interface string (:func:`mavaug.can.adapter.parse_iface`) or an open bus.
    node_id : int or None
        Our node id for sending; None = listen only.
    prefilter, accept :
        See :class:`TransferReader`.
    """

    def __init__(self, bus: str | can.BusABC, node_id: int | None = None,
                 prefilter: Callable[[int], bool] | None = None,
                 accept: Callable[[transport.Transfer], bool] | None = None):
        self.driver = PythonCanDriver(bus)
        self.reader = TransferReader(prefilter, accept)
        self.writer = TransferWriter(node_id) if node_id is not None else None
        self.frames_sent = 0
        self.data_bytes_sent = 0

    def send_frames(self, frames) -> None:
        """Put ``(can_id, data)`` frames on the bus, in order.

        Parameters
        ----------
        frames : list of (int, bytes)
            (CAN id, data) per frame.
        """
        send = self.driver.send
        for can_id, data in frames:
            send(can_id, data, extended=True)
            self.data_bytes_sent += len(data)
        self.frames_sent += len(frames)

    def receive(self, max_frames: int = 100_000,
                timeout_s: float = 0.0) -> list[transport.Transfer]:
        """Read what is waiting (the first read may wait ``timeout_s``); return completed
        transfers.

        Parameters
        ----------
        max_frames : int
            The most frames read.
        timeout_s : float
            How long the first read may wait, s.

        Returns
        -------
        list of dronecan.transport.Transfer
            The transfers completed, in order.
        """
        out = []
        recv, feed = self.driver.receive, self.reader.feed
        frame = recv(timeout_s)
        n = 0
        while frame is not None:
            tr = feed(frame.id, frame.data, frame.extended, frame.canfd)
            if tr is not None:
                out.append(tr)
            n += 1
            if n >= max_frames:
                break
            frame = recv(0.0)
        return out

    @property
    def foreign_non_data(self) -> int:
        """Remote/error frames the driver skipped (foreign too)."""
        return self.driver.skipped_non_data_frames

    def close(self) -> None:
        """Close the bus."""
        self.driver.close()
