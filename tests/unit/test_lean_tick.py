"""The lean tick path: the inlined physics is the reference physics bit for bit, the poller's
back-off and busy-machine rule, and polling a real UDP socket."""

import socket
import time

import pytest

from mavaug.config import load_scenario
from mavaug.mavlink.links import spin
from mavaug.mavlink.links.base import monotonic
from mavaug.mavlink.links.udp import UdpLink
from sitl_plant import dynamics as dyn
from sitl_plant.sim import Plant

pytestmark = pytest.mark.unit


def _reference_pitch_advance(p: Plant, u_a_nm) -> None:
    """One tick of the pitch test-bed the plain way: dyn.pitch_step, MotorBank.step, a sum."""
    tel = p.sense()
    lim = p.torque_limit_nm
    u = [min(max(tel.u_b_nm[k] + u_a_nm[k], -lim[k]), lim[k]) for k in range(3)]
    thr = p.mixer.throttle_pct(tuple(u), p.thrust_total_n)
    th, q = p._theta_rad, p._q_rad_s
    for _ in range(p.substeps):
        p._fifo.append(thr)
        om = p.motors.step(p._fifo.popleft())
        tau = 0.0
        for i in range(p.n_motors):
            tau += p._k_pitch[i] * om[i] * om[i]
        th, q = dyn.pitch_step(th, q, tau, p.physics_dt_s, p._iyy, p._damping[1],
                               p._pendulum_nm, p._load_pitch_nm)
    p._theta_rad, p._q_rad_s = th, q
    p.tick += 1


def test_pitch_advance_is_the_reference_step_bit_for_bit():
    vehicle = load_scenario("paper-load").vehicle
    assert vehicle.mode == "pitch"
    fast, ref = Plant(vehicle), Plant(vehicle)
    for p in (fast, ref):
        p.set_load(3, 0.5)            # a load moment and a pendulum term, both non-zero
        p.set_motor_d(2, -7.5)
    moved = 0.0
    for k in range(400):
        u_a = (0.0, 0.02 * ((k % 7) - 3), 0.0)
        fast.sense()
        fast.advance(u_a)
        _reference_pitch_advance(ref, u_a)
        assert (fast._theta_rad, fast._q_rad_s) == (ref._theta_rad, ref._q_rad_s), k
        assert fast.motors.omega_rad_s == ref.motors.omega_rad_s
        moved = max(moved, abs(fast._theta_rad))
    assert moved > 1e-3               # the comparison saw a moving state, not zeros


def test_spinner_backs_off_on_empty_windows_and_starts_again_on_a_hit():
    sp = spin.Spinner(0.001, runnable=lambda: 1)
    if sp.cpus < 2:
        pytest.skip("fewer than two usable CPUs: the spinner never polls")
    assert sp.window(10.0) == pytest.approx(10.001)
    sp.outcome(False)                 # empty: the next 1 wait sleeps at once
    assert sp.window(11.0) == 11.0
    assert sp.window(12.0) > 12.0
    sp.outcome(False)                 # empty again: the next 3 sleep at once
    assert [sp.window(13.0 + i) > 13.0 + i for i in range(4)] == [False, False, False, True]
    sp.outcome(True)                  # a hit: polling every wait again
    assert all(sp.window(20.0 + i) > 20.0 + i for i in range(5))
    assert (sp.windows, sp.hits) == (8, 1)
    for _ in range(20):               # the back-off is bounded
        sp.window(30.0)
        sp.outcome(False)
    assert sp._backoff == spin.MAX_SKIP


def test_spinner_polls_only_while_the_machine_has_a_cpu_to_spare():
    n = [1]
    sp = spin.Spinner(0.001, runnable=lambda: n[0])
    if sp.cpus < 2:
        pytest.skip("fewer than two usable CPUs: the spinner never polls")
    assert sp.window(0.0) > 0.0       # the first wait looks
    n[0] = sp.cpus + 1                # busier than the CPUs: seen at the next look only
    opened = [sp.window(1.0) > 1.0 for _ in range(spin.CHECK_EVERY)]
    assert opened == [True] * (spin.CHECK_EVERY - 1) + [False]
    assert sp.window(2.0) == 2.0
    n[0] = sp.cpus                    # spare again: polling from the next look on
    opened = [sp.window(3.0) > 3.0 for _ in range(spin.CHECK_EVERY)]
    assert opened == [False] * (spin.CHECK_EVERY - 2) + [True, True]
    assert spin.Spinner(0.0, runnable=lambda: 1).window(5.0) == 5.0   # 0: never


def test_runnable_tasks_reads_the_kernel_and_says_none_without_it(tmp_path):
    n = spin.runnable_tasks()
    assert isinstance(n, int) and n >= 1          # this process is running
    bad = tmp_path / "loadavg"
    bad.write_text("0.5 0.4 0.3\n")
    assert spin.runnable_tasks(str(bad)) is None
    assert spin.runnable_tasks(str(tmp_path / "missing")) is None


def test_recv_polling_catches_a_datagram_and_gives_up_at_its_deadline():
    link = UdpLink("udp:127.0.0.1:0")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    try:
        t0 = monotonic()
        assert link.recv_polling(t0 + 0.005) is None
        assert monotonic() - t0 >= 0.005              # it polled until the deadline
        tx.sendto(b"tick", link.local_address)
        end = monotonic() + 30.0
        got = None
        while got is None and monotonic() < end:     # the datagram may take a moment
            got = link.recv_polling(monotonic() + 0.01)
            time.sleep(0.0)
        assert got is not None and got[0] == b"tick" and got[1] == tx.getsockname()
        assert link.stats["rx"] == 1 and link.stats["rx_bytes"] == 4
    finally:
        tx.close()
        link.close()
