"""The vehicle's pty closes only after its last frames were read
(mavaug/mavlink/links/serial_port.py, PtyLink.close): closing a pty master discards what the
slave's reader has not read yet, and a paced queue still holds the last writes; the vehicle's end
of run is among them. On a real pseudo-terminal pair, with the companion's serial link reading
50 ms after the close began."""

from __future__ import annotations

import threading
import time

import pytest

from mavaug.mavlink import codec
from mavaug.mavlink.links.base import monotonic
from mavaug.mavlink.links.connect import open_link
from mavaug.mavlink.codec.stream_framer import split_frames

pytestmark = pytest.mark.integration

ENC = codec.Encoder(*codec.PLANT)


def test_the_last_frames_written_to_a_pty_reach_a_reader_that_reads_after_the_close():
    veh = open_link("pty:921600")          # 92,160 bytes/s; a TX queue of 10 ms (921 bytes)
    comp = open_link(f"serial:{veh.slave_path}:921600")
    ticks = [b"".join((ENC.highres_imu(2000 * k, (0.1, 0.2, 0.3), (0.0, 0.0, -9.8)),
                       ENC.attitude(2 * k, (0.0, 0.0, 0.1), (0.1, 0.2, 0.3)),
                       ENC.actuator_control_target(2000 * k, (0.1, -0.1, 0.0))))
             for k in range(1, 9)]         # 8 ticks: more than the bucket holds
    end = ENC.statustext(5, "sitl-plant: scenario ended")
    for data in (*ticks, end):             # the first 921 bytes go to the kernel, the rest waits
        assert veh.send(data) == 1
    assert veh.conns[0].out                # paced: still queued in user space
    closer = threading.Thread(target=veh.close)
    t0 = monotonic()
    closer.start()
    time.sleep(0.05)                       # the companion is busy elsewhere for 50 ms
    got = []
    deadline = monotonic() + 10.0
    while (not got or got[-1] != end) and monotonic() < deadline:
        r = comp.recv(0.05)
        if r is not None:
            got += split_frames(r[0])
    closer.join(10.0)
    took_s = monotonic() - t0
    comp.close()
    assert got == split_frames(b"".join(ticks)) + [end]
    assert veh.stats["tx_dropped"] == 0
    assert took_s < 5.0                    # bounded (LINGER_S = 0.25 s once no one reads)
