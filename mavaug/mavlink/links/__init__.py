"""The links wing: MAVLink's bytes moved over UDP, TCP, serial ports and pseudo-terminals.

No MAVLink semantics here: a link takes and gives bytes (whole frames on a byte stream, found by
the codec's :mod:`~mavaug.mavlink.codec.stream_framer`). What every link shares, and nothing
else, is :mod:`~mavaug.mavlink.links.base`: the connection strings
(:class:`~mavaug.mavlink.links.base.Endpoint`, :func:`~mavaug.mavlink.links.base.parse_url`),
:class:`~mavaug.mavlink.links.base.LinkError` and the monotonic clock both programs run on.

- :mod:`~mavaug.mavlink.links.udp`: ``udp:`` and ``udpout:``;
- :mod:`~mavaug.mavlink.links.stream`: the byte-stream links' common part (TX queue, pacing),
  which :mod:`~mavaug.mavlink.links.tcp` (``tcp:``, ``tcpin:``) and
  :mod:`~mavaug.mavlink.links.serial_port` (``serial:``, ``pty:``) extend;
- :mod:`~mavaug.mavlink.links.connect`: :func:`~mavaug.mavlink.links.connect.open_link` (the
  link for a connection string) and :class:`~mavaug.mavlink.links.connect.Poller`, the only
  module that knows every transport;
- :mod:`~mavaug.mavlink.links.budget`: a byte budget for a link slower than the streams;
- :mod:`~mavaug.mavlink.links.spin`: the lockstep peers' poll-before-sleep wait;
- :mod:`~mavaug.mavlink.links.client`: the ground-station client of ``mavaug inject / engage /
  disengage``, a user of the links (and the codec) rather than a transport.

udp, tcp and serial_port import base (and stream), never one another (import-linter's
independence contract in ``pyproject.toml``). The wing imports the codec, never the logs.
"""
