"""Faults and mode commands from the CLI, seen by the plant, its telemetry and the companion."""

from __future__ import annotations

import threading

import numpy as np

from conftest import load_scenario_file, csv_last, free_port, read_csv, wait_for

from mavaug.mavlink import mavlink2  # noqa: F401  (MAVLINK20 before pymavlink's mavutil)
from pymavlink import mavutil  # noqa: E402


class Observer(threading.Thread):
    """A stock pymavlink peer listening on a ground-station port, recording what it reads."""

    def __init__(self, port):
        super().__init__(daemon=True)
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
        plant = procs.plant("--realtime", "--duration", 7, "--out", f"udpout:127.0.0.1:{p_comp}",
                            "--out", f"udp:127.0.0.1:{p_cmd}", "--out", f"udpout:127.0.0.1:{p_gcs}")
        csv = tmp_path / "mavaug.csv"
        m = procs.mavaug("connect", f"udp:127.0.0.1:{p_comp}", "--law", "l1", "--duration", 5.5,
                         "--csv", csv)
        wait_for(lambda: (csv_last(csv, "t_s") or 0) > 2.0, 30, what="the companion to run")
        r = procs.run_mavaug("inject", "thrust-loss", "--motor", 2, "--d", -12,
                             f"udpout:127.0.0.1:{p_cmd}")
        assert r.returncode == 0, r.stderr
        assert r.stdout.strip() == "vehicle: MAVAUG_D2 = -12"
        assert m.wait(40) == 0, m.err
        assert plant.wait(30) == 0
    finally:
        obs.close()
    t_inj = float(plant.err.split("PARAM_SET MAVAUG_D2")[0].rsplit("t=", 1)[1].split(" s")[0])
    # in the companion: the lumped disturbance estimate sigma (pitch) and u_a answer the fault
    d = read_csv(csv)
    before = (d["t_s"] > 1.0) & (d["t_s"] < t_inj)
    after = d["t_s"] > t_inj + 0.5
    assert np.max(np.abs(d["sigma_y"][before])) < 0.02
    assert np.mean(d["sigma_y"][after]) < -0.2          # a nose-down torque of ~0.35 N m
    assert np.mean(d["u_a_y_nm"][after]) > 0.2          # and u_a cancelling it
    # in the plant's telemetry, as a ground station reads it (SERVO_OUTPUT_RAW is the throttle
    # the motors see): d = -12 % on motor 2, the loop re-balances pitch with motor 3, and both
    # settle ~6 % lower (the test-bed pivots, so collective thrust is not held)
    servo = [(mm.time_usec * 1e-6, mm.servo2_raw, mm.servo3_raw) for k, s, c, mm in obs.msgs
             if k == "SERVO_OUTPUT_RAW" and (s, c) == (1, 1)]
    assert len(servo) > 100
    t = np.array([x[0] for x in servo])
    s2 = np.array([x[1] for x in servo], float)
    s3 = np.array([x[2] for x in servo], float)
    b, a = (t > 1.0) & (t < t_inj), t > t_inj + 0.5
    assert np.mean(s2[a]) - np.mean(s2[b]) < -40.0      # PWM us: 10 us per throttle %
    assert np.mean(s3[a]) - np.mean(s3[b]) < -40.0
    assert abs(np.mean(s2[a]) - np.mean(s3[a])) < 10.0
    # and mavaug's estimates reach the ground station through the plant's forwarding
    sig = [mm.y for k, s, c, mm in obs.msgs if k == "DEBUG_VECT" and (s, c) == (1, 191)
           and mm.name == "sigma" and mm.time_usec * 1e-6 > t_inj + 0.5]
    assert sig and np.mean(sig) < -0.2


def test_engage_and_disengage_switch_the_running_companion_without_a_bump(procs, tmp_path):
    p_comp, p_cmd = free_port(), free_port()
    scen = load_scenario_file(tmp_path, 9.0)
    plant = procs.plant("--realtime", "--scenario", scen, "--out", f"udpout:127.0.0.1:{p_comp}",
                        "--out", f"udp:127.0.0.1:{p_cmd}")
    csv = tmp_path / "mavaug.csv"
    m = procs.mavaug("connect", f"udp:127.0.0.1:{p_comp}", "--law", "l1", "--duration", 7.5,
                     "--csv", csv, "--config", scen)
    wait_for(lambda: (csv_last(csv, "t_s") or 0) > 2.5, 30, what="the load to be compensated")
    # through the vehicle's port: the SITL routes the command to its companion and the ack back
    r = procs.run_mavaug("disengage", f"udpout:127.0.0.1:{p_cmd}")
    assert r.returncode == 0, r.stderr
    assert "mavaug: disengaged (acknowledged" in r.stdout
    t_off = csv_last(csv, "t_s")
    wait_for(lambda: (csv_last(csv, "t_s") or 0) > t_off + 1.0, 30, what="the ramp out")
    # straight to the companion's own port
    r = procs.run_mavaug("engage", f"udpout:127.0.0.1:{p_comp}")
    assert r.returncode == 0, r.stderr
    assert "mavaug: engaged (acknowledged" in r.stdout
    assert m.wait(40) == 0, m.err
    assert plant.wait(30) == 0
    assert "disengaged by command from 255/190" in m.out and "engaged by command" in m.out
    d = read_csv(csv)
    eng = d["engaged"]
    sw = np.flatnonzero(np.diff(eng) != 0)
    assert len(sw) == 2 and eng[sw[0]] == 1 and eng[sw[1] + 1] == 1
    ua = d["u_a_y_nm"]
    off = slice(sw[0] + 1, sw[1] + 1)
    assert ua[sw[0]] < -1.0                               # compensating the load when switched
    assert np.any(ua[off] == 0.0)                         # ramped out completely
    assert ua[-1] < -1.0                                  # and back in
    ticks = np.maximum(1, np.rint(np.diff(d["time_usec"]) / 2000.0))
    after_stale = np.diff(d["stale_events"]) > 0      # see test_ctrl_c_...: a stall, not a switch
    assert d["stale_events"][-1] <= 3
    steps = np.abs(np.diff(ua)) / ticks
    steps[after_stale] = 0.0
    for k in sw:  # each switch and the 1 s after it (the law's own answer to the load at 0.5 s,
        #          before any switch, is not a switch)
        assert np.max(steps[k:k + 500]) <= 0.01 * 2.0 + 1e-9   # <= 1 % of the limit a tick


def test_out_of_range_fault_commands_are_refused_before_anything_is_sent(procs):
    port = free_port()
    from mavaug.mavlink.link import UdpLink
    with UdpLink(f"udp:127.0.0.1:{port}") as sink:
        for args in (("thrust-loss", "--motor", 5, "--d", -12),
                     ("thrust-loss", "--motor", 0, "--d", -12),
                     ("thrust-loss", "--motor", 2, "--d", -100.5),
                     ("load", "--arm", 9, "--mass", 0.5),
                     ("load", "--arm", 3, "--mass", -1)):
            r = procs.run_mavaug("inject", *args, f"udpout:127.0.0.1:{port}")
            assert r.returncode == 2 and "Invalid value" in r.stderr, args
        assert sink.recv(0.2) is None                     # not one datagram left the CLI


def test_a_command_nobody_acknowledges_exits_non_zero_with_a_clear_message(procs):
    port = free_port()
    r = procs.run_mavaug("inject", "load", "--arm", 3, "--mass", 0.5, "--timeout", 0.5,
                         f"udpout:127.0.0.1:{port}")
    assert r.returncode != 0 and "no HEARTBEAT from sysid 1 compid 1" in r.stderr
    r = procs.run_mavaug("engage", "--timeout", 0.5, f"udpout:127.0.0.1:{port}")
    assert r.returncode != 0 and "no HEARTBEAT from sysid 1 compid 191" in r.stderr


def test_a_rejected_parameter_is_answered_with_the_reason(procs):
    p_cmd = free_port()
    plant = procs.plant("--realtime", "--duration", 6, "--out", f"udp:127.0.0.1:{p_cmd}")
    from mavaug.mavlink.client import GcsClient
    with GcsClient(f"udpout:127.0.0.1:{p_cmd}") as c:
        c.wait_heartbeat(timeout_s=10)
        pv, texts = c.set_param("TRQ_LIM_P", 5.0)
        assert pv.value == 2.0 and any("read-only" in t for t in texts)
        pv, texts = c.set_param("SIM_ENGINE_FAIL", 3.5)
        assert pv.value == 0.0 and any("integer" in t for t in texts)
        pv, _ = c.set_param("SIM_ENGINE_FAIL", 2.0)
        assert pv.value == 2.0
        r = procs.run_mavaug("inject", "clear", f"udpout:127.0.0.1:{p_cmd}")
        assert r.returncode == 0, r.stderr
        assert "SIM_ENGINE_FAIL = 0" in r.stdout and "MAVAUG_D2 = 0" in r.stdout
    plant.kill()
