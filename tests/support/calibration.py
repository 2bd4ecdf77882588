"""The same-run calibration figure every benchmark prints: this machine's speed right now.

The machine's speed drifts by 2x within minutes, so a benchmark's figures compare across runs
only as ratios to something measured in the same run; this is the floor they are read against.
"""

from __future__ import annotations

import time

CALIB_N = 1_000_000


def calibration_ns(n: int = CALIB_N, clock=time.perf_counter) -> float:
    """ns per iteration of a plain-float loop (one multiply-add and a compare), by ``clock``."""
    x = 0.0
    t0 = clock()
    for _ in range(n):
        x = x * 0.5 + 1.0
        if x > 3.0:
            x = 0.0
    return (clock() - t0) / n * 1e9
