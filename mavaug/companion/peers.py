"""The ground stations that talk to the companion directly (not through the vehicle).

Pure: the wall time comes in. A station is answered with a HEARTBEAT at once when first heard,
then gets the 1 Hz heartbeats while it stays (it needs them to find us); one not heard for
:data:`GCS_TIMEOUT_S` is forgotten, and at most :data:`GCS_MAX` are kept (the oldest goes).
"""

from __future__ import annotations

#: how long a ground station heard directly keeps getting heartbeats, s; at most this many
GCS_TIMEOUT_S = 10.0
GCS_MAX = 8


class GroundStations:
    """Addresses of the ground stations heard directly, with when each was last heard (s)."""

    def __init__(self, timeout_s: float = GCS_TIMEOUT_S, max_peers: int = GCS_MAX):
        self.timeout_s = timeout_s
        self.max_peers = max_peers
        self._heard: dict = {}

    def note(self, addr, now_s: float) -> bool:
        """``addr`` was heard at ``now_s``; True if it is new (answer it at once).

        Parameters
        ----------
        addr : tuple
            The station's address.
        now_s : float
            Monotonic time, s.

        Returns
        -------
        bool
            It is new (the longest unheard goes when ``max_peers`` are held).
        """
        new = addr not in self._heard
        if new and len(self._heard) >= self.max_peers:
            del self._heard[min(self._heard, key=self._heard.get)]
        self._heard[addr] = now_s
        return new

    def live(self, now_s: float) -> list:
        """The stations heard within ``timeout_s`` of ``now_s`` (the others are forgotten).

        Parameters
        ----------
        now_s : float
            Monotonic time, s.

        Returns
        -------
        list of tuple
            Their addresses.
        """
        for a in [a for a, t in self._heard.items() if now_s - t > self.timeout_s]:
            del self._heard[a]
        return list(self._heard)
