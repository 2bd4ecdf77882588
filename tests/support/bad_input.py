"""The bad command lines of ``tests/integration/test_bad_input.py`` and
``benchmarks/bench_bad_input.py``: each must be refused in one line on stderr, exit status 2.

:func:`write_files` writes the bad config files (about 60 MB: a 50 MB value, a million events)
into a directory, :func:`cases` gives the command lines over them, :func:`run` runs one through
the console script (``mavaug`` or ``sitl-plant`` beside ``sys.executable``; ``python -m`` when
there is none) with a deadline.
"""

from __future__ import annotations

import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: the subprocess deadline, s: the check is that it returns (the goal, 2 s, is the benchmark's)
DEADLINE_S = 30.0


def program(name: str) -> list[str]:
    exe = Path(sys.executable).with_name(name)
    if exe.exists():
        return [str(exe)]
    module = {"mavaug": "mavaug.cli", "sitl-plant": "sitl_plant.cli"}[name]
    return [sys.executable, "-m", module]


@dataclass(frozen=True)
class Case:
    """One command line that must be refused: ``names`` must all be in its one stderr line."""

    id: str
    argv: tuple
    names: tuple


def free_port() -> int:
    from mavaug.mavlink.links.udp import free_udp_port
    return free_udp_port()


def _texts() -> dict[str, str]:
    from mavaug.config.scenario import MAX_EVENTS
    law = (ROOT / "configs" / "l1.toml").read_text()
    files = {
        "deep_tables": "[" + ".".join(["a"] * 600) + "]\nx = 1\n",
        "deep_inline": "a = " + "{b = " * 600 + "1" + "}" * 600 + "\n",
        "events_1e6": "[scenario]\nduration_s = 20.0\n" + "[[events]]\n" * 1_000_000,
        "events_over_cap": "[scenario]\nduration_s = 20.0\nevents = ["
                           + ", ".join(["{}"] * (MAX_EVENTS + 1)) + "]\n",
        "value_50mb": "[scenario]\nname = '" + "x" * (50 << 20) + "'\n",
        "value_500kb": "[scenario]\nkind = '" + "x" * 500_000 + "'\n",
        "gamma_1e300": law.replace("sigma = 0.892643685355", "sigma = 1e300"),
        "a_file": "not a directory\n",
    }
    return files


NAMES = ("deep_tables", "deep_inline", "events_1e6", "events_over_cap", "value_50mb",
         "value_500kb", "gamma_1e300", "a_file")


def write_files(d: Path) -> None:
    """Write the bad config files of :func:`cases` into directory ``d`` (about 60 MB)."""
    d.mkdir(parents=True, exist_ok=True)
    for name, text in _texts().items():
        (d / f"{name}.toml").write_text(text)


def cases(d: Path) -> list[Case]:
    """Every refused command line, its files in directory ``d`` (see :func:`write_files`)."""
    f = {name: d / f"{name}.toml" for name in NAMES}
    sink = f"udpout:127.0.0.1:{free_port()}"   # nothing listens: nothing may be sent anyway
    bound = "udp:127.0.0.1:0"
    missing = "/nonexistent/dir"
    notdir = f"{f['a_file']}/sub"               # below a regular file: ENOTDIR, even as root
    M, S = "mavaug", "sitl-plant"
    c = [
        # config files
        Case("config-deep-tables", (M, "simulate", f["deep_tables"]), ("deep_tables", "a.a.a")),
        Case("config-deep-inline", (M, "simulate", f["deep_inline"]), ("deep_inline", "'a'")),
        Case("config-deep-sitl", (S, "--scenario", f["deep_tables"]), ("deep_tables", "nested")),
        Case("config-events-1e6", (M, "simulate", f["events_1e6"]), ("events_1e6", "bytes")),
        Case("config-events-cap", (M, "simulate", f["events_over_cap"]),
             ("events_over_cap", "events", "10000")),
        Case("config-value-50mb", (M, "simulate", f["value_50mb"]), ("value_50mb", "bytes")),
        Case("config-value-500kb", (M, "simulate", f["value_500kb"]),
             ("value_500kb", "kind", "(500000 characters)")),
        Case("config-gamma", (M, "connect", bound, "--law-file", f["gamma_1e300"]),
             ("gamma_1e300", "law.adaptation_x_tick.sigma", "1e+300")),
        # float options: NaN, inf, out of range
        Case("connect-heartbeat-timeout-nan", (M, "connect", bound, "--heartbeat-timeout", "nan"),
             ("--heartbeat-timeout", "nan")),
        Case("connect-duration-nan", (M, "connect", bound, "--duration", "nan"),
             ("--duration", "nan")),
        Case("connect-status-period-inf", (M, "connect", bound, "--status-period", "inf"),
             ("--status-period", "inf")),
        Case("inject-timeout-nan", (M, "inject", "load", "--arm", "1", "--mass", "1", "--timeout",
                                    "nan", sink), ("--timeout", "nan")),
        Case("inject-d-nan", (M, "inject", "thrust-loss", "--motor", "2", "--d", "nan", sink),
             ("--d", "nan", "[-100, 100]")),
        Case("inject-d-out-of-range", (M, "inject", "thrust-loss", "--motor", "2", "--d", "150",
                                       sink), ("--d", "150", "[-100, 100]")),
        Case("inject-for-inf", (M, "inject", "thrust-loss", "--motor", "2", "--d", "-12", "--for",
                                "inf", sink), ("--for", "inf")),
        Case("inject-mass-minus-inf", (M, "inject", "load", "--arm", "3", "--mass", "-inf", sink),
             ("--mass", "-inf", "[0, 10]")),
        Case("inject-motor-out-of-range", (M, "inject", "thrust-loss", "--motor", "5", "--d", "1",
                                           sink), ("--motor", "5")),
        Case("engage-timeout-nan", (M, "engage", "--timeout", "nan", sink), ("--timeout", "nan")),
        Case("sitl-duration-nan", (S, "--duration", "nan"), ("--duration", "nan")),
        Case("sitl-wait-companion-inf", (S, "--wait-companion", "inf"),
             ("--wait-companion", "inf")),
        Case("sitl-ua-timeout-nan", (S, "--ua-timeout", "nan"), ("--ua-timeout", "nan")),
        Case("sitl-lockstep-timeout-minus-1", (S, "--lockstep-timeout", "-1"),
             ("--lockstep-timeout", "-1")),
        # output paths
        Case("simulate-plot-missing-dir", (M, "simulate", "paper-load", "--plot",
                                           f"{missing}/f.png"), ("--plot", missing)),
        Case("simulate-log-missing-dir", (M, "simulate", "paper-load", "--log",
                                          "/nonexistent/x.csv"), ("--log", "/nonexistent")),
        Case("simulate-plot-directory", (M, "simulate", "paper-load", "--plot", str(d)),
             ("--plot", "directory")),
        Case("simulate-plot-format", (M, "simulate", "paper-load", "--plot", f"{d}/f.xyz"),
             ("--plot", ".xyz")),
        Case("demo-plot-missing-dir", (M, "demo", "--plot", f"{missing}/f.png"),
             ("--plot", missing)),
        Case("reproduce-plots-below-a-file", (M, "reproduce", "--plots", notdir),
             ("--plots", "a_file")),
        Case("reproduce-plots-a-file", (M, "reproduce", "--plots", f["a_file"]),
             ("--plots", "a_file")),
        Case("connect-csv-missing-dir", (M, "connect", bound, "--csv", "/nonexistent/x.csv"),
             ("--csv", "/nonexistent")),
        Case("connect-log-missing-dir", (M, "connect", bound, "--log", "/nonexistent/x.tlog"),
             ("--log", "/nonexistent")),
        Case("sitl-csv-missing-dir", (S, "--out", bound, "--csv", "/nonexistent/x.csv"),
             ("--csv", "/nonexistent")),
        Case("sitl-log-below-a-file", (S, "--out", bound, "--log", f"{notdir}/x.tlog"),
             ("--log", "a_file")),
        Case("sitl-stats-json-missing-dir", (S, "--out", bound, "--stats-json",
                                             "/nonexistent/x.json"), ("--stats-json",)),
    ]
    return c


def run(case: Case, timeout_s: float = DEADLINE_S) -> tuple[subprocess.CompletedProcess, float]:
    """Run ``case``; (the completed process, its wall time in s)."""
    argv = program(case.argv[0]) + [str(a) for a in case.argv[1:]]
    t0 = time.monotonic()
    r = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s, cwd=ROOT,
                       stdin=subprocess.DEVNULL)
    return r, time.monotonic() - t0
