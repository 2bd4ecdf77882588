"""Real ground stations against `sitl-plant --realtime`: how long each takes to get going.

    python benchmarks/bench_ground_stations.py [--runs 5] [--goal 3.0] [--json] [--tree DIR]

Starts one vehicle sending to one UDP port per client, then:

- MAVProxy with its default modules (MAVFTP on, so it asks for ``@PARAM/param.pack`` first),
  ``--runs`` times, each a new process: the wall time from launch to "Detected vehicle", and
  from there to "Received N parameters" (the vehicle NAKs the FTP request; MAVProxy falls back
  to PARAM_REQUEST_LIST at its next 1 s parameter check);
- MAVSDK (tests/support/mavsdk_client.py): launch to the vehicle found, and get_all_params;
- the QGroundControl-style connect (tests/support/qgc_handshake.py): each step's answer time.

Pass: every MAVProxy run has all parameters within ``--goal`` s of detecting the vehicle, and
every QGC step is answered. ``--tree DIR`` runs the vehicle of another checkout (e.g. ``git
archive COMMIT | tar -x -C DIR`` of the tree before the vehicle answered ground stations) with
the same clients, for the figures before: there MAVProxy waited for its FTP request to time out.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from support.procenv import child_env  # noqa: E402
PY = sys.executable

from mavaug.mavlink.links.udp import free_udp_port  # noqa: E402
from mavaug.mavlink.codec.params import vehicle_params  # noqa: E402


def _env(tree: Path = ROOT):
    return child_env(tree)


class Lines:
    """A child process whose stdout lines are stamped (monotonic s) as they arrive."""

    def __init__(self, argv, tree: Path = ROOT):
        self.t0 = time.monotonic()
        self.p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  stdin=subprocess.DEVNULL, env=_env(tree), cwd=str(tree))
        self.lines: list = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for raw in self.p.stdout:
            self.lines.append((time.monotonic(), raw.decode(errors="replace")))

    def when(self, pattern: str, timeout_s: float = 60.0):
        """(seconds since launch, match) of the first line matching ``pattern``, or None."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for t, line in list(self.lines):
                m = rx.search(line)
                if m:
                    return t - self.t0, m
            time.sleep(0.01)
        return None

    def stop(self):
        if self.p.poll() is None:
            self.p.kill()
        self.p.wait(10)


def _mavproxy() -> str | None:
    p = Path(PY).parent / "mavproxy.py"
    return str(p) if p.exists() else shutil.which("mavproxy.py")


def mavproxy_runs(port: int, runs: int, workdir: Path, timeout_s: float = 60.0) -> list:
    out = []
    for k in range(runs):
        state = workdir / f"mavproxy{k}"
        state.mkdir()
        mp = Lines([PY, _mavproxy(), "--master", f"udp:127.0.0.1:{port}", "--state-basedir",
                    str(state), "--non-interactive"])
        try:
            det = mp.when(r"Detected vehicle 1:1")
            got = mp.when(r"Received (\d+) parameters( \(ftp\))?", timeout_s) if det else None
        finally:
            mp.stop()
        text = "".join(line for _, line in mp.lines)
        out.append({"detected_s": det[0] if det else None,
                    "params_s": got[0] if got else None,
                    "detect_to_params_s": got[0] - det[0] if got and det else None,
                    "count": int(got[1].group(1)) if got else 0,
                    "by_ftp": bool(got and got[1].group(2)),
                    "ftp_timed_out": "FTP: request timed out" in text,
                    "fence_breach": "fence breach" in text})
    return out


def mavsdk_run(port: int) -> dict:
    t0 = time.monotonic()
    r = subprocess.run([PY, str(ROOT / "tests" / "support" / "mavsdk_client.py"), str(port)],
                       capture_output=True, text=True, env=_env(), cwd=str(ROOT), timeout=120)
    wall = time.monotonic() - t0
    if r.returncode != 0:
        return {"error": r.stderr.strip().splitlines()[-1:] or [f"exit {r.returncode}"]}
    d = json.loads(r.stdout)
    return {"wall_s": wall, "found_s": d["found_s"], "params_s": d["params_s"],
            "count": len(d["params"]), "d2_read_back": d["d2_read_back"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="MAVProxy runs")
    ap.add_argument("--goal", type=float, default=3.0,
                    help="seconds from detecting the vehicle to every parameter (MAVProxy)")
    ap.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    ap.add_argument("--step-timeout", type=float, default=30.0,
                    help="seconds each QGC step waits for its answer")
    ap.add_argument("--tree", type=Path, default=ROOT,
                    help="the checkout whose sitl_plant runs (default: this one)")
    a = ap.parse_args(argv)
    from support.qgc_handshake import run as qgc_run
    ports = {c: free_udp_port() for c in ("mavproxy", "mavsdk", "qgc")}
    outs = [x for p in ports.values() for x in ("--out", f"udpout:127.0.0.1:{p}")]
    plant = Lines([PY, "-m", "sitl_plant.cli", "--realtime", "--scenario", "paper-load",
                   "--duration", "3600", "--quiet", *outs], tree=a.tree.resolve())
    res: dict = {"n_params": len(vehicle_params()), "tree": str(a.tree)}
    try:
        time.sleep(1.0)
        res["qgc"] = [{"step": s.name, "answered": s.answered, "latency_s": s.latency_s}
                      for s in qgc_run(ports["qgc"], a.step_timeout)]
        res["mavsdk"] = mavsdk_run(ports["mavsdk"])
        with tempfile.TemporaryDirectory(prefix="mavaug-gcs-bench-") as tmp:
            res["mavproxy"] = mavproxy_runs(ports["mavproxy"], a.runs, Path(tmp)) \
                if _mavproxy() else []
    finally:
        plant.stop()
    mp = res["mavproxy"]
    d2p = [r["detect_to_params_s"] for r in mp if r["detect_to_params_s"] is not None]
    ok = (len(d2p) == len(mp) > 0 and max(d2p) <= a.goal
          and all(r["count"] == res["n_params"] for r in mp)
          and all(s["answered"] for s in res["qgc"]))
    res["pass"] = ok
    if a.json:
        print(json.dumps(res))
        return 0 if ok else 1
    print(f"vehicle: sitl_plant of {a.tree}")
    print(f"QGC-style connect ({len(res['qgc'])} steps):")
    for s in res["qgc"]:
        ans = f"{s['latency_s'] * 1e3:8.1f} ms" if s["answered"] else "  NO ANSWER"
        print(f"  {s['step']:<38} {ans}")
    m = res["mavsdk"]
    if "error" in m:
        print(f"MAVSDK: failed: {m['error']}")
    else:
        print(f"MAVSDK: vehicle found {m['found_s']:.2f} s after launch; get_all_params "
              f"{m['params_s'] * 1e3:.1f} ms ({m['count']} params); whole client "
              f"{m['wall_s']:.2f} s; MAVAUG_D2 read back {m['d2_read_back']}")
    print(f"MAVProxy, default modules (FTP on), {len(mp)} runs:")
    for k, r in enumerate(mp):
        later = (f"{r['detect_to_params_s']:.2f} s later" if r["detect_to_params_s"] is not None
                 else "not within 60 s")
        print(f"  run {k + 1}: detected {r['detected_s']:.2f} s after launch, "
              f"{r['count']} params {later}"
              f"{' (by FTP)' if r['by_ftp'] else ''}"
              f"{'; FTP timed out' if r['ftp_timed_out'] else ''}"
              f"{'; fence breach' if r['fence_breach'] else ''}")
    if d2p:
        print(f"  detect -> all params: median {statistics.median(d2p):.2f} s, max "
              f"{max(d2p):.2f} s (goal {a.goal:g} s)")
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
