"""Floods that used to freeze the real-time loop: is the 500 Hz vehicle still on schedule, and is
the companion's u_a still applied?

    python benchmarks/bench_flood_realtime.py [--kinds heartbeat,wrong-key,random-link]
                                              [--flood-s 4] [--rate-mb-s 1]
                                              [--frames-s 100000]

For each kind, the real programs on loopback (``sitl-plant --realtime --scenario paper-load``
and ``mavaug connect``, signed with a key for the two signed kinds) fly while this process floods
both of the plant's sockets (the one the companion answers to, and the ground-station port) for
``--flood-s`` wall seconds:

- ``heartbeat``: 60 KB datagrams packed with valid-CRC unsigned HEARTBEATs from sysid 255
  (about 2,800 frames each), ``--rate-mb-s`` MB/s;
- ``wrong-key``: the same, each frame signed with a key that is not the vehicle's;
- ``random-link``: one frame a datagram, signed with a wrong key on a random link id,
  ``--frames-s`` frames a second (100k by default: the attack that starved the loop sent 92k
  in a second).

Printed per kind: the vehicle time flown during the flood over the wall time it took (1.00 = on
schedule; the target is within 5 %), the share of the vehicle's ticks in that window with a valid
u_a (target >= 95 %), and the plant's drop counters. The first line is a same-run calibration:
ns per iteration of a plain-float loop, so figures compare across this machine's fast and slow
hours.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.codec import signing
from mavaug.mavlink.links.udp import free_udp_port

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # tests/support
from support.calibration import calibration_ns  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
MAVAUG = [PY, "-c", "import sys; from mavaug.cli import main; sys.argv[0] = 'mavaug'; main()"]
PLANT = [PY, "-m", "sitl_plant.cli"]


def _heartbeat_frames(n: int, signer=None) -> bytes:
    enc = codec.Encoder(255, 190, signer=signer)
    one = enc.heartbeat(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID)
    if signer is None:
        return one * n
    return b"".join(enc.heartbeat(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID)
                    for _ in range(n))


def _csv_window(path: Path, t0_s: float, t1_s: float):
    rows = path.read_text().splitlines()
    names = rows[0].split(",")
    data = np.array([[float(x) for x in r.split(",")] for r in rows[1:-1]])
    d = dict(zip(names, data.T))
    w = (d["t_s"] >= t0_s) & (d["t_s"] < t1_s)
    return d, w


def _last_t(path: Path) -> float:
    with open(path, "rb") as fh:
        fh.seek(0, os.SEEK_END)
        size = fh.tell()
        fh.seek(max(0, size - 4096))
        lines = fh.read().decode(errors="replace").splitlines()
    for ln in reversed(lines[1:-1] if len(lines) > 2 else []):
        try:
            return float(ln.split(",")[1])
        except (ValueError, IndexError):
            continue
    return 0.0


def one(kind: str, flood_s: float, rate_mb_s: float, frames_s: float, work: Path) -> dict:
    signed = kind != "heartbeat"
    key = work / "k.key"
    key.write_bytes(os.urandom(32))
    key.chmod(0o600)
    p_comp, p_gcs = free_udp_port(), free_udp_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    sign = ["--signing-key", str(key)] if signed else []
    plant = subprocess.Popen(PLANT + ["--realtime", "--scenario", "paper-load", "--duration",
                                      "3600", "--out", f"udpout:127.0.0.1:{p_comp}", "--out",
                                      f"udp:127.0.0.1:{p_gcs}", "--csv", str(work / "plant.csv"),
                                      "--stats-json", str(work / "plant.json")] + sign,
                             env=env, stderr=open(work / "plant.err", "w"))
    comp = subprocess.Popen(MAVAUG + ["connect", f"udp:127.0.0.1:{p_comp}", "--law", "l1",
                                      "--config", "paper-load", "--quiet"] + sign,
                            env=env, stdout=open(work / "comp.out", "w"),
                            stderr=subprocess.STDOUT)
    csv = work / "plant.csv"
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end and not (csv.exists() and _last_t(csv) > 2.0):
            time.sleep(0.1)
        m = re.search(r"udpout:127\.0\.0\.1:\d+ \(local 127\.0\.0\.1:(\d+)\)",
                      (work / "plant.err").read_text())
        targets = [("127.0.0.1", p_gcs)] + ([("127.0.0.1", int(m.group(1)))] if m else [])
        wrong = signing.Signer(os.urandom(32), link_id=7)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setblocking(False)
        big = _heartbeat_frames(60_000 // 21, None) if kind == "heartbeat" else None
        t_v0, t_w0 = _last_t(csv), time.monotonic()
        sent = n_sent = 0
        t_end = t_w0 + flood_s
        while time.monotonic() < t_end:
            if kind == "random-link":
                s = signing.Signer(wrong.key, link_id=random.randrange(256))
                frame = codec.Encoder(255, 190, signer=s).heartbeat(mavlink2.MAV_TYPE_GCS,
                                                                    mavlink2.MAV_AUTOPILOT_INVALID)
                burst = [frame] * 50
            else:
                if kind == "wrong-key":
                    big = _heartbeat_frames(60_000 // 34, wrong)
                burst = [big]
            for data in burst:
                for t in targets:
                    try:
                        sock.sendto(data, t)
                        sent += len(data)
                    except BlockingIOError:
                        pass
            if kind != "random-link":  # pace the big datagrams at rate_mb_s
                time.sleep(max(0.0, len(big) * len(targets) / (rate_mb_s * 1e6)))
            else:                      # and the small ones at frames_s
                n_sent += len(burst) * len(targets)
                ahead = n_sent / frames_s - (time.monotonic() - t_w0)
                if ahead > 0:
                    time.sleep(ahead)
        t_w1 = time.monotonic()
        t_v1 = _last_t(csv)
        time.sleep(1.0)
    finally:
        comp.send_signal(2)
        comp.wait(30)
        plant.send_signal(2)
        plant.wait(30)
    d, w = _csv_window(csv, t_v0, t_v1)
    st = json.loads((work / "plant.json").read_text())
    return {"kind": kind, "vehicle_over_wall": (t_v1 - t_v0) / (t_w1 - t_w0),
            "ua_valid_share": float(np.mean(d["u_a_valid"][w])) if w.any() else float("nan"),
            "flood_mb": sent / 1e6, "drops": st["drops"], "overruns": st["overruns"],
            "drain_cut": st.get("drain_cut"), "turned_away": st.get("turned_away"),
            "blocks": st.get("sources_blocked")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default="heartbeat,wrong-key,random-link")
    ap.add_argument("--flood-s", type=float, default=4.0)
    ap.add_argument("--rate-mb-s", type=float, default=1.0)
    ap.add_argument("--frames-s", type=float, default=100_000.0)
    a = ap.parse_args()
    print(f"calibration: {calibration_ns():.1f} ns per plain-float loop iteration")
    for kind in a.kinds.split(","):
        with tempfile.TemporaryDirectory() as tmp:
            r = one(kind, a.flood_s, a.rate_mb_s, a.frames_s, Path(tmp))
        ok = abs(r["vehicle_over_wall"] - 1.0) <= 0.05 and r["ua_valid_share"] >= 0.95
        print(f"{kind:12s} vehicle/wall {r['vehicle_over_wall']:.3f}  u_a valid "
              f"{100 * r['ua_valid_share']:.1f} %  flood {r['flood_mb']:.1f} MB  overruns "
              f"{r['overruns']}  drains cut {r['drain_cut']}  {'PASS' if ok else 'FAIL'}")
        print(f"{'':12s} drops {r['drops']}, turned away unread {r['turned_away']} "
              f"({r['blocks']} blocks)")


if __name__ == "__main__":
    main()
