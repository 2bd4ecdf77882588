"""Who is who on the wire: identities, command ids, parameter names, and the source allow-list.

Wire conventions (docs/DESIGN.md section 3)
--------------------------------------------
- Identities: plant :data:`PLANT` = (1, 1), companion :data:`COMPANION` = (1, 191); the command
  line tools speak as a ground station, :data:`GCS` = (255, 190). Ground stations are the
  systems :data:`GROUND_SYSIDS` (255, and MAVSDK's 245).
- Torques are normalised to [-1, 1] by the plant's per-axis torque limit, published as the
  parameters :data:`TORQUE_LIMIT_PARAMS` (``TRQ_LIM_R``, ``TRQ_LIM_P``, ``TRQ_LIM_Y``, N m).
- ``ACTUATOR_CONTROL_TARGET`` group 0: controls[0..2] = u_b / limit; ``SET_ACTUATOR_CONTROL_TARGET``
  group 0: controls[0..2] = u_a / limit, time_usec echoing the tick it answers.
- :data:`CMD_MAVAUG_ENGAGE` (MAV_CMD_USER_1, param1 = 1 engage, 0 disengage) to the companion;
  :data:`CMD_SIM_CLEAR_FAULTS` (MAV_CMD_USER_2) to the plant. Both answered by COMMAND_ACK.

pymavlink constants come and go between releases (2.4.50 has no
``MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET``), so a constant that is part of our contract is
looked up with :func:`mav_const`, which falls back to the value the contract fixes.
"""

from __future__ import annotations

from collections.abc import Iterable

from mavaug.mavlink import mavlink2 as _m

MSG = _m  # re-export of the dialect for MAVLINK_MSG_ID_* and enums


def mav_const(name: str, fallback: int) -> int:
    """A constant of pymavlink's common dialect by name, or ``fallback`` if this release lacks it.

    Parameters
    ----------
    name : str
        The constant's name in the dialect, e.g. ``"MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET"``.
    fallback : int
        The value the MAVLink definition gives it (what goes on the wire when pymavlink has
        dropped or not yet added the name).

    Returns
    -------
    int
        The dialect's value when it has the name, else ``fallback``.
    """
    return getattr(_m, name, fallback)


PLANT = (1, 1)
COMPANION = (1, mav_const("MAV_COMP_ID_ONBOARD_COMPUTER", 191))  # (1, 191)
GCS = (255, mav_const("MAV_COMP_ID_MISSIONPLANNER", 190))        # (255, 190)
#: ground stations' system ids: QGroundControl, MAVProxy and mavutil use 255, MAVSDK 245
GROUND_SYSIDS = (255, 245)
#: the allow-list entries of the ground stations: any component of those systems
GROUND = tuple((sysid, None) for sysid in GROUND_SYSIDS)

TORQUE_LIMIT_PARAMS = ("TRQ_LIM_R", "TRQ_LIM_P", "TRQ_LIM_Y")
CMD_MAVAUG_ENGAGE = mav_const("MAV_CMD_USER_1", 31010)
CMD_SIM_CLEAR_FAULTS = mav_const("MAV_CMD_USER_2", 31011)


class AllowList:
    """Which sources may send which message ids.

    Parameters
    ----------
    default : iterable of (sysid, compid or None)
        Sources allowed for any message id without its own entry; compid None = any component.
    per_msg : dict msgid -> iterable of (sysid, compid or None)
        Message ids with their own, stricter list (e.g. SET_ACTUATOR_CONTROL_TARGET from the
        companion only).
    """

    def __init__(self, default: Iterable, per_msg: dict | None = None):
        self._default = self._norm(default)
        self._per = {k: self._norm(v) for k, v in (per_msg or {}).items()}

    @staticmethod
    def _norm(pairs):
        exact, anycomp = set(), set()
        for s, c in pairs:
            (anycomp.add(int(s)) if c is None else exact.add((int(s), int(c))))
        return exact, anycomp

    def allows(self, msgid: int, sysid: int, compid: int) -> bool:
        """Whether a message ``msgid`` from (``sysid``, ``compid``) is taken.

        Parameters
        ----------
        msgid : int
            The message id.
        sysid, compid : int
            The sender.

        Returns
        -------
        bool
            The sender is allowed for that message (its own list, else the default one).
        """
        exact, anycomp = self._per.get(msgid, self._default)
        return (sysid, compid) in exact or sysid in anycomp


def plant_allow_list(companions=(COMPANION,), ground=GROUND) -> AllowList:
    """The plant's policy: u_a only from the companion; other messages from the companion,
    ground stations (:data:`GROUND`: sysids 255 and 245, any component) and the plant's own
    system's components.

    Parameters
    ----------
    companions : sequence of (int, int or None)
        The companions' identities.
    ground : sequence of (int, int or None)
        The ground stations' identities (compid None: any component).

    Returns
    -------
    AllowList
        The policy.
    """
    return AllowList(list(companions) + list(ground),
                     {_m.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: companions})


def companion_allow_list(vehicle=PLANT, ground=GROUND) -> AllowList:
    """The companion's policy: telemetry only from the vehicle; commands from the vehicle (a
    relay) and ground stations.

    Parameters
    ----------
    vehicle : (int, int)
        The vehicle's identity.
    ground : sequence of (int, int or None)
        The ground stations' identities (compid None: any component).

    Returns
    -------
    AllowList
        The policy.
    """
    telemetry = (vehicle,)
    tel_ids = (_m.MAVLINK_MSG_ID_HIGHRES_IMU, _m.MAVLINK_MSG_ID_ATTITUDE,
               _m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, _m.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET,
               _m.MAVLINK_MSG_ID_SYS_STATUS, _m.MAVLINK_MSG_ID_PARAM_VALUE)
    return AllowList([vehicle] + list(ground), {i: telemetry for i in tel_ids})
