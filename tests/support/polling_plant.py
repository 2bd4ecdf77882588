"""A lockstep sitl-plant whose poller always finds a CPU to spare (tests of the polling path).

    python tests/support/polling_plant.py PORT DURATION_S

paper-load in lockstep towards ``udpout:127.0.0.1:PORT`` for DURATION_S of vehicle time, with
:class:`mavaug.mavlink.links.spin.Spinner`'s look at the machine's runnable tasks replaced by "one"
(so it polls however busy the machine is); prints the run's stats and the spinner's windows and
hits as one JSON line.
"""

import json
import sys

from mavaug.config import load_scenario
from mavaug.mavlink.links.udp import UdpLink
from sitl_plant.endpoint import PlantEndpoint
from sitl_plant.session import EndpointConfig
from sitl_plant.sim import Plant


def main() -> None:
    port, duration_s = int(sys.argv[1]), float(sys.argv[2])
    sc = load_scenario("paper-load")
    link = UdpLink(f"udpout:127.0.0.1:{port}")
    ep = PlantEndpoint(Plant(sc.vehicle, sc.config), [link],
                       EndpointConfig(lockstep=True, duration_s=duration_s, wait_companion_s=30.0))
    ep.clock.spinner._runnable = lambda: 1
    st = ep.run()
    link.close()
    sp = ep.clock.spinner
    print(json.dumps({**st.as_dict(), "spin_s": sp.spin_s, "windows": sp.windows,
                      "hits": sp.hits}), flush=True)


if __name__ == "__main__":
    main()
