"""``mavaug init vehicle|scenario|law PATH``: each template is the bundled config with a header,
loads through its schema, and an existing PATH is refused in one line (exit 2), untouched."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from mavaug.cli import main
from mavaug.config import config_dir, load_law, load_scenario, load_vehicle

pytestmark = pytest.mark.unit


@pytest.mark.parametrize("kind, extra, source, load", [
    ("vehicle", (), "vehicle.toml", load_vehicle),
    ("scenario", (), "paper-load.toml", load_scenario),
    ("law", (), "l1.toml", load_law),
    ("law", ("--law", "mrac"), "mrac.toml", load_law)])
def test_init_writes_a_commented_template_that_loads(tmp_path, kind, extra, source, load):
    path = tmp_path / f"mine-{kind}.toml"
    r = CliRunner().invoke(main, ["init", kind, *extra, str(path)])
    assert r.exit_code == 0, r.output
    assert r.stdout == f"wrote {kind} template: {path} (from configs/{source})\n"
    text = path.read_text()
    assert text.startswith(f"# A {kind} file written by `mavaug init {kind}`")
    assert text.endswith((config_dir() / source).read_text())
    load(str(path))


def test_init_never_overwrites(tmp_path):
    path = tmp_path / "vehicle.toml"
    path.write_text("# mine\n")
    r = CliRunner().invoke(main, ["init", "vehicle", str(path)])
    assert r.exit_code == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "exists; mavaug init does not overwrite a file" in err[0]
    assert path.read_text() == "# mine\n"
    r = CliRunner().invoke(main, ["init", "aircraft", str(tmp_path / "x.toml")])
    assert r.exit_code == 2 and "aircraft" in r.stderr
