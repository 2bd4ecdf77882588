"""MAVLink 2 (common dialect) for mavaug and the bundled SITL: a codec and a UDP link.

- :mod:`mavaug.mavlink.codec`: bytes <-> typed samples, per-datagram framing, validation and
  drop counting; no sockets, no clock. The namespace callers import; it re-exports
  :mod:`~mavaug.mavlink.identities`, :mod:`~mavaug.mavlink.messages`,
  :mod:`~mavaug.mavlink.converters`, :mod:`~mavaug.mavlink.framing`,
  :mod:`~mavaug.mavlink.decoder` and :mod:`~mavaug.mavlink.encoder`.
- :mod:`mavaug.mavlink.signing` (with :mod:`~mavaug.mavlink.signing_keys`): MAVLink 2 signing.
- :mod:`mavaug.mavlink.link`: connection strings (``udp:HOST:PORT`` binds and answers whoever it
  hears, ``udpout:HOST:PORT`` sends to a fixed peer), real UDP sockets, a monotonic clock.
- :mod:`mavaug.mavlink.tlog` (over :mod:`~mavaug.mavlink.logio`): a ``.tlog`` writer readable by
  pymavlink's ``mavlogdump.py``, and the CSV writer.

pymavlink picks the protocol version and the dialect from the environment *at import time*, so
this package sets ``MAVLINK20=1`` and ``MAVLINK_DIALECT=common`` before anything imports it
(docs/DESIGN.md section 3). Import pymavlink through here: ``from mavaug.mavlink import mavlink2``.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"
os.environ["MAVLINK_DIALECT"] = "common"

from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

__all__ = ["mavlink2"]
