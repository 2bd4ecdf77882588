"""The environment of a child process that runs this tree's programs (tests and benchmarks)."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def child_env(tree: Path | str = ROOT, **extra: str) -> dict:
    """``os.environ`` with ``tree`` first on PYTHONPATH (so a child imports that tree, not the
    installed one), PYTHONUNBUFFERED=1 (its lines arrive as written), and ``extra``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH")
                                     else "")
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra)
    return env
