"""A resynchronising MAVLink framer for byte streams (serial ports, TCP), and a frame splitter.

A datagram carries whole frames, so :class:`~mavaug.mavlink.codec.decoder.Decoder` frames each one
itself and drops the rest of a datagram at the first framing error. A byte stream has no such
boundaries: a lost byte, line noise or a peer that started mid-frame leaves the reader inside
a frame. :class:`StreamFramer` finds frames in a stream and hands them on whole, so the
decoder's drop counters, allow-list, signing and field validation apply unchanged.

The rule, per candidate start byte (0xFD: MAVLink 2, 0xFE: MAVLink 1; docs/MAVLINK.md):

1. read the header; MAVLink 2 incompat flags other than "signed" are not a frame start;
2. the message id must be one the dialect knows (its ``crc_extra`` is needed for step 4);
3. wait until header + payload length + CRC (+ 13-byte signature) bytes are buffered;
4. the CRC must match. Only then is the frame taken, by its length.

Anything else is not a frame: the framer skips **one byte** and looks for the next magic byte
(``bytes.find``), counting the skipped bytes as ``stream_resync``. Because a false start is
given up after its CRC fails, never after its length, a frame that follows garbage is never
swallowed by a garbage length byte (pymavlink's stream parser can lose the frames a corrupted
length covers). The cost: a garbage magic byte whose length byte claims more than has arrived
holds back the frames behind it until that many bytes came (at most 280 bytes, 3 ms at 921600
baud), and frames of message ids the dialect does not know are skipped as garbage.

Bounds (as :data:`~mavaug.mavlink.codec.decoder.MAX_FRAMES_PER_DATAGRAM` bounds a datagram): the
buffer holds at most ``max_buffer_bytes`` (older bytes beyond it are dropped, counted as
``stream_overflow``), and :meth:`StreamFramer.take` returns at most ``max_frames`` frames a call
and never two frames of the same (sysid, compid, msgid), so one call holds at most one of the
vehicle's ticks, like one of its datagrams; what is left waits for the next call. One call gives
up at most :data:`MAX_FALSE_STARTS` false starts (each costs at most one CRC over 280 bytes), so
a stream of crafted garbage costs a bounded amount of work a call; the rest of the buffer waits
for the next call (and, if the reader falls behind, is dropped as ``stream_overflow``).

:func:`split_frames` is the same test on one datagram, within the same bounds: the frames of it
that a stream reader would take (used to write every frame received to the .tlog, decoded or
not).
"""

from __future__ import annotations

from collections import Counter

from mavaug.mavlink import mavlink2 as _m
from mavaug.mavlink.codec.framing import (CRC, HEADER_V1, HEADER_V2, IFLAG_SIGNED, SIGNATURE_LEN,
                                          V1_MAGIC, V2_MAGIC, crc16)

#: bytes skipped while looking for a frame start
DROP_STREAM_RESYNC = "stream_resync"
#: bytes dropped because the buffer was full (the reader fell behind)
DROP_STREAM_OVERFLOW = "stream_overflow"
#: the longest MAVLink frame: 10-byte header, 255-byte payload, CRC, 13-byte signature
MAX_FRAME_BYTES = 10 + 255 + 2 + SIGNATURE_LEN
#: the buffer's bound (bytes): about 35 ms of a 921600-baud link, 200 of the vehicle's ticks
MAX_BUFFER_BYTES = 1 << 16
#: frames one :meth:`StreamFramer.take` returns at most (and :func:`split_frames` a datagram)
MAX_FRAMES_PER_TAKE = 64
#: candidate frame starts that are not frames, given up per call before the work stops
MAX_FALSE_STARTS = 256

_MAGICS = (V2_MAGIC, V1_MAGIC)


def frame_at(buf, i: int, n: int):
    """The frame starting at ``buf[i]`` if it is one (rule of the module docstring).

    Parameters
    ----------
    buf : bytes-like
        The bytes.
    i : int
        Where a magic byte is.
    n : int
        The end of the bytes to look at.

    Returns
    -------
    tuple
        ``(length, key)`` of a valid frame, ``key = (sysid, compid, msgid)``; ``(0, None)``
        when ``buf[i:n]`` is too short to tell yet; ``(-1, None)`` when it is not a frame.
    """
    magic = buf[i]
    if magic == V2_MAGIC:
        if n - i < 10:
            return 0, None
        (_, plen, incompat, _c, _s, sysid, compid, idlo, idhi) = HEADER_V2.unpack_from(buf, i)
        if incompat & ~IFLAG_SIGNED:
            return -1, None
        hlen = 10
        msgid = idlo | (idhi << 16)
        flen = hlen + plen + 2 + (SIGNATURE_LEN if incompat & IFLAG_SIGNED else 0)
    elif magic == V1_MAGIC:
        if n - i < 6:
            return 0, None
        _, plen, _s, sysid, compid, msgid = HEADER_V1.unpack_from(buf, i)
        hlen = 6
        flen = hlen + plen + 2
    else:
        return -1, None
    msgtype = _m.mavlink_map.get(msgid)
    if msgtype is None:
        return -1, None
    if n - i < flen:
        return 0, None
    crc_end = hlen + plen
    frame = memoryview(buf)[i:i + flen]
    if crc16(frame, crc_end, msgtype.crc_extra) != CRC.unpack_from(frame, crc_end)[0]:
        return -1, None
    return flen, (sysid, compid, msgid)


def split_frames(datagram, max_frames: int = MAX_FRAMES_PER_TAKE,
                 max_false: int = MAX_FALSE_STARTS) -> list:
    """The valid frames of one datagram (known id, good CRC), found with the stream rule, as
    ``bytes``; garbage between them is skipped. At most ``max_frames`` frames, and the search
    ends after ``max_false`` false starts.

    Parameters
    ----------
    datagram : bytes-like
        The bytes.
    max_frames : int
        The most frames returned.
    max_false : int
        False starts after which the search ends.

    Returns
    -------
    list of bytes
        The frames, in order.
    """
    out = []
    n = len(datagram)
    i = 0
    false = 0
    while i < n and len(out) < max_frames:
        b = datagram[i]
        if b != V2_MAGIC and b != V1_MAGIC:
            i = _next_magic(datagram, i + 1, n)
            continue
        flen, _ = frame_at(datagram, i, n)
        if flen <= 0:
            false += 1
            if false > max_false:
                break
            i += 1
            continue
        out.append(bytes(datagram[i:i + flen]))
        i += flen
    return out


def _next_magic(buf, start: int, end: int) -> int:
    """The index of the next 0xFD or 0xFE in ``buf[start:end]``, else ``end``."""
    a = buf.find(b"\xfd", start, end)
    b = buf.find(b"\xfe", start, end)
    if a < 0:
        return end if b < 0 else b
    return a if b < 0 or a < b else b


class StreamFramer:
    """Whole MAVLink frames out of a byte stream, resynchronising after garbage.

    Parameters
    ----------
    drops : collections.Counter, optional
        Where ``stream_resync`` and ``stream_overflow`` byte counts go (pass the decoder's
        :attr:`~mavaug.mavlink.codec.decoder.Decoder.drops` so they show with its reasons).
    max_buffer_bytes : int
        The buffer's bound (bytes).
    max_frames : int
        Frames per :meth:`take` at most.

    Attributes
    ----------
    frames : int
        Frames taken so far.
    bytes_in : int
        Bytes fed so far.
    """

    def __init__(self, drops: Counter | None = None, max_buffer_bytes: int = MAX_BUFFER_BYTES,
                 max_frames: int = MAX_FRAMES_PER_TAKE):
        self.drops = Counter() if drops is None else drops
        self.max_buffer_bytes = max(int(max_buffer_bytes), MAX_FRAME_BYTES)
        self.max_frames = max(1, int(max_frames))
        self._buf = bytearray()
        self._pos = 0          # scan position in _buf (bytes before it are consumed)
        self._ready: list = []  # [(frame bytes, key)] found, not yet taken
        self.frames = 0
        self.bytes_in = 0

    @property
    def buffered(self) -> int:
        """Bytes held that are not yet part of a taken frame."""
        return len(self._buf) - self._pos + sum(len(f) for f, _ in self._ready)

    def has_frames(self) -> bool:
        """A frame is ready for :meth:`take` (no more bytes needed).

        Returns
        -------
        bool
            A whole, valid frame is buffered.
        """
        if not self._ready:
            self._scan()
        return bool(self._ready)

    def feed(self, data) -> None:
        """Append bytes read from the stream.

        Parameters
        ----------
        data : bytes-like
            The bytes (the buffer keeps at most ``max_buffer_bytes``; the oldest go, counted).
        """
        if not data:
            return
        self.bytes_in += len(data)
        buf = self._buf
        if self._pos:
            del buf[:self._pos]
            self._pos = 0
        buf += data
        over = len(buf) - self.max_buffer_bytes
        if over > 0:
            del buf[:over]
            self.drops[DROP_STREAM_OVERFLOW] += over

    def _scan(self, limit: int = MAX_FRAMES_PER_TAKE) -> None:
        buf, i, n = self._buf, self._pos, len(self._buf)
        ready = self._ready
        skipped = 0
        false = 0
        while i < n and len(ready) < limit:
            b = buf[i]
            if b != V2_MAGIC and b != V1_MAGIC:
                j = _next_magic(buf, i + 1, n)
                skipped += j - i
                i = j
                continue
            flen, key = frame_at(buf, i, n)
            if flen == 0:
                break          # wait for more bytes
            if flen < 0:
                skipped += 1
                i += 1
                false += 1
                if false >= MAX_FALSE_STARTS:
                    break      # bounded work a call: the rest waits
                continue
            ready.append((bytes(buf[i:i + flen]), key))
            i += flen
        if skipped:
            self.drops[DROP_STREAM_RESYNC] += skipped
        self._pos = i

    def take(self) -> list:
        """The next frames (``bytes`` each, in stream order): at most ``max_frames``, and none
        whose (sysid, compid, msgid) is already among them; empty when no whole frame waits.

        Returns
        -------
        list of bytes
            The frames.
        """
        self._scan(self.max_frames + 1)
        ready = self._ready
        out, keys = [], set()
        k = 0
        for frame, key in ready:
            if key in keys or k >= self.max_frames:
                break
            keys.add(key)
            out.append(frame)
            k += 1
        del ready[:k]
        self.frames += k
        return out
