"""``mavaug certify``: as a process, its JSON numbers are the library's; in process (click's
runner, the same command object), the text names each check with its verdict and bad input is
one line with exit status 2."""

from __future__ import annotations

import json
import subprocess

import pytest
from click.testing import CliRunner
from support.bad_input import DEADLINE_S, ROOT, program

from mavaug.analysis.certificate import certify
from mavaug.cli import main
from mavaug.config import law_for, load_scenario

pytestmark = pytest.mark.integration


def _run(*args):
    return subprocess.run(program("mavaug") + ["certify", *args], capture_output=True, text=True,
                          timeout=DEADLINE_S * 2, cwd=ROOT, stdin=subprocess.DEVNULL)


def test_certify_json_is_the_librarys():
    r = _run("paper-load", "--law", "l1", "--k", "40", "--json")
    assert r.returncode == 1, r.stderr      # the small-gain condition fails with the actuator
    out = json.loads(r.stdout)
    sc = load_scenario("paper-load")
    want = certify(law_for("l1", sc).law, sc.nominal, 40.0).as_dict()
    assert out["k_filter_1_s"] == 40.0 and out["axis"] == "pitch"
    for key in ("small_gain", "small_gain_actuator", "small_gain_actuator_lam_lo",
                "eq28_max_real_1_s"):
        assert out[key] == pytest.approx(want[key], rel=1e-9)
    assert out["small_gain_holds"] is want["small_gain_holds"]
    assert out["eq28_holds"] is True


def test_certify_text_names_each_verdict():
    r = CliRunner().invoke(main, ["certify", "paper-load"])
    assert r.exit_code == 1, r.output       # two conditions do not hold
    lines = r.stdout.splitlines()
    assert "K = 20.5556 1/s" in lines[0]      # k_filter_x_act 0.37 / tau_act 18 ms
    verdicts = [ln for ln in lines if ln.endswith(("holds", "does NOT hold"))]
    assert len(verdicts) == 4
    assert verdicts[0].endswith(" 0.838  holds")
    assert verdicts[1].endswith("does NOT hold") and verdicts[2].endswith("does NOT hold")
    assert verdicts[3].lstrip().startswith("Eq. 28") and verdicts[3].endswith("holds")


@pytest.mark.parametrize("args, names", [(("paper-load", "--k", "nan"), ("--k", "nan")),
                                         (("paper-load", "--k", "0"), ("--k", "0")),
                                         (("paper-load", "--law", "mrac"), ("--law", "mrac")),
                                         (("no-such-scenario",), ("no-such-scenario",))])
def test_certify_bad_input_is_one_line(args, names):
    r = CliRunner().invoke(main, ["certify", *args])
    assert r.exit_code == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and all(n in err[0] for n in names), r.stderr
    assert r.exception is None or isinstance(r.exception, SystemExit)


@pytest.mark.parametrize("k, code", [("20.5556", 1), ("1000", 0)])
def test_certify_exit_status_is_the_verdict_and_json_is_the_same(k, code):
    """Exit 0 when all four conditions hold (K = 1000 1/s), 1 when one does not; the JSON is
    the same document either way (its verdict keys say which)."""
    text = CliRunner().invoke(main, ["certify", "paper-load", "--k", k])
    js = CliRunner().invoke(main, ["certify", "paper-load", "--k", k, "--json"])
    assert text.exit_code == code and js.exit_code == code, (text.output, js.output)
    out = json.loads(js.stdout)
    held = [ln.endswith(" holds") for ln in text.stdout.splitlines()
            if ln.endswith(("holds", "does NOT hold"))]
    assert len(held) == 4 and all(held) is (code == 0)
    assert (out["small_gain_holds"] and out["eq28_holds"]) is (code == 0)
