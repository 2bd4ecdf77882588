"""The one-shot tools share the link: while another program (a stand-in for MAVProxy or QGC: a
plain socket) holds the port the vehicle streams to, `mavaug inject` and `disengage` reach the
vehicle from an ephemeral port (udpout: to a port the vehicle answers on), and a `udp:` URL on
the held port is one line naming that way, exit status 2."""

from __future__ import annotations

import socket
import threading

import pytest
from click.testing import CliRunner

from mavaug.cli import main

pytestmark = pytest.mark.integration


@pytest.fixture()
def vehicle():
    """A real-time SITL endpoint in a thread: udpout to a held 'ground station' port, and a bound
    port it answers on; yields (held port, vehicle port, endpoint)."""
    from mavaug.config import load_scenario
    from mavaug.mavlink.links.udp import UdpLink
    from sitl_plant.endpoint import PlantEndpoint
    from sitl_plant.session import EndpointConfig
    from sitl_plant.sim import Plant
    held = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    held.bind(("127.0.0.1", 0))
    hp = held.getsockname()[1]
    links = [UdpLink(f"udpout:127.0.0.1:{hp}"), UdpLink("udp:127.0.0.1:0")]
    ep = PlantEndpoint(Plant(load_scenario("paper-load").vehicle), links,
                       EndpointConfig(lockstep=False, duration_s=60.0), log=lambda s: None)
    th = threading.Thread(target=ep.run, daemon=True)
    th.start()
    try:
        yield hp, links[1].local_address[1], ep
    finally:
        ep.stop()
        th.join(10)
        for ln in links:
            ln.close()
        held.close()


def test_inject_reaches_the_vehicle_while_its_ground_station_port_is_held(vehicle):
    hp, vp, ep = vehicle
    r = CliRunner().invoke(main, ["inject", "load", "--arm", "3", "--mass", "0.25", "--timeout",
                                  "5", f"udpout:127.0.0.1:{vp}"])
    assert r.exit_code == 0, r.output
    assert r.stdout.strip() == "vehicle: MAVAUG_LOAD3 = 0.25"
    assert ep.param("MAVAUG_LOAD3") == pytest.approx(0.25)


def test_a_held_udp_port_is_one_line_naming_the_udpout_way(vehicle):
    hp, vp, ep = vehicle
    r = CliRunner().invoke(main, ["inject", "clear", "--timeout", "1", f"udp:127.0.0.1:{hp}"])
    assert r.exit_code == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and f"port {hp} is held by another program" in err[0], r.stderr
    assert "udpout:HOST:PORT" in err[0] and 'docs/MAVLINK.md, "Sharing the link"' in err[0]
