"""A gate in front of the decoder: a source that sends only garbage is turned away unread.

Decoding costs a CRC per frame, and a SHA-256 per signed frame. A flood of well-formed frames
that fail the checks (a wrong key, say, at 100k datagrams a second) would make the decoder's work
the loop's work, and queue the genuine datagrams on the same socket behind it. The gate keeps one
record per source address (no MAVLink here, only how the decoder fared):

- a datagram in which the decoder found nothing but drops is *bad* (a frame it accepted, a
  valid frame of a message nobody asked for, or a frame signed with the key, even one refused as
  a replay, makes it good: a genuine peer that a restarted vehicle still refuses for a moment is
  not garbage); a good datagram resets the source's count and marks the source as known good;
- a source that was never good and sends ``strikes`` bad datagrams in a row is *blocked* for
  ``block_s``: its datagrams are counted and dropped without being decoded;
- after ``block_s`` the source gets a clean slate (a peer that restarted, or a ground station
  that now has the key, is heard again); a source still flooding is blocked again after another
  ``strikes`` datagrams.

A source that was ever good is never blocked: garbage from a known peer costs only itself. The
table is bounded (``max_sources``; the quietest entry that was never good goes first). Pure: the
runner passes the time.
"""

from __future__ import annotations


class SourceGate:
    """Turn away sources that send only datagrams the decoder rejects (module docstring).

    Parameters
    ----------
    strikes : int
        Bad datagrams in a row before a never-good source is blocked.
    block_s : float
        How long a block lasts, s.
    max_sources : int
        Bound of the table of sources.

    Attributes
    ----------
    turned_away : int
        Datagrams dropped unread because their source was blocked.
    blocks : int
        Times a source was blocked.
    """

    __slots__ = ("strikes", "block_s", "max_sources", "_bad", "_good", "_until", "turned_away",
                 "blocks")

    def __init__(self, strikes: int = 32, block_s: float = 1.0, max_sources: int = 1024):
        self.strikes = strikes
        self.block_s = block_s
        self.max_sources = max_sources
        self._bad: dict = {}      # addr -> bad datagrams in a row (never-good sources only)
        self._good: set = set()
        self._until: dict = {}    # addr -> time its block ends, s
        self.turned_away = 0
        self.blocks = 0

    def admit(self, addr, now_s: float) -> bool:
        """False if datagrams from ``addr`` are to be dropped unread (counted).

        Parameters
        ----------
        addr : tuple
            The datagram's source address.
        now_s : float
            Monotonic time, s.

        Returns
        -------
        bool
            Read it.
        """
        until = self._until.get(addr)
        if until is None:
            return True
        if now_s < until:
            self.turned_away += 1
            return False
        del self._until[addr]     # the block is over: a clean slate
        self._bad.pop(addr, None)
        return True

    def report(self, addr, good: bool, now_s: float) -> None:
        """What the decoder made of one datagram from ``addr``: ``good`` if it held a frame that
        was accepted or validly ignored, False if it held only drops.

        Parameters
        ----------
        addr : tuple
            The datagram's source address.
        good : bool
            The datagram held a frame taken or validly ignored.
        now_s : float
            Monotonic time, s (a block lasts from here).
        """
        if good:
            if addr not in self._good:
                self._good.add(addr)
                self._bad.pop(addr, None)
                if len(self._good) > self.max_sources:
                    self._good.pop()
            return
        if addr in self._good:
            return
        bad = self._bad
        n = bad.get(addr, 0) + 1
        if n >= self.strikes:
            bad.pop(addr, None)
            self._until[addr] = now_s + self.block_s
            self.blocks += 1
            if len(self._until) > self.max_sources:
                del self._until[min(self._until, key=self._until.get)]
            return
        if addr not in bad and len(bad) >= self.max_sources:
            del bad[min(bad, key=bad.get)]
        bad[addr] = n

    @property
    def blocked(self) -> int:
        """Sources blocked now (or until their next datagram)."""
        return len(self._until)
