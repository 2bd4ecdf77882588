"""A chirp flown through the vehicle's real MAVLink session, logged as a .tlog, identified.

The vehicle's session (sitl_plant/session.py, lockstep) publishes each tick's HIGHRES_IMU and
ACTUATOR_CONTROL_TARGET; a companion's encoder answers every tick with SET_ACTUATOR_CONTROL_TARGET
carrying the chirp as u_a; every frame both ways goes into a TlogWriter, as ``mavaug connect
--tlog`` writes it, with the PARAM_VALUEs of TRQ_LIM_R/P/Y the companion reads at connect.
pymavlink reads it back (mavaug/flightlogs/mavaug_logs.py) and the fit gives the vehicle's
pitch inertia and lag. No sockets: the frames go from one session to the other as bytes.
"""

from __future__ import annotations

import numpy as np
import pytest

from mavaug.config import load_vehicle
from mavaug.flightlogs import read_flight_log
from mavaug.identify import identify
from mavaug.identify.synthetic import chirp_excitation, sysid_vehicle
from mavaug.mavlink import codec
from mavaug.mavlink.logs.tlog import TlogWriter
from sitl_plant.session import EVERYONE, EndpointConfig, PlantSession
from sitl_plant.sim import Plant

pytestmark = pytest.mark.integration

COMPANION = ("pipe", 2)


def fly_to_tlog(path, seconds=20.0, axis=1, amplitude=0.15):
    vehicle = sysid_vehicle(load_vehicle("configs/vehicle.toml"))
    plant = Plant(vehicle)
    ps = PlantSession(plant, EndpointConfig(lockstep=True, duration_s=seconds + 2.0))
    enc = codec.Encoder(*codec.COMPANION)
    tlog = TlogWriter(path)
    clock = [1.7e9]

    def log(frames):
        clock[0] += 1e-4
        tlog.write_many(frames, clock[0])

    def to_vehicle(frame, now):
        log([frame])
        for send in ps.on_samples(COMPANION, ps.decode(frame), now):
            if send.to is EVERYONE or send.to == COMPANION:
                log(send.frames)

    for name in codec.TORQUE_LIMIT_PARAMS:      # what the companion asks at connect
        to_vehicle(enc.param_request_read(codec.PLANT, name), 0.0)
    dt = plant.dt_s
    n_rest = int(1.0 / dt)
    unit = chirp_excitation(np.arange(int(seconds / dt)) * dt, 0.5, 15.0)
    ua = np.zeros((n_rest + len(unit) + n_rest, 3))
    ua[n_rest:n_rest + len(unit), axis] = amplitude * unit
    for k in range(len(ua)):
        now = plant.time_s
        for send in ps.begin_tick(now):
            log(send.frames)
        to_vehicle(enc.set_actuator_control_target(ps.t_us, tuple(ua[k])), now)
        ps.end_tick(now)
    tlog.close()
    return vehicle, ps


@pytest.fixture(scope="module")
def tlog_flight(tmp_path_factory):
    path = tmp_path_factory.mktemp("tlog") / "chirp.tlog"
    vehicle, ps = fly_to_tlog(path)
    return path, vehicle, ps


def test_the_tlog_reads_as_the_ticks_flown(tlog_flight):
    path, vehicle, ps = tlog_flight
    log = read_flight_log(path)
    assert log.kind == "tlog"
    assert log.rate_hz == pytest.approx(500.0, rel=1e-6)
    assert len(log.t_s) == ps.stats.ticks
    assert log.torque_limit_nm == pytest.approx(vehicle.torque_limit_nm)   # from PARAM_VALUE
    assert "applied report" in log.streams["torque"]
    # the chirp is on pitch, 15 % of the limit, in the applied report; nothing on the others
    assert np.max(np.abs(log.u_ref_norm[:, 1])) == pytest.approx(0.15, rel=0.02)
    assert np.max(np.abs(log.u_ref_norm[:, [0, 2]])) == 0.0
    assert np.all(np.abs(log.u_norm) <= 1.0)


def test_the_tlog_identifies_pitch(tlog_flight):
    """Pitch: inertia within 5 % (1 % here), lag within 20 %, a model; roll and yaw, never
    excited, refused (no coherent excitation)."""
    path, vehicle, _ = tlog_flight
    ident = identify(read_flight_log(path))
    pitch = ident.axes[1]
    assert pitch.ok, pitch.reasons
    assert ident.inertia_kg_m2(1).value == pytest.approx(vehicle.inertia_kg_m2[1], rel=0.01)
    assert pitch.tau_s.value == pytest.approx(vehicle.motors.lag_s, rel=0.2)
    assert pitch.excitation.source == "reference"
    for fit in (ident.axes[0], ident.axes[2]):
        assert not fit.ok
