"""Faults and mode commands from the CLI, seen by the plant, its telemetry and the companion.

The programs run until the test stops them (SIGINT: logs flushed, exit 0); each step waits for
its event (vehicle time in a CSV, a line in a log) with a generous deadline, and the CLI commands
get a generous --timeout, so a loaded machine only makes the test slower."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from conftest import SIGINT, csv_ends, free_port, load_scenario_file, read_csv, wait_for

from mavaug.mavlink import mavlink2  # noqa: F401  (MAVLINK20 before pymavlink's mavutil)

pytestmark = pytest.mark.system

CLI_TIMEOUT = ("--timeout", 30)   # the CLI's wait for heartbeats and acknowledgements, s


def _last(path):
    ends = csv_ends(path)
    return ends[1] if ends else {}


def _t_param_set(err: str, name: str):
    """Vehicle time of the plant's log line ``t=... s PARAM_SET <name> = ...``, or None."""
    if f"PARAM_SET {name} =" not in err:
        return None
    return float(err.split(f"PARAM_SET {name} =")[0].rsplit("t=", 1)[1].split(" s")[0])


class Observer(threading.Thread):
    """A stock pymavlink peer listening on a ground-station port, recording what it reads."""

    def __init__(self, port):
        super().__init__(daemon=True)
        from pymavlink import mavutil  # after mavlink2 above has set MAVLINK20
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
        self.msgs = []
        self.stop = False

    def run(self):
        while not self.stop:
            m = self.conn.recv_msg()
            if m is None:
                self.conn.select(0.05)
                continue
            if m.get_type() in ("ACTUATOR_CONTROL_TARGET", "SERVO_OUTPUT_RAW", "DEBUG_VECT",
                                "HEARTBEAT"):
                self.msgs.append((m.get_type(), m.get_srcSystem(), m.get_srcComponent(), m))

    def close(self):
        self.stop = True
        self.join(5)
        self.conn.close()


def test_thrust_loss_from_the_cli_is_seen_in_plant_telemetry_and_in_the_estimates(procs, tmp_path):
    p_comp, p_cmd, p_gcs = free_port(), free_port(), free_port()
    obs = Observer(p_gcs)
    obs.start()
    try:
        # both run until the test stops them
        plant = procs.plant("--realtime", "--out", f"udpout:127.0.0.1:{p_comp}",
                            "--out", f"udp:127.0.0.1:{p_cmd}", "--out", f"udpout:127.0.0.1:{p_gcs}")
        csv = tmp_path / "mavaug.csv"
        m = procs.mavaug("connect", f"udp:127.0.0.1:{p_comp}", "--law", "l1", "--csv", csv)
        wait_for(lambda: _last(csv).get("t_s", 0) > 2.0, 60, what="the companion to run")
        r = procs.run_mavaug("inject", "thrust-loss", "--motor", 2, "--d", -12, *CLI_TIMEOUT,
                             f"udpout:127.0.0.1:{p_cmd}")
        assert r.returncode == 0, r.stderr
        assert r.stdout.strip() == "vehicle: MAVAUG_D2 = -12"
        t_inj = wait_for(lambda: _t_param_set(plant.err, "MAVAUG_D2"), 60,
                         what="the plant's log of the PARAM_SET")
        # 2 s of vehicle time after the fault, in the companion's CSV and at the ground station
        t_end = t_inj + 2.0
        wait_for(lambda: _last(csv).get("t_s", 0) > t_end, 60, what=f"vehicle time {t_end:.3f} s")
        wait_for(lambda: any(mm.time_usec * 1e-6 > t_end for k, s, c, mm in list(obs.msgs)
                             if k == "SERVO_OUTPUT_RAW"), 60, what="the ground station's telemetry")
        m.signal(SIGINT)
        assert m.wait(60) == 0, m.err
        plant.signal(SIGINT)
        assert plant.wait(60) == 0
    finally:
        obs.close()
    # in the companion: the lumped disturbance estimate sigma (pitch) and u_a answer the fault
    # (before the stop at t_end, which ramps u_a out)
    d = read_csv(csv)
    before = (d["t_s"] > 1.0) & (d["t_s"] < t_inj)
    after = (d["t_s"] > t_inj + 0.5) & (d["t_s"] < t_end)
    assert np.max(np.abs(d["sigma_pitch_nm"][before])) < 0.02
    assert np.mean(d["sigma_pitch_nm"][after]) < -0.2          # a nose-down torque of ~0.35 N m
    assert np.mean(d["u_a_pitch_nm"][after]) > 0.2          # and u_a cancelling it
    # in the plant's telemetry, as a ground station reads it (SERVO_OUTPUT_RAW is the throttle
    # the motors see): d = -12 % on motor 2, the loop re-balances pitch with motor 3, and both
    # settle ~6 % lower (the test-bed pivots, so collective thrust is not held)
    servo = [(mm.time_usec * 1e-6, mm.servo2_raw, mm.servo3_raw) for k, s, c, mm in obs.msgs
             if k == "SERVO_OUTPUT_RAW" and (s, c) == (1, 1)]
    assert len(servo) > 100
    t = np.array([x[0] for x in servo])
    s2 = np.array([x[1] for x in servo], float)
    s3 = np.array([x[2] for x in servo], float)
    b, a = (t > 1.0) & (t < t_inj), (t > t_inj + 0.5) & (t < t_end)
    assert np.count_nonzero(b) > 10 and np.count_nonzero(a) > 10
    assert np.mean(s2[a]) - np.mean(s2[b]) < -40.0      # PWM us: 10 us per throttle %
    assert np.mean(s3[a]) - np.mean(s3[b]) < -40.0
    assert abs(np.mean(s2[a]) - np.mean(s3[a])) < 10.0
    # and mavaug's estimates reach the ground station through the plant's forwarding
    sig = [mm.y for k, s, c, mm in obs.msgs if k == "DEBUG_VECT" and (s, c) == (1, 191)
           and mm.name == "sigma" and t_inj + 0.5 < mm.time_usec * 1e-6 < t_end]
    assert sig and np.mean(sig) < -0.2


def test_engage_and_disengage_switch_the_running_companion_without_a_bump(procs, tmp_path):
    p_comp, p_cmd = free_port(), free_port()
    scen = load_scenario_file(tmp_path, 3600.0)              # until the test stops it
    plant = procs.plant("--realtime", "--scenario", scen, "--out", f"udpout:127.0.0.1:{p_comp}",
                        "--out", f"udp:127.0.0.1:{p_cmd}")
    csv = tmp_path / "mavaug.csv"
    m = procs.mavaug("connect", f"udp:127.0.0.1:{p_comp}", "--law", "l1", "--csv", csv,
                     "--config", scen)
    wait_for(lambda: _last(csv).get("t_s", 0) > 2.5, 60, what="the load to be compensated")
    # through the vehicle's port: the SITL routes the command to its companion and the ack back
    r = procs.run_mavaug("disengage", *CLI_TIMEOUT, f"udpout:127.0.0.1:{p_cmd}")
    assert r.returncode == 0, r.stderr
    assert "mavaug: disengaged (acknowledged" in r.stdout
    t_off = _last(csv)["t_s"]
    wait_for(lambda: _last(csv).get("t_s", 0) > t_off + 1.0, 60, what="the ramp out")
    # straight to the companion's own port
    r = procs.run_mavaug("engage", *CLI_TIMEOUT, f"udpout:127.0.0.1:{p_comp}")
    assert r.returncode == 0, r.stderr
    assert "mavaug: engaged (acknowledged" in r.stdout
    t_on = _last(csv)["t_s"]
    # ramped in again, and 1 s more (vehicle time)
    wait_for(lambda: (e := _last(csv)).get("t_s", 0) > t_on + 1.5 and e["gain"] == 1.0, 60,
             what="the ramp in")
    # the plant first: mavaug's CSV (a row per tick) then ends engaged; its stop comes after
    plant.signal(SIGINT)
    assert plant.wait(60) == 0
    m.signal(SIGINT)
    assert m.wait(60) == 0, m.err
    assert "disengaged by command from 255/190" in m.out and "engaged by command" in m.out
    d = read_csv(csv)
    eng = d["engaged"]
    sw = np.flatnonzero(np.diff(eng) != 0)
    assert len(sw) == 2 and eng[sw[0]] == 1 and eng[sw[1] + 1] == 1
    ua = d["u_a_pitch_nm"]
    off = slice(sw[0] + 1, sw[1] + 1)
    assert ua[sw[0]] < -1.0                               # compensating the load when switched
    assert np.any(ua[off] == 0.0)                         # ramped out completely
    assert ua[-1] < -1.0                                  # and back in
    ticks = np.maximum(1, np.rint(np.diff(d["time_usec"]) / 2000.0))
    # see test_ctrl_c_...: a stale episode (a stall of the plant >= 5 ms on a loaded machine) is
    # the fade, not a switch; its outputs lie between two rows: that step is left out
    after_stale = np.diff(d["stale_events"]) > 0
    steps = np.abs(np.diff(ua)) / ticks
    steps[after_stale] = 0.0
    for k in sw:  # each switch and the 1 s after it (the law's own answer to the load at 0.5 s,
        #          before any switch, is not a switch)
        assert np.max(steps[k:k + 500]) <= 0.01 * 2.0 + 1e-9   # <= 1 % of the limit a tick


def test_out_of_range_fault_commands_are_refused_before_anything_is_sent(procs):
    port = free_port()
    from mavaug.mavlink.links.udp import UdpLink
    cases = (("thrust-loss", "--motor", 5, "--d", -12),
             ("thrust-loss", "--motor", 0, "--d", -12),
             ("thrust-loss", "--motor", 2, "--d", -100.5),
             ("load", "--arm", 9, "--mass", 0.5),
             ("load", "--arm", 3, "--mass", -1))
    with UdpLink(f"udp:127.0.0.1:{port}") as sink:
        with ThreadPoolExecutor(2) as pool:               # two processes at a time
            runs = list(pool.map(lambda a: procs.run_mavaug("inject", *a,
                                                            f"udpout:127.0.0.1:{port}"), cases))
        for args, r in zip(cases, runs):
            assert r.returncode == 2 and "Invalid value" in r.stderr, args
        assert sink.recv(0.2) is None                     # not one datagram left the CLI


def test_a_command_nobody_acknowledges_exits_non_zero_with_a_clear_message(procs):
    port = free_port()
    with ThreadPoolExecutor(1) as pool:                   # the two at once
        engage = pool.submit(procs.run_mavaug, "engage", "--timeout", 0.5,
                             f"udpout:127.0.0.1:{port}")
        r = procs.run_mavaug("inject", "load", "--arm", 3, "--mass", 0.5, "--timeout", 0.5,
                             f"udpout:127.0.0.1:{port}")
        assert r.returncode != 0 and "no HEARTBEAT from sysid 1 compid 1" in r.stderr
        r = engage.result()
    assert r.returncode != 0 and "no HEARTBEAT from sysid 1 compid 191" in r.stderr


def test_a_rejected_parameter_is_answered_with_the_reason(procs):
    p_cmd = free_port()
    plant = procs.plant("--realtime", "--out", f"udp:127.0.0.1:{p_cmd}")   # until stopped
    from mavaug.mavlink.links.client import GcsClient
    with GcsClient(f"udpout:127.0.0.1:{p_cmd}") as c:
        c.wait_heartbeat(timeout_s=60)
        pv, texts = c.set_param("TRQ_LIM_P", 5.0, timeout_s=30)
        assert pv.value == 2.0 and any("read-only" in t for t in texts)
        pv, texts = c.set_param("SIM_ENGINE_FAIL", 3.5, timeout_s=30)
        assert pv.value == 0.0 and any("integer" in t for t in texts)
        pv, _ = c.set_param("SIM_ENGINE_FAIL", 2.0, timeout_s=30)
        assert pv.value == 2.0
        r = procs.run_mavaug("inject", "clear", *CLI_TIMEOUT, f"udpout:127.0.0.1:{p_cmd}")
        assert r.returncode == 0, r.stderr
        assert "SIM_ENGINE_FAIL = 0" in r.stdout and "MAVAUG_D2 = 0" in r.stdout
    plant.signal(SIGINT)
    assert plant.wait(60) == 0
