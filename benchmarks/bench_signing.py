"""MAVLink 2 signing: rejection rates, pymavlink's own check for comparison, and the cost.

    python benchmarks/bench_signing.py [--frames 100000] [--runs 2] [--json]
                                       [--attacks-only] [--e2e] [--tree DIR]

1. Rejection at the plant's decoder (mavaug.mavlink.codec.signing.Verifier), ``--frames`` frames per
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
4. A key holder's attacks at the plant's decoder, 20 s at 500 Hz on a clock the bench moves
   (frames far ahead, frames 5 s ahead, 1,000 new streams, replays after a restart): the share
   of ticks whose genuine u_a frame was accepted, by the rules now and before (emulated).
5. ``--e2e``: the same against sitl-plant --realtime and mavaug connect, signed: the share of
   ticks with the companion's u_a applied, MAVAUG_D2 after a replayed PARAM_SET. ``--tree
   DIR`` runs the programs of another checkout (e.g. one from before these rules).
"""

from __future__ import annotations

import argparse
import contextlib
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

from mavaug.mavlink import codec  # noqa: E402
from mavaug.mavlink import mavlink2  # noqa: E402
from mavaug.mavlink.codec import signing  # noqa: E402
from support import fuzz  # noqa: E402

KEY = os.urandom(32)


def _genuine_stream(n):
    comp = codec.Encoder(*codec.COMPANION, signer=signing.Signer(KEY, 0))
    gcs = codec.Encoder(*codec.GCS, signer=signing.Signer(KEY, 0))
    out = []
    for k in range(n):
        out.append(comp.set_actuator_control_target(1000 + k, (0.1, 0.0, 0.0)) if k % 3 else
                   gcs.param_set(codec.PLANT, "MAVAUG_D2", -1.0) if k % 2 else
                   gcs.command_long(codec.PLANT, codec.CMD_SIM_CLEAR_FAULTS))
    return out, comp


def rejection(n: int) -> dict:
    dec = fuzz.target_decoder("plant", signing.Verifier(KEY))
    recorded, comp = _genuine_stream(min(n, 20000))
    ok = sum(len(dec.decode(f)) for f in recorded)
    res = {"genuine": {"sent": len(recorded), "accepted": ok}}
    h = fuzz.Hostile("plant", seed=11, key=KEY, recorded=recorded)
    for cat in fuzz.SIGNING_CATEGORIES:
        before = dict(dec.drops)
        acc = sum(len(dec.decode(h.make(cat))) for _ in range(n))
        after = {k: v - before.get(k, 0) for k, v in dec.drops.items() if v - before.get(k, 0)}
        nxt = dec.decode(comp.set_actuator_control_target(10_000_000, (0.0, 0.0, 0.0)))
        res[cat] = {"sent": n, "accepted": acc, "drops": after,
                    "genuine_after_accepted": len(nxt) == 1}
    res["stream_table"] = len(dec.verifier.streams)
    return res


def pymavlink_holes(n: int) -> dict:
    h = fuzz.Hostile("plant", seed=12, key=KEY)
    enc = codec.Encoder(*codec.COMPANION, signer=signing.Signer(KEY, 0))

    def accepts(mav, frame):
        try:
            return bool(mav.parse_buffer(frame))
        except mavlink2.MAVError:
            return False

    def keyed():
        m = mavlink2.MAVLink(None)
        m.signing.secret_key = KEY
        return m

    # one forged far-future frame, then genuine ones
    mav = keyed()
    accepts(mav, enc.set_actuator_control_target(1, (0.0, 0.0, 0.0)))
    accepts(mav, h.forged_future())
    blocked = sum(not accepts(mav, enc.set_actuator_control_target(2 + k, (0.0, 0.0, 0.0)))
                  for k in range(1000))
    ours = fuzz.target_decoder("plant", signing.Verifier(KEY))
    ours.decode(enc.set_actuator_control_target(5000, (0.0, 0.0, 0.0)))
    ours.decode(h.forged_future())
    ours_blocked = sum(not ours.decode(enc.set_actuator_control_target(5001 + k, (0.0, 0.0, 0.0)))
                       for k in range(1000))
    # forged streams: the table
    mav2 = keyed()
    for _ in range(n):
        accepts(mav2, h.forged_streams())
    ver = fuzz.target_decoder("plant", signing.Verifier(KEY))
    for _ in range(n):
        ver.decode(h.forged_streams())
    # allow_unsigned_callback returning True: wrong-key frames
    mav3 = keyed()
    mav3.signing.allow_unsigned_callback = lambda _m, _id: True
    wrong_ok = sum(accepts(mav3, h.wrong_key()) for _ in range(1000))
    return {"genuine_blocked_after_one_forged_future_frame": {
                "pymavlink": blocked, "mavaug": ours_blocked, "of": 1000},
            "stream_table_after_forged_streams": {"pymavlink": len(mav2.signing.stream_timestamps),
                                                  "mavaug": len(ver.verifier.streams), "frames": n},
            "wrong_key_accepted_with_allow_unsigned_true": {"pymavlink": wrong_ok, "of": 1000}}


def cost(runs: int) -> dict:
    frames, _ = _genuine_stream(20000)
    unsigned = [codec.Encoder(*codec.COMPANION).set_actuator_control_target(k, (0.1, 0, 0))
                for k in range(20000)]
    crc = mavlink2.mavlink_map[mavlink2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET].crc_extra

    def us(fn, items):
        t = time.perf_counter()
        for f in items:
            fn(f)
        return (time.perf_counter() - t) / len(items) * 1e6

    signer = signing.Signer(KEY, 0)
    sign_us = us(lambda f: signer.sign(f, crc), unsigned)
    dec_signed_us = us(fuzz.target_decoder("plant", signing.Verifier(KEY)).decode, frames)
    dec_plain_us = us(fuzz.target_decoder("plant").decode, unsigned)
    from support import flood
    loops = {"off": [], "on": []}
    with tempfile.TemporaryDirectory() as d:
        wd = Path(d)
        key = wd / "k.key"
        key.write_bytes(KEY)
        key.chmod(0o600)
        for i in range(runs):
            for mode in ("off", "on"):
                r = flood.one_run(wd, f"{mode}{i}", 0, key_path=key if mode == "on" else None)
                loops[mode].append(r["plant_stats"]["ticks_per_s"])
    return {"sign_us_per_frame": sign_us, "decode_signed_us_per_frame": dec_signed_us,
            "decode_unsigned_us_per_frame": dec_plain_us,
            "lockstep_ticks_per_s": {k: statistics.median(v) for k, v in loops.items()},
            "lockstep_runs": loops}


# --------------------------------------------------------------------------------------------
# 4. the attacks, at the plant's decoder: the rules now, and the rules before (emulated)

HZ, TICK = 500, signing.UNITS_PER_S // 500
OLD = {"max_future_s": 1e9, "future_tolerance_s": 1e9}  # every timestamp raised the floor


def _frame(ts, ident=codec.COMPANION, link=0):
    """A key holder's frame at ``ts``: HEARTBEAT as the companion, else PARAM_REQUEST_READ."""
    e = codec.Encoder(*ident)
    f = (e.heartbeat(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID)
         if ident == codec.COMPANION
         else e.param_request_read(codec.PLANT, "TRQ_LIM_P"))
    crc = mavlink2.mavlink_map[f[7] | (f[8] << 8) | (f[9] << 16)].crc_extra
    return signing.sign_frame(f, crc, KEY, link, ts)


ATTACKS = {  # tick -> the key holder's frames, from 2 s on
    "one frame at 2^48-1 and one 61 s ahead": lambda k, now: [
        _frame(signing.MAX_TIMESTAMP),
        _frame(now + 61 * signing.UNITS_PER_S)] if k == 2 * HZ else [],
    "10 frames 5 s ahead, every 0.5 s": lambda k, now: [_frame(now + 5 * signing.UNITS_PER_S + 3)]
        if 2 * HZ <= k < 7 * HZ and (k - 2 * HZ) % (HZ // 2) == 0 else [],
    "1000 new streams 30 s ahead": lambda k, now: [  # (255, 1..4) on every link id
        _frame(now + 30 * signing.UNITS_PER_S + i, (255, 1 + i // 256), i % 256)
        for i in range(1000)]
        if k == 2 * HZ else [],
}


def _plant(wall, rules, state_path=None):
    kw = {"reserved": signing.RESERVED_IDENTITIES} if rules == "new" else OLD
    return fuzz.target_decoder("plant",
                               signing.Verifier(KEY, wall=wall, state_path=state_path, **kw))


def _sender(ident, now):
    return codec.Encoder(*ident,
                         signer=signing.Signer(KEY, 0,
                                               signing.TimestampClock(None, wall=lambda: now[0])))


def _ticks(dec, comp, now, n, attack=None, k0=0) -> float:
    """n ticks of genuine u_a (and the attack's frames): the share accepted."""
    ok = 0
    for k in range(n):
        now[0] += TICK
        for f in attack(k, now[0]) if attack else ():
            dec.decode(f)
        ok += len(dec.decode(comp.set_actuator_control_target(1000 * (k0 + k + 1), (0.1, 0, 0))))
    return ok / n


def codec_attacks(seconds: float = 20.0) -> dict:
    """Share of ticks on which the genuine companion's u_a frame is accepted, per attack."""
    res = {}
    for name, attack in ATTACKS.items():
        res[name] = {}
        for rules in ("old", "new"):
            now = [signing.wall_timestamp()]
            res[name][rules] = _ticks(_plant(lambda now=now: now[0], rules),
                                      _sender(codec.COMPANION, now), now, int(seconds * HZ), attack)
    res["replay after a restart"] = out = {}
    # 5 s of genuine frames (u_a, a GCS PARAM_SET every 0.2 s), the plant restarted (cleanly or
    # after a crash; 0.5 s down), all replayed: how many accepted, and the u_a share after it
    for rules, how in (("old", "clean"), ("new", "clean"), ("new", "crash")):
        with tempfile.TemporaryDirectory() as d:
            now = [signing.wall_timestamp()]
            sp = Path(d) / "rx" if rules == "new" else None
            dec = _plant(lambda now=now: now[0], rules, sp)
            comp, gcs = _sender(codec.COMPANION, now), _sender(codec.GCS, now)
            rec = []
            for k in range(5 * HZ):
                now[0] += TICK
                rec.append(comp.set_actuator_control_target(1000 * (k + 1), (0.1, 0, 0)))
                if k % 100 == 0:
                    rec.append(gcs.param_set(codec.PLANT, "MAVAUG_D2", -12.0))
                dec.decode(rec[-1])
            if how == "clean":
                dec.verifier.close()
            now[0] += signing.UNITS_PER_S // 2
            dec = _plant(lambda now=now: now[0], rules, sp)
            out[f"{rules} rules, {how} restart"] = {
                "replays_accepted": sum(len(dec.decode(f)) for f in rec), "replayed": len(rec),
                "u_a_share": _ticks(dec, comp, now, 5 * HZ, k0=10 ** 4)}
    return res


# --------------------------------------------------------------------------------------------
# 5. the same attacks end to end: sitl-plant (real time, 500 Hz) and mavaug connect, signed


def e2e(tree: Path | None = None) -> dict:
    """Each attack on a freshly started plant (mavaug connect runs throughout), then a genuine
    PARAM_SET replayed after a clean and after a crash restart; ``u_a_valid`` from the CSV."""
    import signal
    import subprocess
    from support import flood as FL
    from mavaug.mavlink.links.client import GcsClient
    from mavaug.mavlink.links.udp import UdpLink
    env = dict(FL._env(), **({"PYTHONPATH": str(tree)} if tree else {}))
    res, runs, procs = {}, [], {}
    with tempfile.TemporaryDirectory() as d:
        wd, (comp_port, cmd_port) = Path(d), (FL.free_udp_port(), FL.free_udp_port())
        key, vehicle = wd / "k.key", f"udpout:127.0.0.1:{cmd_port}"
        key.write_bytes(KEY)
        key.chmod(0o600)

        def start(name, argv):
            procs[name] = subprocess.Popen(argv + ["--signing-key", str(key)], env=env,
                                           cwd=str(tree or ROOT), stdout=subprocess.DEVNULL,
                                           stderr=open(wd / f"{name}.err", "ab"))

        def new_plant(sig=signal.SIGINT):
            if runs:
                procs["plant"].send_signal(sig)
                procs["plant"].wait(30)
            runs.append(wd / f"run{len(runs)}.csv")
            start("plant", FL.PLANT + ["--realtime", "--duration", "3600", "--csv", str(runs[-1]),
                                       "--out", f"udpout:127.0.0.1:{comp_port}",
                                       "--out", f"udp:127.0.0.1:{cmd_port}"])

        skip = contextlib.suppress(OSError, ValueError, IndexError)

        def until(t):
            end = time.monotonic() + 60  # vehicle time of the run, from its CSV's last lines
            while time.monotonic() < end:
                with skip, open(runs[-1], "rb") as fh:
                    fh.seek(max(0, fh.seek(0, 2) - 2000))
                    if float(fh.read().splitlines()[-2].split(b",")[1]) >= t:
                        return
                time.sleep(0.005)
            raise RuntimeError(f"the run did not reach t = {t} s")

        def share(t0, t1):
            a = FL.read_csv(runs[-1])
            return float(a["u_a_valid"][(a["t_s"] >= t0) & (a["t_s"] < t1)].mean())

        def gcs(wait_s=10.0):  # a GCS on a new stream (link 5), and how long until it is heard
            c, t = GcsClient(vehicle,
                             signing=signing.from_key_file(key, *codec.GCS, 5)), time.monotonic()
            c.wait_heartbeat(codec.PLANT, wait_s)
            return c, time.monotonic() - t

        sock = UdpLink(vehicle)
        try:
            new_plant()
            start("mavaug", FL.MAVAUG + ["connect", f"udp:127.0.0.1:{comp_port}", "--law", "l1",
                                         "--config", "paper-load"])
            for i, (name, attack) in enumerate(ATTACKS.items()):
                if i:
                    new_plant()
                until(3.0)
                res[f"{name}: before it (1..3 s)"] = share(1.0, 3.0)
                for k in range(0, 9 * HZ, HZ // 10):  # its 9 s, paced by the vehicle's clock
                    until(3.0 + k / HZ)
                    for f in attack(k + 2 * HZ, signing.wall_timestamp()):
                        sock.send(f)
                until(16.0)
                res[name] = share(3.0, 16.0)
            c, res["after the flood, a new GCS stream answered after (s)"] = gcs(60.0)
            for how, sig in (("clean", signal.SIGINT), ("crash", signal.SIGKILL)):
                c = c or gcs()[0]
                recorded = c.enc.param_set(codec.PLANT, "MAVAUG_D2", -12.0)
                c.link.send(recorded)
                c.set_param("MAVAUG_D2", 0.0, 5.0)
                c = c.close()
                new_plant(sig)
                until(0.5)
                sock.send(recorded * 5)  # five copies in one datagram
                c = gcs()[0]
                res[f"restart ({how}): MAVAUG_D2 after the replay (-12: accepted)"] = \
                    c.get_param("MAVAUG_D2", 10.0).value
                c = c.close()
                until(6.0)
                res[f"restart ({how}): u_a share, its first 6 s"] = share(0.0, 6.0)
        finally:
            sock.close()
            for q in procs.values():
                q.send_signal(signal.SIGINT)
                q.wait(30)
    return res


def _print_attacks(res: dict, end_to_end: dict | None) -> None:
    print("4. the plant's decoder, 20 s at 500 Hz: share of ticks whose genuine u_a was accepted")
    for name in ATTACKS:
        print(f"   {name:40s} before {100 * res[name]['old']:6.2f} %   now "
              f"{100 * res[name]['new']:6.2f} %")
    for name, r in res["replay after a restart"].items():
        print(f"   {name:26s}: {r['replays_accepted']} of {r['replayed']} recorded genuine "
              f"frames accepted again; u_a share, next 5 s {100 * r['u_a_share']:.2f} %")
    if end_to_end:
        print("5. end to end (sitl-plant --realtime and mavaug connect, signed; this process the "
              "key holder):")
        for name, v in end_to_end.items():
            pct = "share" in name or "before it" in name or name in ATTACKS
            print(f"   {name:62s} " + (f"{100 * v:6.2f} %" if pct else f"{v:.3g}"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--attacks-only", action="store_true", help="only sections 4 and 5")
    ap.add_argument("--e2e", action="store_true", help="also section 5 (about 90 s)")
    ap.add_argument("--tree", type=Path, help="section 5 runs the programs of this checkout")
    a = ap.parse_args()
    res = {} if a.attacks_only else {
        "rejection": rejection(a.frames), "pymavlink": pymavlink_holes(min(a.frames, 20000)),
        "cost": cost(a.runs)}
    res["attacks"] = codec_attacks()
    if a.e2e or a.tree:
        res["end_to_end"] = e2e(a.tree)
    if a.json:
        print(json.dumps(res, indent=2))
        return
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    if not a.attacks_only:
        _print_codec(res, a)
    _print_attacks(res["attacks"], res.get("end_to_end"))


def _print_codec(res: dict, a) -> None:
    rj = res["rejection"]
    print(f"1. the plant's decoder with a key, {a.frames} frames per category:")
    print("   genuine signed commands     accepted {accepted}/{sent}".format(**rj["genuine"]))
    for cat in fuzz.SIGNING_CATEGORIES:
        r = rj[cat]
        rate = 100.0 * (1 - r["accepted"] / r["sent"])
        print(f"   {cat:15s} rejected {rate:7.3f} % ({r['accepted']} accepted of {r['sent']}); "
              f"drops {r['drops']}; next genuine frame accepted: {r['genuine_after_accepted']}")
    print(f"   stream table after all that: {rj['stream_table']} stream(s) (bound 64)")
    b, s, w = res["pymavlink"].values()
    print("2. pymavlink's own check, same attacks:")
    print(f"   genuine frames blocked after ONE forged far-future frame: pymavlink "
          f"{b['pymavlink']}/{b['of']}, mavaug {b['mavaug']}/{b['of']}")
    print(f"   stream table after {s['frames']} forged-stream frames: pymavlink {s['pymavlink']}, "
          f"mavaug {s['mavaug']}")
    print(f"   wrong-key frames accepted with allow_unsigned_callback -> True: pymavlink "
          f"{w['pymavlink']}/{w['of']} (mavaug has no such switch)")
    c = res["cost"]
    print(f"3. cost: sign {c['sign_us_per_frame']:.2f} us/frame; decode a signed command "
          f"{c['decode_signed_us_per_frame']:.2f} us vs unsigned "
          f"{c['decode_unsigned_us_per_frame']:.2f} us")
    lt = c["lockstep_ticks_per_s"]
    print(f"   lockstep paper-load loop: {lt['off']:.0f} ticks/s without a key, {lt['on']:.0f} "
          f"with (median of {a.runs}; runs {c['lockstep_runs']})")


if __name__ == "__main__":
    main()
