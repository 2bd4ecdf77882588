"""MAVLink 2 (common dialect) for mavaug and the bundled SITL, in three wings.

- :mod:`mavaug.mavlink.codec`: bytes <-> typed samples, framing, validation, drop counting,
  signing, the identities and the parameter table; pure (no sockets, no clock). Its package
  is the namespace callers import (``from mavaug.mavlink import codec``; ``codec.Decoder``).
- :mod:`mavaug.mavlink.links`: the transports. Connection strings, :class:`LinkError` and the
  monotonic clock (:mod:`~mavaug.mavlink.links.base`); UDP, TCP, serial and pty links, none of
  which imports another; :func:`~mavaug.mavlink.links.connect.open_link`; the ground-station
  client of the command line tools.
- :mod:`mavaug.mavlink.logs`: the ``.tlog`` and CSV writers, readable by pymavlink's
  ``mavlogdump.py``.

The links and the logs import the codec, never each other; the codec imports neither
(import-linter contracts in ``pyproject.toml``).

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
