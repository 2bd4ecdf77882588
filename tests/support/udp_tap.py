"""A UDP relay that captures a MAVLink link: run as a process between the vehicle and the companion.

    python tests/support/udp_tap.py VEHICLE_SIDE_PORT COMPANION_PORT COUNTS_JSON

The vehicle sends to ``127.0.0.1:VEHICLE_SIDE_PORT`` (``--out udpout:...``); the relay forwards
each datagram to the companion at ``127.0.0.1:COMPANION_PORT`` and the companion's datagrams back
to the vehicle's address (learned from its first datagram). Every datagram is parsed with
pymavlink's own parser (not mavaug's framer) and counted per message type and direction:
``from_vehicle``, ``to_vehicle`` (forwarded to it), ``from_companion``, ``to_companion``.

SIGUSR1: stop forwarding to the companion (the vehicle's datagrams are still counted), so the
companion can drain its socket and be stopped with nothing in flight to it. SIGTERM: write the
counts as JSON and exit. Prints ``tap: ready`` once both sockets are bound.
"""

from __future__ import annotations

import json
import select
import signal
import socket
import sys
from collections import Counter


def _parser():
    from pymavlink.dialects.v20 import common
    mav = common.MAVLink(None)
    mav.robust_parsing = True
    return mav


def main(argv) -> int:
    vport, cport, out_path = int(argv[0]), int(argv[1]), argv[2]
    vside = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vside.bind(("127.0.0.1", vport))
    cside = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cside.bind(("127.0.0.1", 0))
    comp = ("127.0.0.1", cport)
    counts = {k: Counter() for k in ("from_vehicle", "to_vehicle", "from_companion",
                                     "to_companion")}
    parsers = {"vehicle": _parser(), "companion": _parser()}
    state = {"forward_to_companion": True, "stop": False}
    vehicle_addr = None

    def types(who: str, data: bytes) -> list:
        return [m.get_type() for m in parsers[who].parse_buffer(data) or []]

    def on_usr1(*_):
        state["forward_to_companion"] = False

    def on_term(*_):
        state["stop"] = True

    signal.signal(signal.SIGUSR1, on_usr1)
    signal.signal(signal.SIGTERM, on_term)
    print("tap: ready", flush=True)
    while not state["stop"]:
        try:
            ready = select.select((vside, cside), (), (), 0.05)[0]
        except InterruptedError:
            continue
        for s in ready:
            try:
                data, addr = s.recvfrom(65535)
            except ConnectionRefusedError:  # an ICMP error from an earlier send
                continue
            if s is vside:
                vehicle_addr = addr
                t = types("vehicle", data)
                counts["from_vehicle"].update(t)
                if state["forward_to_companion"]:
                    try:
                        cside.sendto(data, comp)
                        counts["to_companion"].update(t)
                    except ConnectionRefusedError:
                        pass
            else:
                t = types("companion", data)
                counts["from_companion"].update(t)
                if vehicle_addr is not None:
                    vside.sendto(data, vehicle_addr)
                    counts["to_vehicle"].update(t)
    with open(out_path, "w") as fh:
        json.dump({k: dict(v) for k, v in counts.items()}, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
