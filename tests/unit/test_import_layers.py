"""The layers of docs/ARCHITECTURE.md hold: import-linter's contracts in pyproject.toml pass on
the code as it is, and fail on a copy of it with one upward import added."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[2]
LINT = ("import sys; from importlinter.cli import lint_imports; "
        "sys.exit(lint_imports(config_filename=sys.argv[1], no_cache=True))")


def _lint(tree: Path) -> subprocess.CompletedProcess:
    """import-linter on the packages under ``tree`` with the repository's contracts."""
    return subprocess.run([sys.executable, "-c", LINT, str(ROOT / "pyproject.toml")],
                          cwd=tree, env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"},
                          capture_output=True, text=True, timeout=110)


def test_the_layers_import_only_downward():
    r = _lint(ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "BROKEN" not in r.stdout and "0 broken" in r.stdout, r.stdout


@pytest.mark.parametrize("module, upward", [
    ("sitl_plant/faults.py", "import mavaug.companion"),      # vehicle -> companion
    ("mavaug/laws/off.py", "import mavaug.augmenter"),        # laws -> augmenter
    ("mavaug/mavlink/links/udp.py", "import mavaug.engine"),  # wire -> studies
])
def test_an_upward_import_breaks_the_contract(tmp_path, module, upward):
    for pkg in ("mavaug", "sitl_plant"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    target = tmp_path / module
    target.write_text(target.read_text() + f"\n{upward}  # an upward import\n")
    r = _lint(tmp_path)
    assert r.returncode != 0 and "BROKEN" in r.stdout, r.stdout + r.stderr
    assert upward.split()[-1] in r.stdout


def test_every_module_of_the_packages_sits_in_a_layer():
    """A module in no layer escapes the contract: every top-level module and subpackage of
    mavaug (and sitl_plant itself) must be named in one."""
    import tomllib
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    named = set()
    for contract in cfg["contracts"]:
        for layer in contract.get("layers", []):
            named.update(n.strip() for n in layer.replace("|", ":").split(":"))
    mods = {f"mavaug.{p.stem}" for p in (ROOT / "mavaug").iterdir()
            if (p.suffix == ".py" and p.stem != "__init__")
            or (p.is_dir() and (p / "__init__.py").exists())}
    missing = sorted((mods | {"sitl_plant"}) - named - {"mavaug.configs"})
    assert missing == [], f"in no layer of pyproject.toml: {missing}"
