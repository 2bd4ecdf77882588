"""The test tiers: every test is marked ``unit``, ``integration`` or ``system``, exactly one.

- ``unit``: one module or function in one process, no sockets (a clean interpreter may be
  started to check what an import loads, or the one line a bad config prints);
- ``integration``: several modules together, real sockets on 127.0.0.1 or a helper process;
- ``system``: the shipped programs (``mavaug``, ``sitl-plant``) as real processes over loopback.

Each test module says its tier with ``pytestmark = pytest.mark.<tier>``, the tier of its
directory. The markers are registered in pyproject.toml and run with ``--strict-markers``;
collection fails here if a test has no tier, more than one, or one that is not its directory's.
"""

from __future__ import annotations

from pathlib import Path

import pytest

TIERS = ("unit", "integration", "system", "family", "external")
# family and external: opt-in (tests/family/conftest.py, tests/external/conftest.py)
#: a marker beside the tier: a longer real-time run that a faster test already covers, opt-in
#: (``pytest -m soak``) to keep the suite within its time (docs/TESTING.md)
SOAK = "soak"


def pytest_collection_modifyitems(config, items):
    if SOAK not in (config.getoption("markexpr", "") or ""):
        drop = [it for it in items if it.get_closest_marker(SOAK) is not None]
        if drop:
            config.hook.pytest_deselected(items=drop)
            items[:] = [it for it in items if it.get_closest_marker(SOAK) is None]
    bad = []
    for item in items:
        tiers = sorted({m.name for m in item.iter_markers() if m.name in TIERS})
        home = Path(str(item.fspath)).parent.name
        if tiers != [home]:
            bad.append(f"{item.nodeid}: tiers {tiers or 'none'}, directory {home!r}")
    if bad:
        raise pytest.UsageError("tests without exactly their directory's tier marker "
                                "(unit, integration, system, family or external):\n  "
                                + "\n  ".join(bad))
