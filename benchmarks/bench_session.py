"""The companion's tick path in this process, with no socket: per-tick cost, with a calibration.

    python benchmarks/bench_session.py [--ticks 10000] [--repeats 5] [--json] [--baseline FILE]

Each figure is the best of ``--repeats`` runs of ``--ticks`` lockstep ticks (the paper-load
vehicle at 500 Hz, L1 engaged, no logs), in microseconds of this process's CPU time per tick:

1. ``calibration``: a plain-float loop of 1,000,000 iterations, in ns per iteration. The machine's
   speed varies from hour to hour (the CPU is shared). Compare runs by the ``*_per_calib``
   ratios (tick cost / calibration), not by the raw microseconds.
2. ``augmenter``: ``Augmenter.step`` alone, on the same inputs: the floor of any tick path.
3. ``session``: :class:`mavaug.companion.session.CompanionSession` fed each tick's datagram
   with a fake clock, ``receive`` then ``poll`` (its decoding, as ``mavaug connect --quiet``
   decodes, the protocol logic, the augmenter step, the encoding of the answer and of the
   50 Hz telemetry). Skipped where the session does not exist (the code before the split).
4. ``runner``: :class:`mavaug.companion.Companion` (``connect`` then ``run``) over an in-memory
   link whose far end answers like ``sitl-plant --lockstep``: each answer releases the next
   tick's datagram (HIGHRES_IMU, ATTITUDE, ATTITUDE_QUATERNION, ACTUATOR_CONTROL_TARGET). This is
   the whole tick path of the runtime but the socket calls: decode, session, encode, the loop.
5. ``baseline`` (with ``--baseline FILE``): the same for the ``Companion`` of another file.

The in-memory plant's own work (a deque pop and a message id per answer) is included in 4.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import sys
import time
from collections import deque
from pathlib import Path
from types import SimpleNamespace

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # tests/support

from support.calibration import CALIB_N  # noqa: E402
from support.calibration import calibration_ns as _calibration_ns  # noqa: E402
from mavaug.augmenter import Augmenter  # noqa: E402
from mavaug.companion import Companion  # noqa: E402
from mavaug.config import law_for, load_scenario  # noqa: E402
from mavaug.mavlink import codec, mavlink2  # noqa: E402

#: CPU time of this process: a busy machine's other processes do not count (they still slow
#: the caches and the clock, which the calibration figure shows)
_clock = time.process_time
PLANT_ADDR = ("127.0.0.1", 14999)
DT_US = 2000


def calibration_ns() -> float:
    """The same-run calibration figure (tests/support/calibration.py), in CPU time."""
    return _calibration_ns(CALIB_N, _clock)


def _signal(k: int, lim):
    t = k * DT_US * 1e-6
    omega = (0.02 * math.sin(5.0 * t), 0.3 * math.sin(3.0 * t), 0.0)
    u_b_nm = (0.01 * math.cos(4.0 * t), -0.35 + 0.1 * math.cos(2.0 * t), 0.0)
    return omega, u_b_nm, tuple(u / li for u, li in zip(u_b_nm, lim))


def tick_datagrams(n: int, lim) -> list:
    """What a lockstep plant sends for ticks 1..n, one datagram each."""
    enc = codec.Encoder(*codec.PLANT)
    out = []
    for k in range(1, n + 1):
        t_us = k * DT_US
        omega, _, ubn = _signal(k, lim)
        ms = t_us // 1000
        out.append(b"".join([enc.highres_imu(t_us, omega, (0.0, 0.0, -9.81)),
                             enc.attitude(ms, (0.0, 0.01, 0.0), omega),
                             enc.attitude_quaternion(ms, (1.0, 0.0, 0.0, 0.0), omega),
                             enc.actuator_control_target(t_us, tuple(ubn), 0.25)]))
    return out


class InMemoryPlantLink:
    """Stands in for a ``UdpLink``: the far end is a scripted lockstep plant.

    It answers the companion's parameter reads, starts ticking when the companion says ACTIVE,
    and releases tick k + 1 when the answer to tick k arrives; it times the first release to the
    last answer.
    """

    url = "memory:"
    endpoint = SimpleNamespace(binds=True)
    local_address = ("127.0.0.1", 0)

    def __init__(self, datagrams, params: dict):
        self._ticks = datagrams
        self._params = params
        self._enc = codec.Encoder(*codec.PLANT)
        self._dec = codec.Decoder(codec.AllowList([codec.COMPANION]))
        self._q = deque([(self._enc.heartbeat(mavlink2.MAV_TYPE_QUADROTOR,
                                              mavlink2.MAV_AUTOPILOT_GENERIC),
                          PLANT_ADDR)])
        self._k = -1           # index of the tick released last; -1: not ticking yet
        self.answers = 0
        self.t_first = self.t_last = None

    @property
    def done(self) -> bool:
        return self.answers >= len(self._ticks)

    def recv(self, timeout_s=0.0):
        return self._q.popleft() if self._q else None

    def sendto(self, data: bytes, addr) -> bool:
        msgid = data[7] | (data[8] << 8) | (data[9] << 16)
        if msgid == mavlink2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET:
            self.answers += 1
            if self.answers == len(self._ticks):
                self.t_last = _clock()
            self._release()
        elif self._k < 0:
            for ev in self._dec.decode(data):
                if type(ev) is codec.ParamRequestRead and ev.param_id in self._params:
                    self._q.append((self._enc.param_value(ev.param_id, self._params[ev.param_id],
                                                          mavlink2.MAV_PARAM_TYPE_REAL32, 17, 0),
                                    PLANT_ADDR))
                elif type(ev) is codec.Heartbeat and ev.system_status == mavlink2.MAV_STATE_ACTIVE:
                    self.t_first = _clock()
                    self._release()
        return True

    def send(self, data: bytes, now=None) -> int:
        self.sendto(data, None)
        return 1

    def _release(self) -> None:
        if self._k + 1 < len(self._ticks):
            self._k += 1
            self._q.append((self._ticks[self._k], PLANT_ADDR))

    def note_peer(self, addr, now=None) -> bool:
        return True

    def close(self) -> None:
        pass


def bench_augmenter(sc, n: int) -> float:
    aug = Augmenter(law_for("l1", sc), sc.vehicle, engaged=True)
    lim = sc.vehicle.torque_limit_nm
    inputs = [(k * DT_US * 1e-6, *_signal(k, lim)[:2]) for k in range(1, n + 1)]
    step = aug.step
    t0 = _clock()
    for t_s, omega, u_b in inputs:
        step(t_s, omega, u_b)
    return (_clock() - t0) / n * 1e6


def bench_session(sc, datagrams) -> float | None:
    try:
        from mavaug.companion.vehicle_info import VehicleInfo
        from mavaug.companion.session import CompanionSession, companion_decoder
    except ImportError:
        return None
    lim = tuple(sc.vehicle.torque_limit_nm)
    info = VehicleInfo(PLANT_ADDR, lim, True, sc.vehicle.control_rate_hz, True)
    ses = CompanionSession(info, law_for("l1", sc), sc.vehicle, codec.Encoder(*codec.COMPANION),
                           engaged=True, decoder=companion_decoder(attitude=False, reference=False))
    receive, poll = ses.receive, ses.poll
    ses.open(0.0)
    now = 0.0
    t0 = _clock()
    for d in datagrams:
        receive(d, PLANT_ADDR, now)
        poll(now)
        now += 1e-4
    dt = _clock() - t0
    assert ses.stats.ticks == len(datagrams), ses.stats
    return dt / len(datagrams) * 1e6


def bench_runner(sc, datagrams, companion=Companion) -> float:
    lim = tuple(sc.vehicle.torque_limit_nm)
    params = {**dict(zip(codec.TORQUE_LIMIT_PARAMS, lim)), "SIM_LOCKSTEP": 1.0,
              "SIM_RATE_HZ": sc.vehicle.control_rate_hz}
    link = InMemoryPlantLink(datagrams, params)
    comp = companion(link, law_for("l1", sc), sc.vehicle, quiet=True, out=lambda s: None)
    comp.connect(5.0)
    comp.run(until=lambda: link.done)
    comp.close()
    assert link.done and comp.stats.ticks == len(datagrams), comp.stats
    return (link.t_last - link.t_first) / len(datagrams) * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--baseline", metavar="FILE",
                    help="A Python file with another Companion (e.g. `git show REV:mavaug/"
                         "companion.py > old.py`): its runner is timed too, interleaved in this "
                         "process (between processes the spread on this machine is larger than "
                         "a few percent)")
    a = ap.parse_args()
    baseline = _load_companion(a.baseline) if a.baseline else None
    sc = load_scenario("paper-load")
    datagrams = tick_datagrams(a.ticks, sc.vehicle.torque_limit_nm)
    runs = {"calibration": [], "augmenter": [], "session": [], "runner": [], "baseline": []}
    for _ in range(a.repeats):  # interleaved, so a slow spell hits every figure alike
        runs["calibration"].append(calibration_ns())
        runs["augmenter"].append(bench_augmenter(sc, a.ticks))
        s = bench_session(sc, datagrams)
        if s is not None:
            runs["session"].append(s)
        runs["runner"].append(bench_runner(sc, datagrams))
        if baseline is not None:
            runs["baseline"].append(bench_runner(sc, datagrams, baseline))
    best = {k: min(v) for k, v in runs.items() if v}
    calib = best["calibration"]
    res = {"ticks": a.ticks, "repeats": a.repeats, "calibration_ns_per_iter": calib,
           **{f"{k}_us_per_tick": v for k, v in best.items() if k != "calibration"},
           **{f"{k}_per_calib": v * 1000.0 / calib for k, v in best.items() if k != "calibration"},
           "runs": runs, "cpus": os.cpu_count(), "load_avg": os.getloadavg()}
    if a.json:
        print(json.dumps(res, indent=2))
        return
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; best of "
          f"{a.repeats} x {a.ticks} lockstep ticks, L1 engaged, no logs")
    print(f"  calibration  {calib:7.1f} ns per plain-float loop iteration")
    for k in ("augmenter", "session", "runner", "baseline"):
        if k in best:
            print(f"  {k:<11} {best[k]:7.2f} us per tick  = {best[k] * 1000.0 / calib:6.0f} "
                  f"calibration iterations")
        elif k == "session":
            print(f"  {k:<11}     n/a (no mavaug.companion.session in this tree)")
    if "baseline" in best:
        print(f"  runner - baseline {best['runner'] - best['baseline']:+.2f} us per tick (best "
              f"of each); medians {_median(runs['runner']) - _median(runs['baseline']):+.2f}")


def _median(v) -> float:
    return sorted(v)[len(v) // 2]


def _load_companion(path):
    spec = importlib.util.spec_from_file_location("baseline_companion", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod.Companion


if __name__ == "__main__":
    main()
