"""Fly the PyFlyt bridge against ``mavaug connect`` for each law and fault; print the table.

Each run is two real processes over UDP on 127.0.0.1 in lockstep: ``mavaug connect
udp:127.0.0.1:PORT --law LAW --config examples/pyflyt_bridge/cf2x.toml`` and
``SIM_PYTHON examples/pyflyt_bridge/bridge.py --companion 127.0.0.1:PORT --fault FAULT``. The
bridge prints its figures over the window after the fault (bridge.py, ``window_metrics``); the
companion is stopped with SIGTERM once the bridge is done (it ramps out and exits 0).

Run from the repository root (mavaug importable by this interpreter, PyFlyt by SIM_PYTHON)::

    .venv/bin/python examples/pyflyt_bridge/compare.py --sim-python /path/to/venv/bin/python
"""

from __future__ import annotations

import argparse
import json
import signal
import socket
import subprocess
import sys
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
BRIDGE = HERE / "bridge.py"
VEHICLE = HERE / "cf2x.toml"
LAWS = ("off", "l1", "mrac")
FAULTS = ("none", "load", "thrust-loss")
#: white gyro noise the comparison flies with, rad/s (1 sigma per axis; a MEMS gyro sampled at
#: 240 Hz). PyFlyt's own motor noise is common to the four motors, so without this its attitude
#: is noise-free, a law has nothing to chatter on, and the no-fault chatter check shows nothing.
GYRO_NOISE_RAD_S = 0.005


@dataclass(frozen=True)
class Row:
    """One run: the law, the fault and the bridge's figures (bridge.py, WindowMetrics)."""

    law: str
    fault: str
    avg_err_deg: float
    peak_err_deg: float
    motor_step_rms_pct: float
    diff_step_rms_pct: float
    ua_applied_ticks: int
    ticks: int
    lockstep_misses: int


class RunFailed(RuntimeError):
    """A process of one run failed; the message holds what it printed."""


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_one(law: str, fault: str, sim_python: str, mavaug_cmd: list, mavaug_args: list,
            bridge_args: list, timeout_s: float = 120.0) -> Row:
    """Fly one run; returns its :class:`Row` (raises :class:`RunFailed`)."""
    port = free_udp_port()
    with tempfile.TemporaryDirectory() as tmp:
        comp_log = Path(tmp) / "mavaug.log"
        with open(comp_log, "w") as log:
            comp = subprocess.Popen([*mavaug_cmd, "connect", f"udp:127.0.0.1:{port}", "--law", law,
                                     "--config", str(VEHICLE), "--heartbeat-timeout", "60",
                                     *mavaug_args], stdout=log, stderr=subprocess.STDOUT)
            try:
                br = subprocess.run([sim_python, str(BRIDGE), "--companion", f"127.0.0.1:{port}",
                                     "--fault", fault, *bridge_args], capture_output=True,
                                    text=True, timeout=timeout_s)
            finally:
                if comp.poll() is None:
                    comp.send_signal(signal.SIGTERM)
                try:
                    comp_rc = comp.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    comp.kill()
                    comp_rc = comp.wait()
        comp_out = comp_log.read_text()
    lines = [ln for ln in br.stdout.splitlines() if ln.startswith("bridge: {")]
    if br.returncode != 0 or not lines:
        raise RunFailed(f"bridge ({law}, {fault}) exit {br.returncode}:\n{br.stdout[-2000:]}\n"
                        f"{br.stderr[-3000:]}\nmavaug:\n{comp_out[-2000:]}")
    if comp_rc != 0:
        raise RunFailed(f"mavaug connect ({law}, {fault}) exit {comp_rc}:\n{comp_out[-3000:]}")
    d = json.loads(lines[-1][len("bridge: "):])
    if not d["companion"]:
        raise RunFailed(f"bridge ({law}, {fault}) never heard the companion:\n{comp_out[-2000:]}")
    return Row(law, fault, d["avg_err_deg"], d["peak_err_deg"], d["motor_step_rms_pct"],
               d["diff_step_rms_pct"], d["ua_applied_ticks"], d["ticks"], d["lockstep_misses"])


def table(rows) -> str:
    """The rows as a Markdown table, with each law's average error against off's."""
    off = {r.fault: r for r in rows if r.law == "off"}
    out = ["| fault | law | avg err (deg) | vs off | peak err (deg) | motor step RMS (%) | "
           "differential step RMS (%) | lockstep misses |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        base = off.get(r.fault)
        rel = (f"{r.avg_err_deg / base.avg_err_deg:.3f}x" if base is not None
               and base.avg_err_deg > 0 else "-")
        out.append(f"| {r.fault} | {r.law} | {r.avg_err_deg:.3f} | {rel} | {r.peak_err_deg:.3f} | "
                   f"{r.motor_step_rms_pct:.3f} | {r.diff_step_rms_pct:.3f} | "
                   f"{r.lockstep_misses} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sim-python", default=sys.executable,
                    help="an interpreter that imports PyFlyt and pymavlink (default: this one)")
    ap.add_argument("--mavaug", default=None,
                    help="the mavaug command (default: this interpreter's -m mavaug.cli)")
    ap.add_argument("--laws", default=",".join(LAWS))
    ap.add_argument("--faults", default=",".join(FAULTS))
    ap.add_argument("--law-dir", default=None,
                    help="take the law files from DIR/l1.toml and DIR/mrac.toml (off: DIR/l1.toml "
                    "switched off) instead of mavaug's configs/")
    ap.add_argument("--gyro-noise", type=float, default=GYRO_NOISE_RAD_S,
                    help="bridge.py --gyro-noise, rad/s (default %(default)s)")
    ap.add_argument("--mavaug-arg", action="append", default=[],
                    help="one more argument for mavaug connect (repeatable), e.g. --law-file=F")
    ap.add_argument("--bridge-arg", action="append", default=[],
                    help="one more argument for bridge.py (repeatable), e.g. --motor=2")
    ap.add_argument("--json", action="store_true", help="one JSON list of the rows")
    a = ap.parse_args(argv)
    mavaug_cmd = a.mavaug.split() if a.mavaug else [sys.executable, "-m", "mavaug.cli"]
    rows = []
    for fault in a.faults.split(","):
        for law in a.laws.split(","):
            law_args = ([f"--law-file={Path(a.law_dir) / ('mrac' if law == 'mrac' else 'l1')}"
                         ".toml"] if a.law_dir else [])
            try:
                rows.append(run_one(law, fault, a.sim_python, mavaug_cmd,
                                    ["--quiet", *law_args, *a.mavaug_arg],
                                    [f"--gyro-noise={a.gyro_noise}", *a.bridge_arg]))
            except RunFailed as e:
                print(f"compare: {e}", file=sys.stderr)
                return 1
            if not a.json:
                print(f"compare: {law} {fault}: {rows[-1].avg_err_deg:.3f} deg", file=sys.stderr)
    print(json.dumps([asdict(r) for r in rows]) if a.json else table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
