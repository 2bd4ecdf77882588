"""mavaug/laws is pure math: no socket, no clock, no logging, no pymavlink (docs/DESIGN.md §2).

The check parses every module with ast (so an import inside a function, a try block or an
``if TYPE_CHECKING`` is seen too), follows imports of other mavaug modules transitively, and
also catches ``__import__("x")`` / ``importlib.import_module("x")`` with a literal name.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

PKG_ROOT = Path(__file__).resolve().parents[2]
LAWS = PKG_ROOT / "mavaug" / "laws"
FORBIDDEN = {"socket", "time", "logging", "pymavlink"}


def _module_name(path: Path, root: Path) -> str:
    rel = path.relative_to(root).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve_relative(module: str | None, level: int, current: str, is_pkg: bool) -> str:
    if level == 0:
        return module or ""
    base = current.split(".")
    if not is_pkg:
        base = base[:-1]
    base = base[:len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def imported_modules(path: Path, root: Path = PKG_ROOT) -> set[str]:
    """Every module name ``path`` imports (absolute, dotted), including ``from x import y``
    as both ``x`` and ``x.y``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    current = _module_name(path, root)
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            mod = _resolve_relative(node.module, node.level, current, is_pkg)
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names if a.name != "*")
        elif isinstance(node, ast.Call):
            fn = node.func
            name = fn.id if isinstance(fn, ast.Name) else (
                fn.attr if isinstance(fn, ast.Attribute) else "")
            if name in ("__import__", "import_module") and node.args and isinstance(
                    node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
                out.add(node.args[0].value)
    return {m for m in out if m}


def _path_of(module: str) -> Path | None:
    p = PKG_ROOT.joinpath(*module.split("."))
    if p.with_suffix(".py").is_file():
        return p.with_suffix(".py")
    if (p / "__init__.py").is_file():
        return p / "__init__.py"
    return None


def _forbidden(names: set[str]) -> set[str]:
    return {n for n in names if n.split(".")[0] in FORBIDDEN}


def law_modules():
    return sorted(LAWS.glob("*.py"))


def test_there_are_law_modules():
    names = {p.stem for p in law_modules()}
    assert {"__init__", "l1", "projection", "actuator", "types", "off"} <= names


@pytest.mark.parametrize("path", law_modules(), ids=lambda p: p.name)
def test_law_module_imports_no_io_clock_or_logging(path):
    bad = _forbidden(imported_modules(path))
    assert not bad, f"{path.relative_to(PKG_ROOT)} imports {sorted(bad)}"


def test_laws_import_nothing_forbidden_transitively_within_mavaug():
    seen: set[Path] = set()
    todo = list(law_modules())
    chain: dict[Path, str] = {p: str(p.relative_to(PKG_ROOT)) for p in todo}
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        mods = imported_modules(path)
        bad = _forbidden(mods)
        assert not bad, f"{chain[path]} imports {sorted(bad)}"
        for m in mods:
            if m.split(".")[0] == "mavaug":
                # the package __init__ files on the way are imported too
                parts = m.split(".")
                for i in range(1, len(parts) + 1):
                    q = _path_of(".".join(parts[:i]))
                    if q is not None and q not in seen:
                        chain.setdefault(q, f"{chain[path]} -> {'.'.join(parts[:i])}")
                        todo.append(q)


def test_checker_catches_every_import_form(tmp_path):
    """The checker itself: each form below must be reported."""
    src = tmp_path / "mavaug" / "laws"
    src.mkdir(parents=True)
    forms = {
        "a.py": "import socket\n",
        "b.py": "import os, time as clock\n",
        "c.py": "from logging import getLogger\n",
        "d.py": "from pymavlink import mavutil\n",
        "e.py": "def f():\n    import logging.handlers\n",
        "f.py": ("try:\n    from pymavlink.dialects.v20 import common\n"
                 "except ImportError:\n    pass\n"),
        "g.py": "x = __import__('socket')\n",
        "h.py": "import importlib\nm = importlib.import_module('time')\n",
        "i.py": "from time import monotonic as now\n",
    }
    for name, text in forms.items():
        p = src / name
        p.write_text(text)
        assert _forbidden(imported_modules(p, tmp_path)), name
    ok = src / "ok.py"
    ok.write_text("import math\nfrom dataclasses import dataclass\nfrom . import types\n"
                  "import timeit_not_time\n")
    found = imported_modules(ok, tmp_path)
    assert "mavaug.laws.types" in found
    assert not _forbidden(found)


def test_importing_the_laws_loads_no_socket_or_pymavlink():
    code = ("import sys; import mavaug.laws, mavaug.laws.l1, mavaug.laws.projection; "
            "print(','.join(sorted(m for m in ('socket', 'pymavlink') if m in sys.modules)))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=PKG_ROOT, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == ""
