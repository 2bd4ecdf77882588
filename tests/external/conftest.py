"""The ``external`` tier is opt-in: its tests run only when the ``-m`` expression names it
(``pytest -m external``); plain ``pytest`` and ``-m "not system"`` deselect them. They bridge an
outside simulator to ``mavaug connect`` (examples/) and skip, with the reason, when it is not
installed."""

from __future__ import annotations

TIER = "external"


def pytest_collection_modifyitems(config, items):
    if TIER in (config.getoption("markexpr", "") or ""):
        return
    drop = [it for it in items if it.get_closest_marker(TIER) is not None]
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = [it for it in items if it.get_closest_marker(TIER) is None]
