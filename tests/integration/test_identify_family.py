"""The synthetic validation on every vehicle of configs/vehicles/ (a 30 g micro, a 250-class, a
450-class, an 8 kg heavy lift, whatever files are there at test time): each flown as the 3-DOF
x-frame SITL with gyro noise 0.005 rad/s and a 0.5-15 Hz logarithmic chirp of 15 % of its
torque limit on each axis in turn; ``identify`` must give its inertia within 5 % and its motor
lag within 20 % on every axis. The chirps are 20 s here (60 s in
tests/unit/test_identify_synthetic.py) to keep the tier short; the errors are far inside the
bounds either way (docs/IDENTIFY.md has the table).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from mavaug.config import load_vehicle
from mavaug.identify import identify
from mavaug.identify.synthetic import fly_chirps, sysid_vehicle, truth

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
FAMILY = sorted((ROOT / "configs" / "vehicles").glob("*.toml"))


@pytest.mark.skipif(not FAMILY, reason="no vehicle files in configs/vehicles/")
@pytest.mark.parametrize("path", FAMILY, ids=[p.stem for p in FAMILY])
def test_identify_gives_back_the_vehicle_flown(path):
    vehicle = sysid_vehicle(load_vehicle(str(path)), gyro_noise_rad_s=0.005)
    flight = fly_chirps(vehicle, duration_s=20.0, amplitude_frac=0.15, f0_hz=0.5, f1_hz=15.0)
    ident = identify(flight.log)
    tr = truth(vehicle)
    for i, fit in enumerate(ident.axes):
        t = tr[fit.axis]
        assert fit.ok, (fit.axis, fit.reasons)
        assert ident.inertia_kg_m2(i).value == pytest.approx(t["inertia_kg_m2"], rel=0.05), \
            fit.axis
        assert fit.tau_s.value == pytest.approx(t["tau_s"], rel=0.20), fit.axis
