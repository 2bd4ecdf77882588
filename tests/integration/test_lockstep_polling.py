"""Lockstep over real UDP with the plant polling for every echo (mavaug.mavlink.links.spin): every
tick is still answered, flown and counted once, whatever the machine's load."""

import json
import subprocess
import sys

import pytest
from support.procenv import ROOT, child_env

from mavaug.companion import Companion
from mavaug.config import law_for, load_scenario
from mavaug.mavlink.links.udp import UdpLink
from mavaug.mavlink.links.spin import usable_cpus

pytestmark = pytest.mark.integration


def test_a_polling_plant_flies_every_tick_on_its_echo():
    if usable_cpus() < 2:
        pytest.skip("fewer than two usable CPUs: the plant never polls")
    sc = load_scenario("paper-load")
    link = UdpLink("udp:127.0.0.1:0")
    proc = subprocess.Popen([sys.executable, str(ROOT / "tests" / "support" / "polling_plant.py"),
                             str(link.local_address[1]), "0.4"], env=child_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        comp = Companion(link, law_for("l1", sc), sc.vehicle, quiet=True, out=lambda s: None)
        comp.connect(60.0)
        cst = comp.run(until=lambda: proc.poll() is not None, duration_s=60.0)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        link.close()
    assert proc.returncode == 0, err
    st = json.loads(out.strip().splitlines()[-1])
    assert st["spin_s"] > 0.0 and st["windows"] >= 1            # the plant did poll
    assert st["ticks"] == 200                                      # 0.4 s at 500 Hz
    assert st["lockstep_misses"] == 0 and st["late_u_a"] == 0
    assert st["lockstep_hits"] == st["ua_applied_ticks"] == 200    # each tick on its own echo
    assert cst.ticks == 200 and cst.duplicates == 0 and cst.missed_ticks == 0
