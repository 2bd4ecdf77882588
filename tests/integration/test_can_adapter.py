"""The two dronecan 1.0.27 / python-can 4.6 clashes, shown on the stock driver, fixed by ours.

Waits are told apart by a factor of 1000 (seconds against milliseconds), so the bounds here are
far from both: a loaded machine may add to a wait, never take from it. How long the waits really
take is printed by ``benchmarks/bench_realtime.py`` (can)."""

from __future__ import annotations

import time
import uuid

import can
import dronecan
import pytest
from dronecan.driver.python_can import PythonCAN

from mavaug.can.adapter import (
    DEFAULT_MCAST_GROUP,
    DEFAULT_MCAST_PORT,
    CanIfaceError,
    IfaceSpec,
    PythonCanDriver,
    make_node,
    parse_iface,
)

pytestmark = pytest.mark.integration


def _chan() -> str:
    return f"t-{uuid.uuid4().hex[:8]}"


def test_stock_driver_flush_tx_buffer_clash_breaks_the_next_call():
    ch = _chan()
    stock = PythonCAN(ch, bustype="virtual", bitrate=1_000_000)
    try:
        stock.send(0x1234, b"\x01\xc0", extended=True)
        deadline = time.monotonic() + 30.0     # the writer thread runs when it gets the CPU
        with pytest.raises(NotImplementedError):
            while time.monotonic() < deadline:  # the writer thread's exception surfaces here
                stock.send(0x1234, b"\x01\xc0", extended=True)
                time.sleep(0.01)
    finally:
        stock.close()


def test_our_driver_sends_on_a_bus_without_flush_tx_buffer():
    ch = _chan()
    a, b = PythonCanDriver(f"virtual:{ch}"), PythonCanDriver(f"virtual:{ch}")
    try:
        for i in range(3):
            a.send(0x1234, bytes([i, 0xC0]), extended=True)
        got = [b.receive(0.1) for _ in range(3)]
        assert [f.data[0] for f in got] == [0, 1, 2]
        assert all(f.extended and f.id == 0x1234 for f in got)
        assert a.flush_supported is False  # found out once, not called again
    finally:
        a.close()
        b.close()


def test_stock_driver_takes_timeout_s_as_ms():
    stock = PythonCAN(_chan(), bustype="virtual", bitrate=1_000_000)
    try:
        t0 = time.monotonic()
        assert stock.receive(0.0004) is None  # asks for 0.4 ms ...
        assert time.monotonic() - t0 > 0.3    # ... waits 0.4 s
    finally:
        stock.close()


def test_our_driver_takes_timeout_in_seconds():
    drv = PythonCanDriver(f"virtual:{_chan()}")
    try:
        assert drv.receive(0.0) is None        # a poll
        t0 = time.monotonic()
        assert drv.receive(0.05) is None
        # 50 ms, not the stock driver's 50 s
        assert 0.04 < time.monotonic() - t0 < 10.0
    finally:
        drv.close()


def test_stock_dronecan_node_spins_on_our_driver():
    ch = _chan()
    tx, rx = make_node(f"virtual:{ch}", node_id=42), make_node(f"virtual:{ch}")
    got = []
    rx.add_handler(dronecan.uavcan.equipment.esc.RawCommand,
                   lambda e: got.append(list(e.message.cmd)))
    try:
        tx.broadcast(dronecan.uavcan.equipment.esc.RawCommand(cmd=[1, 2, 3, 4]))
        t0 = time.monotonic()
        rx.spin(0.05)  # seconds: returns after ~50 ms, not 50 s
        assert time.monotonic() - t0 < 10.0
        assert got == [[1, 2, 3, 4]]          # the virtual bus delivered it at the send
    finally:
        tx.close()
        rx.close()


def test_remote_and_error_frames_are_skipped_and_counted():
    ch = _chan()
    raw = can.Bus(interface="virtual", channel=ch)
    drv = PythonCanDriver(f"virtual:{ch}")
    try:
        raw.send(can.Message(arbitration_id=0x10, is_remote_frame=True, is_extended_id=True))
        raw.send(can.Message(arbitration_id=0x11, is_error_frame=True))
        raw.send(can.Message(arbitration_id=0x12, data=b"\x01", is_extended_id=False))
        f = drv.receive(0.1)
        assert f.id == 0x12 and not f.extended
        assert drv.skipped_non_data_frames == 2
    finally:
        raw.shutdown()
        drv.close()


@pytest.mark.parametrize("spec, want", [
    ("virtual", IfaceSpec("virtual", "mavaug")),
    ("virtual:x1", IfaceSpec("virtual", "x1")),
    ("can:virtual:x1", IfaceSpec("virtual", "x1")),
    ("udp_multicast", IfaceSpec("udp_multicast", DEFAULT_MCAST_GROUP, DEFAULT_MCAST_PORT)),
    ("udp_multicast:239.1.2.3@5000", IfaceSpec("udp_multicast", "239.1.2.3", 5000)),
    ("udp_multicast:ff15::1", IfaceSpec("udp_multicast", "ff15::1", DEFAULT_MCAST_PORT)),
    ("socketcan:vcan0", IfaceSpec("socketcan", "vcan0")),
])
def test_interface_strings_parse(spec, want):
    assert parse_iface(spec) == want


@pytest.mark.parametrize("spec", ["pcan:1", "socketcan", "udp_multicast:239.1.2.3@0",
                                  "udp_multicast@port", ""])
def test_bad_interface_strings_are_rejected(spec):
    with pytest.raises(CanIfaceError):
        parse_iface(spec)
