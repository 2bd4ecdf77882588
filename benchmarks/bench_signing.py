"""MAVLink 2 signing: rejection rates, pymavlink's own check for comparison, and the cost.

    python benchmarks/bench_signing.py [--frames 100000] [--runs 2] [--json]

1. Rejection at the plant's decoder (mavaug.mavlink.signing.Verifier), ``--frames`` frames per
   category, every one a command that moves the vehicle (SET_ACTUATOR_CONTROL_TARGET from the
   companion's id, PARAM_SET / COMMAND_LONG from a ground station's): unsigned, MAVLink 1,
   signed with a wrong key, replays of genuine signed frames, forged far-future timestamps,
   forged signatures on random link ids. Printed: accepted / sent, and the genuine frames'
   acceptance after each category (none may be blocked), and the stream table's size.
2. pymavlink 2.4.50's own check on the same attacks: a genuine frame after one forged far-future
   frame, its stream table after the forged-stream flood, and wrong-key frames with an
   ``allow_unsigned_callback`` that returns True.
3. Cost: microseconds to sign and to verify a frame, and the lockstep paper-load loop's ticks/s
   with and without a key (``--runs`` runs each, the median).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # the helpers shared with the tests: tests/support/

from mavaug.mavlink import codec as C  # noqa: E402
from mavaug.mavlink import mavlink2 as M  # noqa: E402
from mavaug.mavlink import signing as S  # noqa: E402
from support import fuzz as F  # noqa: E402

KEY = os.urandom(32)


def _genuine_stream(n):
    comp = C.Encoder(*C.COMPANION, signer=S.Signer(KEY, 0))
    gcs = C.Encoder(*C.GCS, signer=S.Signer(KEY, 0))
    out = []
    for k in range(n):
        out.append(comp.set_actuator_control_target(1000 + k, (0.1, 0.0, 0.0)) if k % 3 else
                   gcs.param_set(C.PLANT, "MAVAUG_D2", -1.0) if k % 2 else
                   gcs.command_long(C.PLANT, C.CMD_SIM_CLEAR_FAULTS))
    return out, comp


def rejection(n: int) -> dict:
    res = {}
    dec = F.target_decoder("plant", S.Verifier(KEY))
    recorded, comp = _genuine_stream(min(n, 20000))
    ok = sum(len(dec.decode(f)) for f in recorded)
    res["genuine"] = {"sent": len(recorded), "accepted": ok}
    h = F.Hostile("plant", seed=11, key=KEY, recorded=recorded)
    for cat in F.SIGNING_CATEGORIES:
        before = dict(dec.drops)
        acc = sum(len(dec.decode(h.make(cat))) for _ in range(n))
        after = {k: v - before.get(k, 0) for k, v in dec.drops.items() if v - before.get(k, 0)}
        nxt = dec.decode(comp.set_actuator_control_target(10_000_000, (0.0, 0.0, 0.0)))
        res[cat] = {"sent": n, "accepted": acc, "drops": after,
                    "genuine_after_accepted": len(nxt) == 1}
    res["stream_table"] = len(dec.verifier.streams)
    return res


def pymavlink_holes(n: int) -> dict:
    h = F.Hostile("plant", seed=12, key=KEY)
    enc = C.Encoder(*C.COMPANION, signer=S.Signer(KEY, 0))

    def accepts(mav, frame):
        try:
            return bool(mav.parse_buffer(frame))
        except M.MAVError:
            return False

    # one forged far-future frame, then genuine ones
    mav = M.MAVLink(None)
    mav.signing.secret_key = KEY
    accepts(mav, enc.set_actuator_control_target(1, (0.0, 0.0, 0.0)))
    accepts(mav, h.forged_future())
    blocked = sum(not accepts(mav, enc.set_actuator_control_target(2 + k, (0.0, 0.0, 0.0)))
                  for k in range(1000))
    ours = F.target_decoder("plant", S.Verifier(KEY))
    ours.decode(enc.set_actuator_control_target(5000, (0.0, 0.0, 0.0)))
    ours.decode(h.forged_future())
    ours_blocked = sum(not ours.decode(enc.set_actuator_control_target(5001 + k, (0.0, 0.0, 0.0)))
                       for k in range(1000))
    # forged streams: the table
    mav2 = M.MAVLink(None)
    mav2.signing.secret_key = KEY
    for _ in range(n):
        accepts(mav2, h.forged_streams())
    ver = F.target_decoder("plant", S.Verifier(KEY))
    for _ in range(n):
        ver.decode(h.forged_streams())
    # allow_unsigned_callback returning True: wrong-key frames
    mav3 = M.MAVLink(None)
    mav3.signing.secret_key = KEY
    mav3.signing.allow_unsigned_callback = lambda _m, _id: True
    wrong_ok = sum(accepts(mav3, h.wrong_key()) for _ in range(1000))
    return {"genuine_blocked_after_one_forged_future_frame": {"pymavlink": blocked, "mavaug": ours_blocked,
                                                              "of": 1000},
            "stream_table_after_forged_streams": {"pymavlink": len(mav2.signing.stream_timestamps),
                                                  "mavaug": len(ver.verifier.streams), "frames": n},
            "wrong_key_accepted_with_allow_unsigned_true": {"pymavlink": wrong_ok, "of": 1000}}


def cost(runs: int) -> dict:
    frames, _ = _genuine_stream(20000)
    unsigned = [C.Encoder(*C.COMPANION).set_actuator_control_target(k, (0.1, 0, 0)) for k in range(20000)]
    signer = S.Signer(KEY, 0)
    crc = M.mavlink_map[M.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET].crc_extra
    t = time.perf_counter()
    for f in unsigned:
        signer.sign(f, crc)
    sign_us = (time.perf_counter() - t) / len(unsigned) * 1e6
    dec = F.target_decoder("plant", S.Verifier(KEY))
    plain = F.target_decoder("plant")
    t = time.perf_counter()
    for f in frames:
        dec.decode(f)
    dec_signed_us = (time.perf_counter() - t) / len(frames) * 1e6
    t = time.perf_counter()
    for f in unsigned:
        plain.decode(f)
    dec_plain_us = (time.perf_counter() - t) / len(unsigned) * 1e6
    from support import flood
    loops = {"off": [], "on": []}
    with tempfile.TemporaryDirectory() as d:
        wd = Path(d)
        key = wd / "k.key"
        key.write_bytes(KEY)
        for i in range(runs):
            for mode in ("off", "on"):
                r = flood.one_run(wd, f"{mode}{i}", 0, key_path=key if mode == "on" else None)
                loops[mode].append(r["plant_stats"]["ticks_per_s"])
    return {"sign_us_per_frame": sign_us, "decode_signed_us_per_frame": dec_signed_us,
            "decode_unsigned_us_per_frame": dec_plain_us,
            "lockstep_ticks_per_s": {k: statistics.median(v) for k, v in loops.items()},
            "lockstep_runs": loops}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    res = {"rejection": rejection(a.frames), "pymavlink": pymavlink_holes(min(a.frames, 20000)),
           "cost": cost(a.runs)}
    if a.json:
        print(json.dumps(res, indent=2))
        return
    rj = res["rejection"]
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    print(f"1. the plant's decoder with a key, {a.frames} frames per category:")
    g = rj["genuine"]
    print(f"   genuine signed commands     accepted {g['accepted']}/{g['sent']}")
    for cat in F.SIGNING_CATEGORIES:
        r = rj[cat]
        rate = 100.0 * (1 - r["accepted"] / r["sent"])
        print(f"   {cat:15s} rejected {rate:7.3f} % ({r['accepted']} accepted of {r['sent']}); "
              f"drops {r['drops']}; next genuine frame accepted: {r['genuine_after_accepted']}")
    print(f"   stream table after all that: {rj['stream_table']} stream(s) (bound 64)")
    p = res["pymavlink"]
    b = p["genuine_blocked_after_one_forged_future_frame"]
    s = p["stream_table_after_forged_streams"]
    w = p["wrong_key_accepted_with_allow_unsigned_true"]
    print("2. pymavlink's own check, same attacks:")
    print(f"   genuine frames blocked after ONE forged far-future frame: pymavlink {b['pymavlink']}/"
          f"{b['of']}, mavaug {b['mavaug']}/{b['of']}")
    print(f"   stream table after {s['frames']} forged-stream frames: pymavlink {s['pymavlink']}, "
          f"mavaug {s['mavaug']}")
    print(f"   wrong-key frames accepted with allow_unsigned_callback -> True: pymavlink "
          f"{w['pymavlink']}/{w['of']} (mavaug has no such switch)")
    c = res["cost"]
    print("3. cost:")
    print(f"   sign {c['sign_us_per_frame']:.2f} us/frame; decode a signed command "
          f"{c['decode_signed_us_per_frame']:.2f} us vs unsigned {c['decode_unsigned_us_per_frame']:.2f} us")
    lt = c["lockstep_ticks_per_s"]
    print(f"   lockstep paper-load loop: {lt['off']:.0f} ticks/s without a key, {lt['on']:.0f} with "
          f"(median of {a.runs}; runs {c['lockstep_runs']})")


if __name__ == "__main__":
    main()
