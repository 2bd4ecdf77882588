"""Bad input is refused at once: each bad command line's message, exit status and time.

    python benchmarks/bench_bad_input.py [--keep DIR] [--goal 2.0] [--json]

Runs every command line of ``tests/support/bad_input.py`` (shared with
``tests/integration/test_bad_input.py``) through the console scripts: config files at their
limits (600 levels of tables, a million events, a 50 MB value, Gamma = 1e300), float options that
are NaN, inf or out of range, output paths that could not be written. For each it prints the
wall time, the exit status, the number of stderr lines and the line itself (cut to 160
characters). The wall time includes starting the interpreter and importing the program (about
0.2 to 0.5 s here).

Pass: every case exits 2 with one stderr line and no traceback, each within ``--goal`` seconds.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from support.bad_input import cases, run, write_files  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", type=Path, help="write the bad files here and keep them")
    ap.add_argument("--goal", type=float, default=2.0, help="seconds each case may take")
    ap.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="mavaug-bad-input-") as tmp:
        d = a.keep or Path(tmp)
        write_files(d)
        rows = []
        for case in cases(d):
            r, wall_s = run(case)
            lines = r.stderr.strip().splitlines()
            ok = (r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr
                  and all(n in lines[0] for n in case.names) and wall_s <= a.goal)
            rows.append({"case": case.id, "exit": r.returncode, "wall_s": round(wall_s, 3),
                         "stderr_lines": len(lines), "message": lines[0] if lines else "",
                         "ok": ok})
            if not a.json:
                msg = rows[-1]["message"]
                msg = msg if len(msg) <= 160 else msg[:157] + "..."
                print(f"{'ok  ' if ok else 'FAIL'} {wall_s:5.2f} s  exit {r.returncode}  "
                      f"{case.id}\n      {msg}", flush=True)
    worst = max(rows, key=lambda x: x["wall_s"])
    passed = all(x["ok"] for x in rows)
    if a.json:
        print(json.dumps({"goal_s": a.goal, "passed": passed, "cases": rows}, indent=2))
    else:
        print(f"\n{sum(x['ok'] for x in rows)}/{len(rows)} cases pass; slowest "
              f"{worst['wall_s']:.2f} s ({worst['case']}), goal {a.goal:g} s: "
              f"{'PASS' if passed else 'FAIL'}")
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
