"""The family tier is opt-in: its tests run only when asked for, with ``-m family`` (a marker
expression that names it) or by giving tests/family/ on the command line. A plain ``pytest``, and
every tier's own command (``-m unit``, ``-m "not system"`` ...), deselects them."""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent


def _asked_for(config) -> bool:
    if "family" in (config.getoption("markexpr") or ""):
        return True
    for arg in config.args:
        path = Path(str(arg).split("::")[0]).resolve()
        if path == HERE or HERE in path.parents:
            return True
    return False


def pytest_collection_modifyitems(config, items):
    if _asked_for(config):
        return
    family = [i for i in items if i.get_closest_marker("family") is not None]
    if family:
        items[:] = [i for i in items if i.get_closest_marker("family") is None]
        config.hook.pytest_deselected(items=family)
