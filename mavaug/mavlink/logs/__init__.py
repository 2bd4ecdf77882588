"""The logs wing: what the programs keep of the link, written so that a crash loses little.

- :mod:`~mavaug.mavlink.logs.tlog`: the ``.tlog`` writer (readable by pymavlink's
  ``mavlogdump.py``), the CSV writer, their start-up checks and buffering;
- :mod:`~mavaug.mavlink.logs.fd_write`: the descriptor-level writing under them (whole writes,
  the count that reached the file when one fails, one-line error texts).

The writers take bytes and rows; what to write is the runners' (the frames of a datagram are
found by :func:`mavaug.mavlink.codec.stream_framer.split_frames`). The wing imports neither the
links nor, today, the codec.
"""
