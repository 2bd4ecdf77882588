"""Packaging: the wheel and the sdist carry every file of configs/, and an installed wheel runs.

The wheel is built from the repository root as a user would (``pip wheel --no-deps``, without
build isolation so no network is needed), the sdist through setuptools' PEP 517 backend. Then the
wheel goes into a fresh venv, and ``mavaug simulate`` and ``sitl-plant --version`` run from a
folder outside the checkout: the bundled scenarios must come from the installed package
(``mavaug.configs`` via importlib.resources), not from the source tree.

The fresh venv sees this environment's packages (numpy, scipy, pymavlink ...) through a .pth file
written after the install; .pth files in that directory are not processed, so this environment's
editable hook for mavaug cannot shadow the wheel (checked: ``mavaug.__file__`` is in the venv).
"""

from __future__ import annotations

import json
import math
import os
import site
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"


def _files(top: Path, pattern: str = "*") -> list[str]:
    """Files under ``top`` (posix, relative), without byte-code caches."""
    return sorted(p.relative_to(top).as_posix() for p in top.rglob(pattern)
                  if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc")


def _run(argv, cwd, timeout=300.0, env=None):
    r = subprocess.run([str(a) for a in argv], cwd=cwd, env=env, capture_output=True, text=True,
                       timeout=timeout)
    assert r.returncode == 0, (f"{argv} exited with {r.returncode}\n--- stdout\n{r.stdout}\n"
                               f"--- stderr\n{r.stderr}")
    return r


def _pip_env():
    return dict(os.environ, PIP_DISABLE_PIP_VERSION_CHECK="1", PIP_NO_INDEX="1",
                PIP_NO_INPUT="1")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
          "-w", out, "."], cwd=ROOT, env=_pip_env())
    found = sorted(out.glob("mavaug-*.whl"))
    assert len(found) == 1, found
    return found[0]


@pytest.fixture(scope="module")
def sdist(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sdist")
    _run([sys.executable, "-c",
          "import sys; from setuptools import build_meta; build_meta.build_sdist(sys.argv[1])",
          out], cwd=ROOT)
    found = sorted(out.glob("mavaug-*.tar.gz"))
    assert len(found) == 1, found
    return found[0]


def test_wheel_and_sdist_carry_every_config_file(wheel, sdist):
    configs = _files(CONFIGS)
    assert "paper-load.toml" in configs and "vehicle.toml" in configs
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = [f for f in configs if f"mavaug/configs/{f}" not in names]
    assert not missing, f"{wheel.name} lacks configs/ files: {missing}"
    # the package list in pyproject.toml is explicit: every module must still be in the wheel
    for pkg in ("mavaug", "sitl_plant"):
        lost = [f for f in _files(ROOT / pkg, "*.py") if f"{pkg}/{f}" not in names]
        assert not lost, f"{wheel.name} lacks {pkg}/ modules: {lost}"

    with tarfile.open(sdist) as tar:
        members = set(tar.getnames())
    top = sdist.name.removesuffix(".tar.gz")
    missing = [f for f in configs if f"{top}/configs/{f}" not in members]
    assert not missing, f"{sdist.name} lacks configs/ files: {missing}"
    wanted = ["README.md", "pyproject.toml", *(f"docs/{f}" for f in _files(ROOT / "docs"))]
    assert not [f for f in wanted if f"{top}/{f}" not in members]


def _numbers(obj):
    if isinstance(obj, dict):
        for v in obj.values():
            yield from _numbers(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _numbers(v)
    else:
        yield obj


def test_installed_wheel_runs_outside_the_checkout(wheel, tmp_path):
    version = wheel.name.split("-")[1]
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", venv],
         cwd=tmp_path, timeout=120)
    bindir = venv / ("Scripts" if os.name == "nt" else "bin")
    vpy = bindir / ("python.exe" if os.name == "nt" else "python")
    _run([sys.executable, "-m", "pip", "--python", vpy, "install", "--no-deps", "-q", wheel],
         cwd=tmp_path, env=_pip_env())
    purelib = _run([vpy, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                   cwd=tmp_path).stdout.strip()
    # after the install, so pip never saw this environment's (editable) mavaug
    (Path(purelib) / "_parent_env.pth").write_text(
        "".join(f"{p}\n" for p in site.getsitepackages() if Path(p).is_dir()))

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "VIRTUAL_ENV")}
    env.update(PYTHONNOUSERSITE="1", PATH=str(bindir) + os.pathsep + env.get("PATH", ""))

    probe = _run([vpy, "-c", (
        "import json, importlib.metadata as md, importlib.resources as r\n"
        "import mavaug, sitl_plant, mavaug.config as c\n"
        "print(json.dumps({'mavaug': mavaug.__file__, 'sitl_plant': sitl_plant.__file__,\n"
        "  'configs': str(r.files('mavaug.configs')), 'config_dir': str(c.CONFIG_DIR),\n"
        "  'version': md.version('mavaug')}))")], cwd=elsewhere, env=env).stdout
    where = json.loads(probe)
    for key in ("mavaug", "sitl_plant", "configs", "config_dir"):
        assert Path(where[key]).resolve().is_relative_to(venv.resolve()), where
    assert where["version"] == version

    r = _run([bindir / "mavaug", "simulate", "paper-load", "--law", "l1", "--json"],
             cwd=elsewhere, env=env, timeout=180)
    out = json.loads(r.stdout)
    assert out["scenario"] == "paper-load" and out["law"] == "l1"
    nums = [v for v in _numbers({k: out[k] for k in ("adaptive", "nominal", "table")})
            if not isinstance(v, str)]
    assert nums and all(isinstance(v, (int, float)) and math.isfinite(v) for v in nums), out
    assert 0 < out["adaptive"]["max_error_deg"] < out["nominal"]["max_error_deg"]

    # a user's relative TOML path, whose vehicle and laws come from the bundled configs
    bundled = Path(where["config_dir"])
    (elsewhere / "mine.toml").write_text((bundled / "paper-load.toml").read_text())
    r = _run([bindir / "mavaug", "simulate", "mine.toml", "--law", "off", "--json"],
             cwd=elsewhere, env=env, timeout=180)
    assert json.loads(r.stdout)["scenario"] == "paper-load"

    for script, prog in (("sitl-plant", "sitl-plant"), ("mavaug", "mavaug")):
        r = _run([bindir / script, "--version"], cwd=elsewhere, env=env, timeout=60)
        assert r.stdout.strip() == f"{prog}, version {version}"
