"""A byte budget for a link slower than the vehicle's streams: the control pair first.

At 500 Hz the vehicle's tick (HIGHRES_IMU 73 bytes, ATTITUDE 40, ATTITUDE_QUATERNION 44,
ACTUATOR_CONTROL_TARGET 32 and up, MAVLink 2 framed) costs about 95 kB/s, more than a
921600-baud serial line carries (92.16 kB/s at 8N1). A flight controller lowers its stream
rates to fit a port's rate (PX4 scales its streams to the instance's data rate; ArduPilot's
SRn_* rates are per port). :class:`TelemetryBudget` does that on one link: every frame the
companion needs each tick (HIGHRES_IMU and ACTUATOR_CONTROL_TARGET), and every answer, goes
out; the *decimable* telemetry (ATTITUDE, ATTITUDE_QUATERNION, SERVO_OUTPUT_RAW by default)
goes out only when a token bucket filled at ``share`` x the link's capacity (bytes/s) holds
its size, so it slows down to whatever the link has left. When the control pair alone does
not fit, the budget cannot help: the link's TX queue then drops whole ticks (see
:mod:`mavaug.mavlink.links.stream`), the companion sees missed ticks and goes stale, and the
vehicle flies its baseline (docs/INTEGRATION.md, Links).
"""

from __future__ import annotations

from collections import Counter

from mavaug.mavlink import mavlink2 as _m
from mavaug.mavlink.codec.framing import V2_MAGIC

#: the telemetry a slow link sends less of by default (the law needs none of it)
DECIMABLE = (_m.MAVLINK_MSG_ID_ATTITUDE, _m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
             _m.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW)
#: the part of the capacity the budget fills (the rest absorbs jitter and the heartbeats)
SHARE = 0.85


def msgid_of(frame) -> int:
    """The message id in a frame's header (MAVLink 2 or 1).

    Parameters
    ----------
    frame : bytes-like
        A whole frame.

    Returns
    -------
    int
        The message id.
    """
    if frame[0] == V2_MAGIC:
        return frame[7] | (frame[8] << 8) | (frame[9] << 16)
    return frame[5]


class TelemetryBudget:
    """Decide per write which decimable frames a link of ``capacity_bytes_s`` can take.

    Parameters
    ----------
    capacity_bytes_s : float
        The link's rate, bytes/s (a serial port: baud / 10).
    share : float
        The fraction of it the bucket fills.
    burst_s : float
        The bucket's depth, in seconds of the filled rate.
    decimable : iterable of int
        Message ids that may be left out.

    Attributes
    ----------
    sent, skipped : collections.Counter
        message id -> decimable frames sent, left out.
    """

    def __init__(self, capacity_bytes_s: float, share: float = SHARE, burst_s: float = 0.004,
                 decimable=DECIMABLE):
        self.rate_bytes_s = float(capacity_bytes_s) * share
        self.depth_bytes = self.rate_bytes_s * burst_s
        self.decimable = frozenset(decimable)
        self._tokens = self.depth_bytes
        self._t = None
        self.sent: Counter = Counter()
        self.skipped: Counter = Counter()

    def _fill(self, now: float) -> None:
        if self._t is not None:
            self._tokens = min(self.depth_bytes, self._tokens + (now - self._t) * self.rate_bytes_s)
        self._t = now

    def charge(self, nbytes: int, now: float) -> None:
        """Count bytes that go out whatever the budget (answers, the control pair).

        Parameters
        ----------
        nbytes : int
            Bytes sent.
        now : float
            Monotonic time, s.
        """
        self._fill(now)
        self._tokens -= nbytes

    def select(self, frames, now: float) -> list:
        """The frames of one write this link sends: all but the decimable ones the bucket has
        no room for (those come after the others are paid for).

        Parameters
        ----------
        frames : list of bytes
            The write's frames, in order.
        now : float
            Monotonic time, s.

        Returns
        -------
        list of bytes
            The frames kept, in order.
        """
        self._fill(now)
        dec = self.decimable
        keep = [msgid_of(f) not in dec for f in frames]
        self._tokens -= sum(len(f) for f, k in zip(frames, keep) if k)
        for j, f in enumerate(frames):
            if keep[j]:
                continue
            mid = msgid_of(f)
            if self._tokens >= len(f):
                self._tokens -= len(f)
                keep[j] = True
                self.sent[mid] += 1
            else:
                self.skipped[mid] += 1
        return [f for f, k in zip(frames, keep) if k]

    def text(self) -> str:
        """``ATTITUDE 1/6 ATTITUDE_QUATERNION 1/6``: the share of each decimable stream sent.

        Returns
        -------
        str
            The shares, % ("" before any decimable frame).
        """
        parts = []
        for mid in sorted(set(self.sent) | set(self.skipped)):
            n = self.sent[mid] + self.skipped[mid]
            name = getattr(_m.mavlink_map.get(mid), "msgname", str(mid))
            parts.append(f"{name} {100.0 * self.sent[mid] / n:.0f} %")
        return ", ".join(parts)
