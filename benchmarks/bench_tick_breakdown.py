"""Where one lockstep tick's time goes: per-stage us/tick on both sides of the wire, in one run.

    python benchmarks/bench_tick_breakdown.py [--ticks 5000] [--rounds 3] [--old DIR]

The vehicle's session (:class:`sitl_plant.session.PlantSession` around paper-load's
:class:`sitl_plant.sim.Plant`) and the companion's (:class:`mavaug.companion.session.
CompanionSession`, L1, engaged) are joined by an in-memory pipe: each tick's datagram is the
bytes ``begin_tick`` publishes, received (decoded by its own decoder) and answered; the answer is
decoded by the vehicle's decoder, handed to ``on_samples`` and flown by ``end_tick``, exactly the
calls the two runners make, with no socket. Each stage is timed with ``perf_counter_ns`` around
the call that does it (a timing wrapper on the instance; its own cost, measured, is printed and
subtracted). The stages:

- vehicle: ``plant.sense`` (physics: sensors, reference, baseline), the tick's frames (the rest
  of ``begin_tick``: four encodes and the SERVO_OUTPUT_RAW at its rate), decoding the answer,
  ``on_samples``, ``plant.advance`` (physics) and the rest of ``end_tick`` (guard, report);
- companion: decoding the tick, ``receive`` without the augmenter (pairing, the answer's
  encode), ``Augmenter.step`` without the law, the law's ``step``, and ``poll`` (telemetry at
  50 Hz of vehicle time, timers);
- the transport floor: a raw struct UDP round trip between two processes (bench_lockstep.py's
  ping-pong) and one process's own ``sendto`` + ``recvfrom`` on 127.0.0.1.

Printed: the calibration figure, then us/tick per stage and the totals. The sum of the stages
plus the floor's round trip is what a lockstep tick over UDP costs at least, leaving out the
runners' loops (``link.recv``, the poller, the clocks), which bench_lockstep.py's run includes.

With ``--old DIR`` (a checkout of an older commit, e.g. ``git worktree add /tmp/old_main
cf529b3``) the wire's share alone, this tree's codec against DIR's, alternating in one run
(each in its own process, the best of the rounds): per tick, the vehicle's four tick frames
encoded and the answer decoded, the companion's tick datagram decoded and its answer encoded,
and the 50 Hz telemetry (seven DEBUG_VECT, four NAMED_VALUE_FLOAT) encoded and decoded, over 10.
"""

from __future__ import annotations

import argparse
import socket
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # tests/support
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_lockstep import ping_pong  # noqa: E402
from support.calibration import calibration_ns  # noqa: E402

from mavaug.companion.vehicle_info import vehicle_from_params  # noqa: E402
from mavaug.companion.session import CompanionSession  # noqa: E402
from mavaug.config import law_for, load_scenario  # noqa: E402
from mavaug.mavlink import codec  # noqa: E402
from sitl_plant.session import EndpointConfig, PlantSession  # noqa: E402
from sitl_plant.sim import Plant  # noqa: E402

_ns = time.perf_counter_ns
PEER = ("127.0.0.1", 14580)


class Stages:
    """ns accumulated per stage name; :meth:`wrap` times a bound method on its instance."""

    def __init__(self):
        self.ns: dict = {}

    def wrap(self, obj, name: str, stage: str) -> None:
        f = getattr(obj, name)
        ns = self.ns
        ns.setdefault(stage, 0)

        def timed(*a, **kw):
            t0 = _ns()
            try:
                return f(*a, **kw)
            finally:
                ns[stage] += _ns() - t0

        setattr(obj, name, timed)

    def add(self, stage: str, dt_ns: int) -> None:
        self.ns[stage] = self.ns.get(stage, 0) + dt_ns


def wrapper_cost_ns(n: int = 200_000) -> float:
    """The timing wrapper's own ns per call (around a no-op)."""
    st = Stages()

    class _Noop:
        def f(self):
            return None

    o = _Noop()
    st.wrap(o, "f", "x")
    t0 = _ns()
    for _ in range(n):
        o.f()
    outer = (_ns() - t0) / n
    inner = st.ns["x"] / n
    return outer - inner, inner   # outside the timed span, inside it (both per call)


def one_round(ticks: int) -> tuple[dict, int]:
    sc = load_scenario("paper-load")
    plant = Plant(sc.vehicle, sc.config)
    ps = PlantSession(plant, EndpointConfig(lockstep=True, companions=((1, 191),)))
    lim = tuple(plant.torque_limit_nm)
    params = {"TRQ_LIM_R": lim[0], "TRQ_LIM_P": lim[1], "TRQ_LIM_Y": lim[2],
              "SIM_LOCKSTEP": 1.0, "SIM_RATE_HZ": 1.0 / plant.dt_s}
    info, veh, _ = vehicle_from_params(PEER, params, sc.vehicle)
    cs = CompanionSession(info, law_for("l1", sc), veh, codec.Encoder(*codec.COMPANION))
    st = Stages()
    st.wrap(plant, "sense", "vehicle: plant.sense (physics)")
    st.wrap(plant, "advance", "vehicle: plant.advance (physics)")
    st.wrap(cs.aug, "step", "companion: Augmenter.step")
    st.wrap(cs.aug._law, "step", "companion: law step")
    st.wrap(cs.dec, "decode", "companion: decode the tick")
    now = 1.0
    link = object()
    for out in (cs.open(now),):
        for o in out:
            ps.on_samples((link, PEER), ps.decode(b"".join(o.frames)), now)
    n_calls = 0
    for _ in range(ticks):
        now += 0.002
        t0 = _ns()
        sends = ps.begin_tick(now)
        t1 = _ns()
        datagram = b"".join(sends[0].frames)
        t2 = _ns()
        t3 = t2
        out = cs.receive(datagram, PEER, now)      # the session decodes it (a wrapped stage)
        t4 = _ns()
        answer = b"".join(out[-1].frames)
        t5 = _ns()
        items = ps.decode(answer)
        t6 = _ns()
        ps.on_samples((link, PEER), items, now)
        t7 = _ns()
        ps.end_tick(now)
        t8 = _ns()
        polled = cs.poll(now)
        t9 = _ns()
        for o in polled:   # the telemetry goes to the vehicle, which forwards it
            items = ps.decode(b"".join(o.frames))
            ps.on_samples((link, PEER), items, now)
        t10 = _ns()
        st.add("vehicle: begin_tick (the rest: the tick's frames)", t1 - t0)
        st.add("vehicle: decode the answer", t6 - t5)
        st.add("vehicle: on_samples", t7 - t6)
        st.add("vehicle: end_tick (the rest: guard, report)", t8 - t7)
        st.add("vehicle: telemetry in (decode, forward)", t10 - t9)
        st.add("companion: receive (the rest: pairing, the answer's encode)", t4 - t3)
        st.add("companion: poll (telemetry, timers)", t9 - t8)
        n_calls += 4
    assert ps.stats.lockstep_hits == ticks, ps.stats
    ns = st.ns
    # nested stages: report each enclosing stage without what it encloses
    ns["vehicle: begin_tick (the rest: the tick's frames)"] -= ns["vehicle: plant.sense (physics)"]
    ns["vehicle: end_tick (the rest: guard, report)"] -= ns["vehicle: plant.advance (physics)"]
    ns["companion: Augmenter.step"] -= ns["companion: law step"]
    ns["companion: receive (the rest: pairing, the answer's encode)"] -= \
        ns["companion: Augmenter.step"] + ns["companion: law step"] \
        + ns["companion: decode the tick"]
    return ns, n_calls


CODEC_RUN = r"""
import json, sys, time
from mavaug.mavlink import codec, mavlink2
N = int(sys.argv[1])
pe, ce = codec.Encoder(*codec.PLANT), codec.Encoder(*codec.COMPANION)
cdec = codec.Decoder(codec.companion_allow_list(ground=[(255, None), (245, None)]),
                     wanted=(mavlink2.MAVLINK_MSG_ID_HEARTBEAT,
                             mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU,
                             mavlink2.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET,
                             mavlink2.MAVLINK_MSG_ID_PARAM_VALUE,
                             mavlink2.MAVLINK_MSG_ID_COMMAND_LONG,
                             mavlink2.MAVLINK_MSG_ID_SYS_STATUS,
                             mavlink2.MAVLINK_MSG_ID_STATUSTEXT))
pdec = codec.Decoder(codec.plant_allow_list(ground=[(255, None), (245, None)]),
                     wanted=(mavlink2.MAVLINK_MSG_ID_HEARTBEAT,
                             mavlink2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
                             mavlink2.MAVLINK_MSG_ID_DEBUG_VECT,
                             mavlink2.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT))
pc = time.perf_counter
w, a, e, q = (0.01, -0.02, 0.03), (0.1, 0.2, -9.8), (0.0, 0.1, 0.0), (1.0, 0.0, 0.0, 0.0)
t0 = pc()
ticks = [b"".join([pe.highres_imu(2000 * k, w, a), pe.attitude(2 * k, e, w),
                   pe.attitude_quaternion(2 * k, q, w),
                   pe.actuator_control_target(2000 * k, (0.1, 0.2, 0.3), 0.25)])
         for k in range(1, N + 1)]
t1 = pc()
for d in ticks:
    cdec.decode(d)
t2 = pc()
answers = [ce.set_actuator_control_target(2000 * k, (0.1, -0.2, 0.3), codec.PLANT)
           for k in range(1, N + 1)]
t3 = pc()
for d in answers:
    pdec.decode(d, with_frames=True)
t4 = pc()
n_tel = N // 10
tel = [b"".join([ce.debug_vect(nm, 20000 * k, (0.1, 0.2, 0.3)) for nm in
                 ("alpha1", "alpha2", "lam", "sigma", "omega_hat", "e", "u_a")]
                + [ce.named_value_float(20 * k, nm, 0.5) for nm in
                   ("mvg_gain", "mvg_eng", "mvg_stale", "mvg_fault")]) for k in range(1, n_tel + 1)]
t5 = pc()
for d in tel:
    pdec.decode(d, with_frames=True)
t6 = pc()
assert cdec.accepted == 2 * N and pdec.accepted == N + 11 * n_tel, (cdec.drops, pdec.drops)
us = 1e6 / N
print(json.dumps({"vehicle: encode the tick's frames": (t1 - t0) * us,
                  "companion: decode the tick": (t2 - t1) * us,
                  "companion: encode the answer": (t3 - t2) * us,
                  "vehicle: decode the answer": (t4 - t3) * us,
                  "companion: encode telemetry (50 Hz)": (t5 - t4) * us,
                  "vehicle: decode telemetry (50 Hz)": (t6 - t5) * us}))
"""


def codec_us(tree: Path, n: int) -> dict:
    """us per tick of the wire's work with ``tree``'s codec (its own process)."""
    import json
    import os
    import subprocess
    env = dict(os.environ, PYTHONPATH=str(tree))
    r = subprocess.run([sys.executable, "-c", CODEC_RUN, str(n)], cwd=tree, env=env,
                       capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        raise RuntimeError(f"{tree}: {r.stderr.strip().splitlines()[-1:]}")
    return json.loads(r.stdout)


def self_sendto_recvfrom(n: int = 20_000) -> float:
    """us of one sendto + recvfrom of a 200-byte datagram to oneself on 127.0.0.1."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    addr = s.getsockname()
    data = bytes(200)
    t0 = time.perf_counter()
    for _ in range(n):
        s.sendto(data, addr)
        s.recvfrom(2048)
    s.close()
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=5000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--old", type=Path, default=None,
                    help="an older checkout: compare the codec's share with its codec")
    a = ap.parse_args()
    cal = calibration_ns()
    outside, inside = wrapper_cost_ns()
    rounds = [one_round(a.ticks)[0] for _ in range(a.rounds)]
    floor_us = 1e6 / ping_pong()
    self_us = self_sendto_recvfrom()
    print(f"calibration: {cal:.1f} ns per plain-float loop iteration")
    print(f"{a.ticks} lockstep ticks of paper-load, L1 engaged, in memory; median of "
          f"{a.rounds} rounds (timing wrapper: {inside / 1000:.2f} us inside its span, "
          f"subtracted)")
    n_wrapped = {"vehicle: plant.sense (physics)", "vehicle: plant.advance (physics)",
                 "companion: Augmenter.step", "companion: law step"}
    tot = {"vehicle": 0.0, "companion": 0.0}
    for stage in rounds[0]:
        v = sorted(r[stage] for r in rounds)[len(rounds) // 2] / a.ticks / 1000.0
        if stage in n_wrapped:
            v -= inside / 1000.0
        tot[stage.split(":")[0]] += v
        print(f"  {stage:62s} {v:7.2f} us/tick")
    print(f"  {'vehicle total':62s} {tot['vehicle']:7.2f} us/tick")
    print(f"  {'companion total':62s} {tot['companion']:7.2f} us/tick")
    print(f"  {'transport floor: raw struct UDP round trip, two processes':62s} "
          f"{floor_us:7.2f} us/tick")
    print(f"  {'(one process: sendto + recvfrom to itself, 200 bytes)':62s} "
          f"{self_us:7.2f} us")
    s = tot["vehicle"] + tot["companion"] + floor_us
    print(f"  {'stages + floor':62s} {s:7.2f} us/tick  = {1e6 / s:.0f} ticks/s at most")
    if a.old is None:
        return
    best_new: dict = {}
    best_old: dict = {}
    rounds, n = max(a.rounds, 5), max(a.ticks, 10_000)
    for _ in range(rounds):
        for tree, best in ((ROOT, best_new), (a.old, best_old)):
            for k, v in codec_us(tree, n).items():
                best[k] = min(best.get(k, float("inf")), v)
    print(f"the codec's share per tick, {n} ticks, best of {rounds} alternating rounds "
          f"(this tree | {a.old} | old / new):")
    for k in best_new:
        o, v = best_old[k], best_new[k]
        print(f"  {k:44s} {v:7.2f} | {o:7.2f} us | {o / v:5.2f}")
    tn, to = sum(best_new.values()), sum(best_old.values())
    print(f"  {'total':44s} {tn:7.2f} | {to:7.2f} us | {to / tn:5.2f}")


if __name__ == "__main__":
    main()
