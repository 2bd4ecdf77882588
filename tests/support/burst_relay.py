"""A UDP relay that delivers the vehicle's ticks as a real flight controller's link may: in bursts,
or jittered. Run it as a process between the vehicle and the companion.

    python tests/support/burst_relay.py VEHICLE_SIDE_PORT COMPANION_PORT STATS_JSON
                                        [--mode bunch|jitter|pass] [--seed N] [--pause-ms MS]
                                        [--drop-param NAME] [--set-param NAME=VALUE]
                                        [--bytewise-param NAME]

The vehicle sends to ``127.0.0.1:VEHICLE_SIDE_PORT`` (``sitl-plant --out udpout:...``); the relay
forwards its datagrams to the companion at ``127.0.0.1:COMPANION_PORT`` (``mavaug connect
udp:...``), and the companion's datagrams back to the vehicle's address (learned from its first
datagram) at once, unchanged. Towards the companion:

- ``bunch``: every datagram is held, and all that are held go out together at release times
  5 to 6 ms apart (uniform random): 2 or 3 ticks at a time at 500 Hz, like ArduPilot's SITL,
  whose simulator sleeps only once it is 5 ms ahead of the wall clock;
- ``jitter``: each datagram goes out 2 ms +- 2 ms (uniform random) after it came in, but never
  before the one ahead of it (the order is kept);
- ``pass``: at once.

The vehicle's PARAM_VALUE frames can be changed on the way, as another autopilot would send
them (the frame re-signed with nothing: use it without signing): ``--drop-param NAME`` leaves
them out (a vehicle without that parameter), ``--set-param NAME=VALUE`` replaces the value,
``--bytewise-param NAME`` sends the INT32 value's bytes as the float (PX4's bytewise encoding:
1 becomes 1.4e-45). Each option may be repeated.

SIGUSR1: forward nothing to the companion for ``--pause-ms`` (default 100 ms; what comes from the
vehicle meanwhile is dropped, as by a link that stops), then go on. SIGTERM: write the counts as
JSON and exit. Prints ``relay: ready`` once both sockets are bound, and ``relay: paused ...``
when a pause ends.

The counts: datagrams each way, the vehicle's ticks forwarded (datagrams holding a HIGHRES_IMU),
the releases that carried ticks (``bunch``) with the ticks per release and the time between
releases, each datagram's hold (ms, percentiles), and the pauses (``time.time()`` of their start
and end, and the ticks dropped in them).
"""

from __future__ import annotations

import argparse
import collections
import heapq
import json
import random
import select
import signal
import socket
import sys
import time

HIGHRES_IMU = 105
PARAM_VALUE, PARAM_VALUE_CRC_EXTRA = 22, 220
_STX2, _STX1 = 0xFD, 0xFE


def _frames(data: bytes) -> list:
    """The MAVLink 2 frames of a datagram, as bytes (what follows a frame that is not one is
    kept as it is, in one piece)."""
    out, i, size = [], 0, len(data)
    while i + 12 <= size and data[i] == _STX2:
        n = 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
        out.append(data[i:i + n])
        i += n
    if i < size:
        out.append(data[i:])
    return out


def rewrite_params(data: bytes, drop=(), set_to=None, bytewise=()) -> bytes:
    """``data`` with its PARAM_VALUE frames for the names in ``drop`` left out, those in
    ``set_to`` (name -> value) given that value, and those in ``bytewise`` given the bytes of
    their INT32 value as the float; a changed frame gets its CRC again (unsigned frames)."""
    import struct

    from pymavlink.generator.mavcrc import x25crc
    set_to = set_to or {}
    out = []
    for f in _frames(data):
        if len(f) < 12 or f[0] != _STX2 or (f[7] | (f[8] << 8) | (f[9] << 16)) != PARAM_VALUE:
            out.append(f)
            continue
        ln = f[1]
        payload = f[10:10 + ln] + bytes(25 - ln)          # MAVLink 2 cuts trailing zeros
        value, count, index, pid, ptype = struct.unpack("<fHH16sB", payload)
        name = pid.rstrip(b"\0").decode(errors="replace")
        if name in drop:
            continue
        if name in set_to:
            value = float(set_to[name])
        elif name in bytewise:
            value = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        else:
            out.append(f)
            continue
        payload = struct.pack("<fHH16sB", value, count, index, pid, ptype).rstrip(b"\0") or b"\0"
        head = bytes([_STX2, len(payload), 0]) + f[3:10]
        crc = x25crc(head[1:] + payload)
        crc.accumulate(bytes([PARAM_VALUE_CRC_EXTRA]))
        out.append(head + payload + struct.pack("<H", crc.crc))
    return b"".join(out)


def ticks_in(data: bytes) -> int:
    """The HIGHRES_IMU frames in a datagram of MAVLink frames (1 or 2), by their headers alone."""
    n, i, size = 0, 0, len(data)
    while i + 8 <= size:
        stx = data[i]
        if stx == _STX2 and i + 10 <= size:
            ln, incompat = data[i + 1], data[i + 2]
            msgid = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
            i += 12 + ln + (13 if incompat & 1 else 0)
        elif stx == _STX1:
            ln, msgid = data[i + 1], data[i + 5]
            i += 8 + ln
        else:
            break
        n += msgid == HIGHRES_IMU
    return n


def _pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q / 100.0 * (len(xs) - 1))))] if xs else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("vehicle_port", type=int)
    ap.add_argument("companion_port", type=int)
    ap.add_argument("stats_json")
    ap.add_argument("--mode", choices=("bunch", "jitter", "pass"), default="bunch")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--pause-ms", type=float, default=100.0)
    ap.add_argument("--drop-param", action="append", default=[])
    ap.add_argument("--set-param", action="append", default=[])
    ap.add_argument("--bytewise-param", action="append", default=[])
    a = ap.parse_args(argv)
    set_to = dict(kv.split("=", 1) for kv in a.set_param)
    rewriting = bool(a.drop_param or set_to or a.bytewise_param)
    rng = random.Random(a.seed)
    vside = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vside.bind(("127.0.0.1", a.vehicle_port))
    cside = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cside.bind(("127.0.0.1", 0))
    for s in (vside, cside):
        s.setblocking(False)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    comp = ("127.0.0.1", a.companion_port)
    st = {"mode": a.mode, "from_vehicle": 0, "to_companion": 0, "from_companion": 0,
          "to_vehicle": 0, "ticks_forwarded": 0, "ticks_dropped_in_pauses": 0, "pauses": []}
    per_release = collections.Counter()     # ticks per release (bunch) -> releases
    gaps_ms, holds_ms = [], []
    state = {"stop": False, "pause_asked": False}
    vehicle_addr = None
    held = []                  # bunch: (t_in, data); jitter: heap of (t_out, seq, t_in, data)
    seq = 0
    last_out = 0.0             # jitter: the last release time (order kept)
    next_release = time.monotonic() + rng.uniform(0.005, 0.006)
    last_release = None
    pause_until = None
    pause_rec = None

    def on_usr1(*_):
        state["pause_asked"] = True

    def on_term(*_):
        state["stop"] = True

    signal.signal(signal.SIGUSR1, on_usr1)
    signal.signal(signal.SIGTERM, on_term)

    def to_companion(data: bytes, t_in: float, now: float) -> int:
        try:
            cside.sendto(data, comp)
        except (ConnectionRefusedError, BlockingIOError):
            return 0
        st["to_companion"] += 1
        holds_ms.append((now - t_in) * 1e3)
        n = ticks_in(data)
        st["ticks_forwarded"] += n
        return n

    print("relay: ready", flush=True)
    while not state["stop"]:
        now = time.monotonic()
        if state["pause_asked"]:
            state["pause_asked"] = False
            pause_until = now + a.pause_ms * 1e-3
            pause_rec = {"start_wall": time.time(), "ticks_dropped": 0}
            held.clear()       # what was in flight is lost too
        if pause_until is not None and now >= pause_until:
            pause_until = None
            pause_rec["end_wall"] = time.time()
            st["pauses"].append(pause_rec)
            print(f"relay: paused {a.pause_ms:g} ms, {pause_rec['ticks_dropped']} ticks dropped",
                  flush=True)
        # -- releases due --------------------------------------------------------------------
        if a.mode == "bunch" and now >= next_release:
            if held:
                n = sum(to_companion(d, t_in, now) for t_in, d in held)
                held.clear()
                if n:
                    per_release[n] += 1
                    if last_release is not None:
                        gaps_ms.append((now - last_release) * 1e3)
                    last_release = now
            next_release += rng.uniform(0.005, 0.006)
            if next_release <= now:        # the relay itself was late: start again from now
                next_release = now + rng.uniform(0.005, 0.006)
        elif a.mode == "jitter":
            while held and held[0][0] <= now:
                _, _, t_in, d = heapq.heappop(held)
                to_companion(d, t_in, now)
        if a.mode == "bunch":
            due = next_release
        elif a.mode == "jitter" and held:
            due = held[0][0]
        else:
            due = now + 0.05
        if pause_until is not None:
            due = min(due, pause_until)
        try:
            ready = select.select((vside, cside), (), (), max(0.0, due - time.monotonic()))[0]
        except InterruptedError:
            continue
        for s in ready:
            while True:
                try:
                    data, addr = s.recvfrom(65535)
                except (BlockingIOError, InterruptedError):
                    break
                except ConnectionRefusedError:   # an ICMP error from an earlier send
                    continue
                t_in = time.monotonic()
                if s is vside:
                    vehicle_addr = addr
                    st["from_vehicle"] += 1
                    if rewriting:
                        data = rewrite_params(data, a.drop_param, set_to, a.bytewise_param)
                        if not data:
                            continue
                    if pause_until is not None:
                        n = ticks_in(data)
                        pause_rec["ticks_dropped"] += n
                        st["ticks_dropped_in_pauses"] += n
                    elif a.mode == "bunch":
                        held.append((t_in, data))
                    elif a.mode == "jitter":
                        t_out = max(last_out, t_in + 0.002 + rng.uniform(-0.002, 0.002))
                        last_out = t_out
                        seq += 1
                        heapq.heappush(held, (t_out, seq, t_in, data))
                    else:
                        to_companion(data, t_in, t_in)
                else:
                    st["from_companion"] += 1
                    if vehicle_addr is not None:
                        try:
                            vside.sendto(data, vehicle_addr)
                            st["to_vehicle"] += 1
                        except (ConnectionRefusedError, BlockingIOError):
                            pass
    n_rel = sum(per_release.values())
    st["releases"] = n_rel
    st["ticks_per_release"] = {str(k): v for k, v in sorted(per_release.items())}
    st["mean_ticks_per_release"] = (sum(k * v for k, v in per_release.items()) / n_rel
                                    if n_rel else None)
    st["release_gap_ms"] = {"p5": _pct(gaps_ms, 5), "p50": _pct(gaps_ms, 50),
                            "p95": _pct(gaps_ms, 95)}
    st["hold_ms"] = {"p5": _pct(holds_ms, 5), "p50": _pct(holds_ms, 50),
                     "p95": _pct(holds_ms, 95), "max": max(holds_ms) if holds_ms else None}
    with open(a.stats_json, "w") as fh:
        json.dump(st, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())


# ---------------------------------------------------------------------------------------------
# reading a run through the relay back (tests/system/test_burst_relay.py, bench_bursts.py)

def flown_share(plant_rows, t0_s: float, t1_s: float, held_below_nm: float = -1.0) -> tuple:
    """``(share, n, share_valid, share_of_valid)``: of the plant's ``n`` ticks with
    ``t0_s <= t_s <= t1_s`` (its ``--csv`` rows, a record array), the share that flew the
    companion's u_a holding the load (a valid u_a, ``u_a_valid`` 1, with a pitch torque below
    ``held_below_nm``, N m: the 0.5 kg load of ``load_scenario_file`` needs about -1.37 N m, a
    faded or missing u_a is above -1.0); the share that flew a valid u_a at all (the others had
    none within the vehicle's u_a timeout: an answer later than 20 ms); and the share of those
    that held the load (an answer in time, but faded, is not)."""
    import numpy as np
    w = (plant_rows["t_s"] >= t0_s) & (plant_rows["t_s"] <= t1_s)
    n = int(np.count_nonzero(w))
    valid = w & (plant_rows["u_a_valid"] == 1)
    ok = valid & (plant_rows["u_a_pitch_nm"] < held_below_nm)
    n_valid = int(np.count_nonzero(valid))
    nan = float("nan")
    return (float(np.count_nonzero(ok)) / n if n else nan, n,
            n_valid / n if n else nan, float(np.count_nonzero(ok)) / n_valid if n_valid else nan)


def pause_fades(tlog_path, pauses, limit_nm: float = 2.0) -> list:
    """One dict per relay pause (``pauses``: the relay's ``start_wall`` / ``end_wall``), from the
    companion's .tlog (wall stamps): the last tick received before the gap, the answers after it
    that echo its ``time_usec`` (the first is its answer, the rest the stale fade), ``detect_ms``
    (the first fade output after that tick came in, ms), ``u_nm`` (the answer's pitch u_a, then
    the fade's, N m) and ``largest_step_pct`` (the fade's largest step, % of ``limit_nm``)."""
    import numpy as np

    from mavaug.mavlink import codec
    from support.tlog_read import tlog_records
    recs = tlog_records(tlog_path)
    rx = [(t, s) for t, s in recs if type(s) is codec.Imu and (s.sysid, s.compid) == codec.PLANT]
    tx = [(t, s) for t, s in recs if type(s) is codec.SetActuatorTarget]
    t_rx = np.array([t for t, _ in rx])
    out = []
    for p in pauses:
        # the last tick received before the pause ended: nothing came during it
        g = int(np.searchsorted(t_rx, p["end_wall"])) - 1
        if g < 0 or g + 1 >= len(rx):
            out.append(None)
            continue
        t_last, last = rx[g]
        t_back = rx[g + 1][0]
        echo = [(t, s) for t, s in tx if t_last <= t < t_back and s.time_usec == last.time_usec]
        u = [s.torque_norm[1] * limit_nm for _, s in echo]
        steps = np.abs(np.diff(u)) if len(u) > 1 else np.zeros(0)
        out.append({"gap_ms": (t_back - t_last) * 1e3, "answers": len(echo),
                    "detect_ms": (echo[1][0] - t_last) * 1e3 if len(echo) > 1 else None,
                    "u_nm": u,
                    "largest_step_pct": float(steps.max() / limit_nm * 100) if len(steps) else 0.0})
    return out


def arrivals(tlog_path):
    """``(t_rx, stamp_s)``: the wall time each of the vehicle's ticks was read by the companion
    (its .tlog) and the tick's own ``time_usec`` (s), as arrays in reading order."""
    import numpy as np

    from mavaug.mavlink import codec
    from support.tlog_read import tlog_records
    rx = [(t, s.time_usec * 1e-6) for t, s in tlog_records(tlog_path)
          if type(s) is codec.Imu and (s.sysid, s.compid) == codec.PLANT]
    return np.array([t for t, _ in rx]), np.array([u for _, u in rx])


def lateness_s(t_rx, stamp_s, window: int = 256):
    """How much later each tick was read than the least-delayed of the ``window`` before it
    (and itself): its arrival against the vehicle clock, as the companion's minimum filter sees
    it, s."""
    import numpy as np
    off = t_rx - stamp_s
    lo = np.array([off[max(0, i - window):i + 1].min() for i in range(len(off))])
    return off - lo


def stale_events_explained(csv_rows, tlog_path, t0_s: float, t1_s: float,
                           late_s: float = 0.010, stale_s: float = 0.005) -> tuple:
    """``(explained, unexplained)``: the companion's stale events while its ticks' vehicle time
    was in ``[t0_s, t1_s]`` (its ``--csv`` rows, where ``stale_events`` grows), split by whether
    a tick read since the row before came more than ``late_s`` late against the vehicle clock
    (:func:`lateness_s`: later than any burst the allowance covers, 5 periods = 10 ms at 500 Hz:
    the link or a process stalled), or ``late_s`` + ``stale_s`` after the tick before it (none
    came: a link that stopped). Each is ``(time_usec of the row, largest lateness ms, largest
    gap ms)``."""
    import numpy as np
    t_rx, stamp = arrivals(tlog_path)
    late = lateness_s(t_rx, stamp)
    gap = np.concatenate([[0.0], np.diff(t_rx)])
    tu = csv_rows["time_usec"]
    ev = csv_rows["stale_events"]
    explained, unexplained = [], []
    for j in np.flatnonzero(np.diff(ev) > 0) + 1:
        if not t0_s <= tu[j] * 1e-6 <= t1_s:
            continue
        # the ticks read after the last answered one before the event, up to this row's
        span = (stamp > tu[j - 1] * 1e-6 + 1e-9) & (stamp <= tu[j] * 1e-6 + 1e-9)
        worst = float(late[span].max()) if span.any() else float("inf")
        longest = float(gap[span].max()) if span.any() else float("inf")
        why = worst > late_s or longest > late_s + stale_s
        (explained if why else unexplained).append((int(tu[j]), worst * 1e3, longest * 1e3))
    return explained, unexplained
