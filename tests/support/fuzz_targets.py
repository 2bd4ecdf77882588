"""The two fuzz targets as the flood sees them: what each program decodes, whom it believes,
and a reference decoder set up like it, which predicts the drops a flood must cause.

``"plant"`` is what sitl-plant reads, ``"companion"`` what ``mavaug connect`` reads. Used by
:mod:`support.fuzz` (the hostile datagrams, which re-exports these names) and by the tests and
benchmarks that compare a program's drop counters with :func:`expected_drops`.
"""

from __future__ import annotations

from mavaug.mavlink import codec, mavlink2

TARGETS = ("plant", "companion")

#: what the two programs decode (mavaug.companion.Companion with --csv, sitl_plant.endpoint)
COMPANION_WANTED = (mavlink2.MAVLINK_MSG_ID_HEARTBEAT, mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU,
                    mavlink2.MAVLINK_MSG_ID_ATTITUDE,
                    mavlink2.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET,
                    mavlink2.MAVLINK_MSG_ID_PARAM_VALUE, mavlink2.MAVLINK_MSG_ID_COMMAND_LONG,
                    mavlink2.MAVLINK_MSG_ID_SYS_STATUS, mavlink2.MAVLINK_MSG_ID_STATUSTEXT)
PLANT_WANTED = (mavlink2.MAVLINK_MSG_ID_HEARTBEAT,
                mavlink2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
                mavlink2.MAVLINK_MSG_ID_PARAM_SET, mavlink2.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
                mavlink2.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, mavlink2.MAVLINK_MSG_ID_COMMAND_LONG,
                mavlink2.MAVLINK_MSG_ID_COMMAND_ACK, mavlink2.MAVLINK_MSG_ID_PARAM_VALUE,
                mavlink2.MAVLINK_MSG_ID_STATUSTEXT, mavlink2.MAVLINK_MSG_ID_DEBUG_VECT,
                mavlink2.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT,
                # what ground stations send on connect (sitl_plant/gcs.py answers them)
                mavlink2.MAVLINK_MSG_ID_COMMAND_INT, mavlink2.MAVLINK_MSG_ID_MISSION_REQUEST_LIST,
                mavlink2.MAVLINK_MSG_ID_MISSION_COUNT, mavlink2.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
                mavlink2.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL, mavlink2.MAVLINK_MSG_ID_TIMESYNC,
                mavlink2.MAVLINK_MSG_ID_PING)
GROUND = ((255, None), (245, None))


def target_decoder(target: str, verifier=None) -> codec.Decoder:
    """A decoder with the allow-list and wanted ids of ``target``."""
    if target == "plant":
        return codec.Decoder(codec.plant_allow_list(ground=GROUND), wanted=PLANT_WANTED,
                             verifier=verifier)
    if target == "companion":
        return codec.Decoder(codec.companion_allow_list(ground=GROUND), wanted=COMPANION_WANTED,
                             verifier=verifier)
    raise ValueError(f"target {target!r}: expected one of {TARGETS}")


def expected_drops(target: str, datagrams, verifier=None, genuine_streams=()) -> dict:
    """What the target's decoder must do with ``datagrams`` (bytes): drops by reason,
    ``accepted`` (samples decoded: only ``rejected_values`` should give any) and ``ignored``.

    The reference decoder is primed as a running target is: time stamps of the vehicle /
    companion already far on (so stamps below ``past_us`` are behind), and with a
    ``verifier`` the ``genuine_streams`` ((link_id, sysid, compid) -> timestamp) already heard.
    """
    dec = target_decoder(target, verifier)
    big = 1 << 62
    src = codec.PLANT if target == "companion" else codec.COMPANION
    for msgid in (mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU,
                  mavlink2.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET,
                  mavlink2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
                  mavlink2.MAVLINK_MSG_ID_ATTITUDE,
                  mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION):
        dec._last_time[(src[0], src[1], msgid)] = big
    if verifier is not None:
        for k, ts in dict(genuine_streams).items():
            verifier.streams[k] = ts
    accepted = 0
    for d in datagrams:
        accepted += len(dec.decode(d))
    return {"drops": dict(dec.drops), "accepted": accepted, "ignored": dec.ignored,
            "datagrams": dec.datagrams}
