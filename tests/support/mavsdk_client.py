"""A MAVSDK ground station (the native ``mavsdk`` binding, 4.x), run as its own process by
tests/system/test_ground_stations.py: ``python mavsdk_client.py PORT`` listens on udpin PORT,
waits for the vehicle, reads what a ground station reads, sets MAVAUG_D2 = -12, reads every
parameter again and prints one JSON object on stdout (angles in deg, rates in rad/s, specific
force in m/s^2, times in s)."""

from __future__ import annotations

import json
import sys
import time


def _wait(pred, timeout_s: float, what: str):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(0.02)
    raise SystemExit(f"mavsdk_client: timed out after {timeout_s} s waiting for {what}")


def _all(par) -> dict:
    params = par.get_all_params()
    out = {p.name: p.value for p in params.float_params}
    out.update({p.name: p.value for p in params.int_params})
    return out


def main(port: int, timeout_s: float = 60.0) -> dict:
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.info import Info
    from mavsdk.plugins.param import Param
    from mavsdk.plugins.telemetry import Telemetry

    t0 = time.monotonic()
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    m.add_any_connection(f"udpin://127.0.0.1:{port}")
    system = _wait(lambda: m.first_autopilot(1.0), timeout_s, "the vehicle")
    t_found = time.monotonic() - t0
    tel, info, par = Telemetry(system), Info(system), Param(system)
    euler = _wait(lambda: (e := tel.attitude_euler()).timestamp_us > 0 and e, timeout_s,
                  "attitude_euler")
    quat = _wait(lambda: (q := tel.attitude_quaternion()).timestamp_us > 0 and q, timeout_s,
                 "attitude_quaternion")
    imu = _wait(lambda: (i := tel.imu()).timestamp_us > 0 and i, timeout_s, "imu")
    rate = tel.attitude_angular_velocity_body()
    ident = _wait(lambda: _try(info.get_identification), timeout_s, "identification")
    version = _try(info.get_version)
    t1 = time.monotonic()
    all_params = _all(par)
    t_params = time.monotonic() - t1
    par.set_param_float("MAVAUG_D2", -12.0)
    d2 = par.get_param_float("MAVAUG_D2")
    return {"found_s": t_found, "euler_deg": [euler.roll_deg, euler.pitch_deg, euler.yaw_deg],
            "q_wxyz": [quat.w, quat.x, quat.y, quat.z], "euler_t_us": euler.timestamp_us,
            "rate_rad_s": [rate.roll_rad_s, rate.pitch_rad_s, rate.yaw_rad_s],
            "accel_frd_m_s2": [imu.acceleration_frd.forward_m_s2,
                               imu.acceleration_frd.right_m_s2,
                               imu.acceleration_frd.down_m_s2],
            "hardware_uid": str(ident.hardware_uid), "legacy_uid": int(ident.legacy_uid),
            "flight_sw": [version.flight_sw_major, version.flight_sw_minor,
                          version.flight_sw_patch] if version else None,
            "params": all_params, "params_s": t_params, "d2_read_back": d2,
            "params_after": _all(par)}


def _try(f):
    try:
        return f()
    except Exception:  # noqa: BLE001 - InfoError until AUTOPILOT_VERSION arrived
        return None


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]))), flush=True)
