"""`mavaug demo`: paper-load over MAVLink in lockstep against a SITL subprocess.

:func:`run_over_mavlink` is one episode: bind a companion link on a free port, start
``python -m sitl_plant.cli --lockstep --wait-companion ...`` aimed at it, run the
:class:`~mavaug.companion.Companion` in this process until the SITL exits, and rebuild a
:class:`mavaug.engine.RunResult` from the SITL's per-tick CSV (true attitude, reference, torques:
the signals the in-process engine records) and the companion's per-tick estimates.

:func:`run_demo` flies the adaptation off and then L1 (or MRAC) that way, computes the paper's
table with :mod:`mavaug.study` / :mod:`mavaug.metrics`, puts the in-process numbers beside it
(the equivalence the design asks for) and optionally writes the figure.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mavaug import engine, pipe, study
from mavaug.companion import Companion
from mavaug.config import Scenario, law_for, load_scenario
from mavaug.laws import DEFAULT_LAW, OFF_LAW
from mavaug.mavlink.links.udp import UdpLink
from sitl_plant.session import TICK_COLUMNS


class DemoError(RuntimeError):
    """The SITL subprocess failed or the MAVLink run did not complete."""


@dataclass
class MavlinkRun:
    """One episode over MAVLink: the rebuilt run, and the counters of both ends."""

    result: engine.RunResult
    plant_stats: dict
    companion_stats: dict
    wall_s: float
    #: the SITL's per-tick rows (its --csv, columns sitl_plant.session.TICK_COLUMNS)
    rows: np.ndarray | None = None


#: the SITL's bounded wait for each tick's u_a in the demo's lockstep runs, wall s
LOCKSTEP_TIMEOUT_S = 10.0


def sitl_command(scenario: str, port: int, csv_path=None, stats_path=None, lockstep=True,
                 duration_s=None, extra=()) -> list:
    """The command line of a SITL subprocess sending to 127.0.0.1:``port``.

    In lockstep the SITL waits up to ``LOCKSTEP_TIMEOUT_S`` of wall time for each tick's u_a: the
    demo compares the MAVLink loop with the in-process one, so a companion descheduled for a
    moment on a loaded machine must cost time, not a tick flown without it.

    Parameters
    ----------
    scenario : str
        The scenario's name or path.
    port : int
        The companion's UDP port on 127.0.0.1.
    csv_path, stats_path : str or Path, optional
        Where the SITL writes its tick CSV and its counters (JSON).
    lockstep : bool
        Lockstep, else real time.
    duration_s : float, optional
        The run's length, s (default the scenario's).
    extra : sequence of str
        More arguments.

    Returns
    -------
    list of str
        The argv.
    """
    cmd = [sys.executable, "-m", "sitl_plant.cli", "--scenario", scenario,
           "--lockstep" if lockstep else "--realtime", "--out", f"udpout:127.0.0.1:{port}",
           "--wait-companion", "30", "--quiet"]
    if lockstep:
        cmd += ["--lockstep-timeout", str(LOCKSTEP_TIMEOUT_S)]
    if csv_path:
        cmd += ["--csv", str(csv_path)]
    if stats_path:
        cmd += ["--stats-json", str(stats_path)]
    if duration_s is not None:
        cmd += ["--duration", str(duration_s)]
    return cmd + list(extra)


def sitl_env(environ=None) -> dict:
    """The environment of a SITL subprocess: this one, plus a checkout's root if need be.

    Installed (wheel or editable), ``python -m sitl_plant.cli`` finds the package by itself.
    Only when this process runs from a source tree that is not installed (its root, which holds
    ``mavaug/``, also holds ``sitl_plant/`` and is not a site directory) is that root put first
    on PYTHONPATH, so the subprocess runs the same code from any working directory.

    Parameters
    ----------
    environ : mapping, optional
        The environment to start from (default ``os.environ``).

    Returns
    -------
    dict
        The environment.
    """
    import site
    import sysconfig
    env = dict(os.environ if environ is None else environ)
    root = Path(__file__).resolve().parent.parent
    site_dirs = {Path(p).resolve() for p in (*site.getsitepackages(), site.getusersitepackages(),
                                            sysconfig.get_path("purelib"),
                                            sysconfig.get_path("platlib")) if p}
    if (root / "sitl_plant" / "__init__.py").is_file() and root not in site_dirs:
        old = env.get("PYTHONPATH")
        env["PYTHONPATH"] = str(root) + (os.pathsep + old if old else "")
    return env


def run_over_mavlink(scenario: Scenario, law: str, workdir, timeout_s: float = 120.0,
                     scenario_arg: str | None = None) -> MavlinkRun:
    """Fly ``scenario`` with ``law`` (a registered law name) over MAVLink UDP in lockstep.

    Parameters
    ----------
    scenario : Scenario
        The loaded scenario.
    law : str
        A registered law name.
    workdir : str or Path
        Where the SITL's CSV and counters go.
    timeout_s : float
        The flight's wall-clock budget, s.
    scenario_arg : str, optional
        The scenario as the SITL is given it (default its path).

    Returns
    -------
    MavlinkRun
        The rebuilt run, both ends' counters, the wall time (s) and the SITL's rows.

    Raises
    ------
    DemoError
        The SITL did not finish or exited with an error.
    """
    import json
    workdir = Path(workdir)
    csv_path = workdir / f"sitl_{law}.csv"
    stats_path = workdir / f"sitl_{law}.json"
    lf = law_for(law, scenario)
    link = UdpLink("udp:127.0.0.1:0")  # bound before the SITL starts: nothing is lost
    port = link.local_address[1]
    t0 = time.monotonic()
    proc = subprocess.Popen(sitl_command(scenario_arg or str(scenario.path), port, csv_path,
                                         stats_path),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=sitl_env())
    comp = Companion(link, lf, scenario.nominal, engaged=True, record=True, quiet=True,
                     out=lambda s: None)
    try:
        comp.connect(timeout_s=30.0)
        deadline = time.monotonic() + timeout_s
        comp.run(until=lambda: proc.poll() is not None or time.monotonic() > deadline)
    except Exception:
        proc.kill()
        raise
    finally:
        comp.close()
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise DemoError("the SITL did not finish") from None
    if proc.returncode != 0:
        raise DemoError(f"the SITL exited with {proc.returncode}: {err.decode(errors='replace')}")
    wall = time.monotonic() - t0
    plant_stats = json.loads(stats_path.read_text())
    rows = read_rows(csv_path)
    res = pipe.result_from_rows(scenario, law, rows, comp.recorder)
    return MavlinkRun(res, plant_stats, comp.stats.as_dict(), wall, rows)


def rebuild_result(scenario: Scenario, law: str, csv_path, recorder) -> engine.RunResult:
    """An :class:`engine.RunResult` from the SITL's tick CSV and the companion's records.

    Parameters
    ----------
    scenario : Scenario
        The scenario flown.
    law : str
        The law flown.
    csv_path : str or Path
        The SITL's tick CSV.
    recorder : Recorder
        The companion's records (its estimates).

    Returns
    -------
    engine.RunResult
        The run, one row per tick.
    """
    return pipe.result_from_rows(scenario, law, read_rows(csv_path), recorder)


def read_rows(csv_path) -> np.ndarray:
    """The SITL's per-tick CSV as rows (columns ``sitl_plant.session.TICK_COLUMNS``).

    Parameters
    ----------
    csv_path : str or Path
        The CSV.

    Returns
    -------
    numpy.ndarray, shape (n, len(TICK_COLUMNS))
        The rows.

    Raises
    ------
    DemoError
        No ticks in it.
    """
    pl = np.genfromtxt(csv_path, delimiter=",", names=True)
    if pl.size == 0:
        raise DemoError(f"{csv_path}: no ticks recorded")
    return np.column_stack([np.atleast_1d(pl[c]) for c in TICK_COLUMNS])


def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-12)


def run_demo(scenario_name: str = "paper-load", law: str = DEFAULT_LAW, plot_path=None,
             progress=None, workdir=None) -> dict:
    """Off, then ``law``, over MAVLink in lockstep; the table, the in-process check, counters.

    Parameters
    ----------
    scenario_name : str
        The scenario.
    law : str
        A registered law name.
    plot_path : str or Path, optional
        A figure of the MAVLink runs.
    progress : callable, optional
        Called with each line to print.
    workdir : str or Path, optional
        Keep the SITL's files there (default a temporary directory).

    Returns
    -------
    dict
        The table over MAVLink, the in-process rows, the largest differences (relative, and
        against the pipe per tick) and each run's counters (ticks, s, latency us).
    """
    say = progress or (lambda s: None)
    sc = load_scenario(scenario_name)
    paper = study.paper_row(law)
    with tempfile.TemporaryDirectory(prefix="mavaug-demo-") as tmp:
        wd = Path(workdir) if workdir else Path(tmp)
        runs = {}
        for kind in (OFF_LAW, law):
            say(f"demo: {sc.config.name} over MAVLink UDP in lockstep, adaptation "
                f"{'off' if kind == OFF_LAW else kind.upper()} ...")
            runs[kind] = run_over_mavlink(sc, kind, wd)
            r = runs[kind]
            say(f"demo:   {r.plant_stats['ticks']} ticks in {r.wall_s:.2f} s "
                f"({r.plant_stats['ticks_per_s']:.0f} ticks/s in the loop), lockstep misses "
                f"{r.plant_stats['lockstep_misses']}, latency p50 "
                f"{r.companion_stats['latency_p50_us']:.0f} us")
    say("demo: the same sessions through an in-memory pipe (mavaug.pipe) ...")
    pipe_diff = {}
    for kind, r in runs.items():
        rows = pipe.fly_over_pipe(sc, kind).rows
        same = rows.shape == r.rows.shape
        pipe_diff[kind] = float(np.max(np.abs(rows - r.rows))) if same else float("inf")
    say("demo: desired response and the in-process runs (mavaug.engine) ...")
    off = law_for(OFF_LAW, sc)
    desired = engine.run(sc, off, events=False)
    mav = study.Comparison(sc, desired, runs[OFF_LAW].result, runs[law].result)
    table = study.table_load(mav, paper)
    inproc = study.Comparison(sc, desired, engine.run(sc, off), engine.run(sc, law_for(law, sc)))
    table_ip = study.table_load(inproc, paper)
    diffs = {}
    for which in ("adaptive", "nominal"):
        for k, v in table[which].items():
            diffs[f"{which}.{k}"] = _rel(v, table_ip[which][k])
    diffs["sup_e_rad_s"] = _rel(table["sup_e_rad_s"], table_ip["sup_e_rad_s"])
    if plot_path:
        from mavaug import report
        report.plot_comparison(plot_path, mav.adaptive, mav.nominal, mav.desired,
                               f"{sc.config.name} over MAVLink UDP (lockstep): {law.upper()} "
                               "against adaptive disabled", sc.config.events)
    return {
        "scenario": sc.config.name, "law": law, "transport": "MAVLink 2 over UDP, lockstep",
        "table": table,
        "in_process": {"adaptive": table_ip["adaptive"], "nominal": table_ip["nominal"],
                       "sup_e_rad_s": table_ip["sup_e_rad_s"]},
        "max_rel_diff_vs_in_process": max(diffs.values()),
        "max_abs_diff_vs_pipe": pipe_diff,
        "rel_diff_vs_in_process": diffs,
        "runs": {k: {"ticks": r.plant_stats["ticks"], "wall_s": r.wall_s,
                     "loop_ticks_per_s": r.plant_stats["ticks_per_s"],
                     "lockstep_misses": r.plant_stats["lockstep_misses"],
                     "latency_p50_us": r.companion_stats["latency_p50_us"],
                     "latency_p99_us": r.companion_stats["latency_p99_us"]}
                 for k, r in runs.items()},
    }


def format_table(res: dict) -> str:
    """``mavaug demo``'s text: the table over MAVLink, the in-process rows, the differences.

    Parameters
    ----------
    res : dict
        :func:`run_demo`'s result.

    Returns
    -------
    str
        The lines (s, deg).
    """
    from mavaug import report
    law = res["law"].upper()
    t = res["table"]
    lines = [report.load_table(f"{res['scenario']} over {res['transport']}: {law} against "
                               "adaptive disabled", t, law)]
    ip = res["in_process"]
    lines.append(report.row_table("same scenario in one process (mavaug.engine)",
                                  [(f"{law} adaptive, in-process", ip["adaptive"]),
                                   ("disabled, in-process", ip["nominal"])]))
    lines.append(f"  largest relative difference MAVLink vs in-process: "
                 f"{res['max_rel_diff_vs_in_process']:.2e}")
    lines.append("  largest difference of any per-tick value, UDP vs the same sessions through "
                 "an in-memory pipe: " + ", ".join(f"{k} {v:g}"
                                                   for k, v in res["max_abs_diff_vs_pipe"].items()))
    for k, r in res["runs"].items():
        lines.append(f"  run {k:4s}: {r['ticks']} ticks, {r['wall_s']:.2f} s wall, loop "
                     f"{r['loop_ticks_per_s']:.0f} ticks/s, lockstep misses "
                     f"{r['lockstep_misses']}, "
                     f"latency p50 {r['latency_p50_us']:.0f} us p99 {r['latency_p99_us']:.0f} us")
    return "\n".join(lines)
