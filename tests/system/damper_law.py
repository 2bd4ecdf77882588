"""The toy damper law (tests/support/damper.py), registered on import.

Not a test module: a companion process imports it before it runs ``mavaug connect``, the way a
program that brings its own law would (one ``register`` call; docs/LAWS.md).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for support

from support.damper import DamperLaw  # noqa: E402

from mavaug.laws import register  # noqa: E402

register("damper", DamperLaw.from_config)
