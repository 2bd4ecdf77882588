"""What ground stations ask the SITL on connect, over a real UDP socket: MAVSDK and
QGroundControl request AUTOPILOT_VERSION and must get COMMAND_ACK ACCEPTED and the message."""

from __future__ import annotations

import socket
import time

import pytest

from mavaug.mavlink import mavlink2

pytestmark = pytest.mark.integration

MAVSDK = (245, 190)  # MAVSDK's ground-station identity


def _endpoint():
    from mavaug.config import load_scenario
    from mavaug.mavlink.links.udp import UdpLink
    from sitl_plant.endpoint import PlantEndpoint
    from sitl_plant.sim import Plant
    link = UdpLink("udp:127.0.0.1:0")
    return PlantEndpoint(Plant(load_scenario("paper-load").vehicle), [link], log=lambda s: None)


def _ask(ep, frame, want: str, timeout_s: float = 5.0) -> list:
    """Send ``frame`` from a pymavlink peer, serve the endpoint, collect messages until ``want``."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    mav = mavlink2.MAVLink(None, *MAVSDK)
    got = []
    try:
        sock.sendto(frame, ep.links[0].local_address)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and want not in [m.get_type() for m in got]:
            ready = ep.poller.wait(0.05)
            if ready:
                ep._drain(ready)
            try:
                data, _ = sock.recvfrom(65536)
            except BlockingIOError:
                continue
            got += mav.parse_buffer(data) or []
    finally:
        sock.close()
    return got


@pytest.mark.parametrize("command, param1", [
    (mavlink2.MAV_CMD_REQUEST_MESSAGE, float(mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION)),
    (mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1.0)])
def test_a_ground_station_asking_for_autopilot_version_gets_ack_and_message(command, param1):
    ep = _endpoint()
    try:
        req = mavlink2.MAVLink_command_long_message(1, 1, command, 0, param1, 0, 0, 0, 0, 0, 0)
        got = _ask(ep, req.pack(mavlink2.MAVLink(None, *MAVSDK)), "AUTOPILOT_VERSION")
    finally:
        ep.links[0].close()
    types = [m.get_type() for m in got]
    assert "COMMAND_ACK" in types and "AUTOPILOT_VERSION" in types, types
    ack = next(m for m in got if m.get_type() == "COMMAND_ACK")
    assert ack.command == command and ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert (ack.target_system, ack.target_component) == MAVSDK
    ver = next(m for m in got if m.get_type() == "AUTOPILOT_VERSION")
    assert ver.get_srcSystem() == 1 and ver.get_srcComponent() == 1
    assert ver.capabilities & 1024  # SET_ACTUATOR_TARGET in the MAVLink definition
    assert ver.capabilities & mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert ep.stats.commands == 1
