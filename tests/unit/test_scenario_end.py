"""The normal end of a run: the vehicle's session says it (sitl_plant/session.py ended(): the
STATUSTEXT and a HEARTBEAT with MAV_STATE_POWEROFF), and the companion's session, fed those
frames through the codec, ends with one note (mavaug/companion/session.py)."""

from __future__ import annotations

import pytest

from mavaug.companion import session as companion_session
from mavaug.config import load_scenario
from mavaug.mavlink import codec, mavlink2
from sitl_plant import session as plant_session

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("paper-load")


def _ended_frames(scenario) -> list:
    from sitl_plant.session import EndpointConfig, PlantSession
    from sitl_plant.sim import Plant
    s = PlantSession(Plant(scenario.vehicle), EndpointConfig(lockstep=True), log=lambda _: None)
    return s.ended()


def _companion(scenario):
    from test_companion_session import _session
    ses, _ = _session(scenario, lockstep=True)
    return ses


def _decode(data: bytes) -> list:
    return codec.Decoder(codec.companion_allow_list(ground=[(255, None)])).decode(data)


def test_the_vehicle_says_scenario_ended_and_poweroff(scenario):
    assert companion_session.SCENARIO_ENDED == plant_session.SCENARIO_ENDED
    evs = _decode(b"".join(_ended_frames(scenario)))
    assert [type(e) for e in evs] == [codec.StatusText, codec.Heartbeat]
    assert evs[0].text == "sitl-plant: scenario ended" and (evs[0].sysid,
                                                            evs[0].compid) == codec.PLANT
    assert evs[1].system_status == mavlink2.MAV_STATE_POWEROFF
    assert not evs[1].base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED


@pytest.mark.parametrize("which", ["both", "statustext", "heartbeat"])
def test_the_companion_ends_with_one_note(scenario, which):
    from test_companion_session import PLANT_ADDR
    frames = _ended_frames(scenario)
    frames = {"both": frames, "statustext": frames[:1], "heartbeat": frames[1:]}[which]
    ses = _companion(scenario)
    assert not ses.done and ses.vehicle_ended == ""
    ses.receive(b"".join(frames), PLANT_ADDR, 1.0)
    assert ses.done
    assert len(ses.notes) == 1 and ses.notes[0].startswith("mavaug: the vehicle ended its run (")
    assert ses.vehicle_ended == ("HEARTBEAT MAV_STATE_POWEROFF" if which == "heartbeat"
                                 else "STATUSTEXT 'sitl-plant: scenario ended'")


def test_an_active_heartbeat_or_another_text_is_not_an_end(scenario):
    from test_companion_session import PLANT_ADDR
    enc = codec.Encoder(*codec.PLANT)
    ses = _companion(scenario)
    ses.receive((enc.statustext(5, "sitl-plant: scenario") + enc.pack(
        mavlink2.MAVLink_heartbeat_message(2, 0, 0, 0, mavlink2.MAV_STATE_ACTIVE, 3))), PLANT_ADDR,
        1.0)
    assert not ses.done and ses.vehicle_ended == ""
    gcs = codec.Encoder(*codec.GCS)  # a POWEROFF heartbeat from a ground station: not the vehicle
    off = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, mavlink2.MAV_STATE_POWEROFF, 3)
    ses.receive(gcs.pack(off), ("127.0.0.1", 14550), 1.0)
    assert not ses.done


def test_the_status_line_names_stale_events_as_the_summary_does(scenario):
    from mavaug.companion.status import StatusNumbers, status_line
    s = StatusNumbers(1.0, 500.0, 0, True, 1.0, (0.0, 0.0, 0.0), False, None, None,
                      stale_events=9)
    line = status_line(s, 20.0, 50.0, {})
    assert "engaged gain 1.00  stale events 9  drops 0" in line and "missed" not in line
    assert "stale events" not in status_line(StatusNumbers(1.0, 500.0, 0, True, 1.0, (0.0,) * 3,
                                                           False, None, None), 20.0, 50.0, {})
