"""``mavaug certify --plot``: the figure is written, the margins it prints (text and --json) are
python-control's stability_margins on the loops built here from the block diagram, a bad figure
path is refused before the run, and the exit status is still the certificate's."""

from __future__ import annotations

import json
import math
import re

import control
import pytest
from click.testing import CliRunner

from mavaug.analysis import certificate
from mavaug.cli import main
from mavaug.config import law_for, load_scenario

pytestmark = pytest.mark.integration

PNG = b"\x89PNG\r\n\x1a\n"


def _want(name: str, k_1_s: float | None = None) -> dict:
    """stability_margins of the baseline loop G R_PID P and the loop with L1,
    G (R_PID P + C) / (1 - G C), of the scenario's pitch axis (the law's nominal model)."""
    sc = load_scenario(name)
    p = certificate.l1_params_of(law_for("l1", sc).law, sc.nominal)
    lp = certificate.loop_for(p, sc.nominal, 1)
    s = control.tf("s")
    g = control.tf(*control.pade(lp.delay_s, certificate.PADE)) / (lp.lag_s * s + 1.0)
    r = (lp.kp + lp.ki / s) * (1.0 + lp.katt / s) + lp.kd * s / (lp.tf_s * s + 1.0)
    rp = r * lp.k0 / (s - lp.k0 * lp.a0)
    kl = p.k_filter_1_s if k_1_s is None else k_1_s
    c = control.tf(*certificate.c_filter(kl, 1.0,
                                         certificate.filter_of(p)))     # the law's C(s), any shape
    loops = {"baseline": g * rp, "l1": g * (rp + c) / (1 - g * c)}
    return {n: control.stability_margins(sys) for n, sys in loops.items()}


def test_certify_plot_writes_the_figure_and_prints_the_margins(tmp_path):
    fig = tmp_path / "bode.png"
    r = CliRunner().invoke(main, ["certify", "paper-load", "--k", "40", "--plot", str(fig)])
    assert r.exit_code == 1, r.output            # the certificate's verdicts, as without --plot
    assert fig.read_bytes()[:8] == PNG and fig.stat().st_size > 20_000
    want = _want("paper-load", 40.0)
    lines = {ln.split(":")[0].strip(): ln for ln in r.stdout.splitlines()
             if "phase margin" in ln}
    for name, label in (("baseline", "baseline"), ("l1", "with L1")):
        gm, pm, _, wpc, wgc, _ = want[name]
        got = [float(x) for x in re.findall(r"(-?[\d.]+) (?:dB|deg|rad/s)", lines[label])]
        assert got == pytest.approx([20.0 * math.log10(gm), wpc, pm, wgc],
                                    rel=2e-3)       # printed to 4 digits
    assert f"figure: {fig}" in r.stdout


def test_certify_json_margins_are_python_controls(tmp_path):
    fig = tmp_path / "bode.svg"
    r = CliRunner().invoke(main, ["certify", "paper-hover-thrust-loss", "--json", "--plot",
                                  str(fig)])
    assert r.exit_code == 0, r.output            # every condition holds on this scenario
    out = json.loads(r.stdout)
    assert out["plot"] == str(fig) and fig.read_text().lstrip().startswith("<?xml")
    for name, (gm, pm, _, wpc, wgc, _) in _want("paper-hover-thrust-loss").items():
        m = out["margins"][name]
        assert [m["gain_margin"], m["phase_margin_deg"], m["phase_crossover_rad_s"],
                m["gain_crossover_rad_s"]] == pytest.approx([gm, pm, wpc, wgc], rel=1e-6)
        assert any(w == pytest.approx(wpc) for w, _ in m["phase_crossovers"])
    assert out["margins"]["l1"]["phase_margin_deg"] < out["margins"]["baseline"][
        "phase_margin_deg"]


@pytest.mark.parametrize("path, says", [("bode.xyz", "cannot write a figure as .xyz"),
                                        ("no/such/dir/bode.png", "does not exist")])
def test_certify_refuses_a_bad_plot_path_before_the_run(tmp_path, path, says):
    r = CliRunner().invoke(main, ["certify", "paper-load", "--plot", str(tmp_path / path)])
    assert r.exit_code == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "--plot" in err[0] and says in err[0], r.stderr
    assert r.stdout == ""                         # refused before the certificate ran
