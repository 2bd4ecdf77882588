"""mavaug/flags.py: each flag on a run built by hand (the share over the window, the 10 %
threshold, the chatter guard's own line, a loss of control outside the window), and the
simulate table naming them."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from mavaug import flags
from mavaug.config import law_for, load_scenario
from mavaug.engine import RunResult

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def paper():
    sc = load_scenario("paper-load")
    return sc, law_for("l1", sc)


def _run(n=2000, dt=0.01, latched=False):
    t = np.arange(n) * dt
    z = np.zeros((n, 3))
    return RunResult(scenario="x", law="l1", dt_s=dt, axis=1, t_s=t, euler_rad=z.copy(),
                     ref_rad=z.copy(), omega_rad_s=z.copy(), u_b_nm=z.copy(), u_a_nm=z.copy(),
                     u_cmd_nm=z.copy(), estimates={"sigma": z.copy()}, fault_latched=latched)


def test_a_quiet_run_has_no_flag(paper):
    sc, lf = paper
    f = flags.run_flags(_run(), sc, lf)
    assert not f.any and f.lines()[0].startswith("none")


def test_on_bound_and_saturation_over_the_window(paper):
    sc, lf = paper
    from mavaug.augmenter import Augmenter
    from mavaug.engine import law_vehicle
    aug = Augmenter(lf, law_vehicle(sc.nominal, sc.vehicle), engaged=True)
    lo, hi = aug.law.bounds()["sigma"]
    r = _run()
    win = flags.window_mask(r.t_s, sc.config.disturbance_t_s, sc.config.window_s)
    idx = np.flatnonzero(win)
    assert len(idx) == 301                      # t0 = 7 s, window 3 s, 10 ms ticks
    r.estimates["sigma"][idx[:40], 1] = hi[1]   # 13 % of the window on the bound
    r.estimates["sigma"][:idx[0], 0] = lo[0]    # before the window only: not flagged
    r.u_a_nm[idx[:25], 1] = aug.limit_nm[1]     # 8 %: not flagged
    f = flags.run_flags(r, sc, lf)
    assert list(f.on_bound) == ["sigma (pitch)"]
    assert f.on_bound["sigma (pitch)"] == pytest.approx(40 / 301)
    assert f.ua_saturated_share == pytest.approx(25 / 301) and not f.ua_saturated
    r.u_a_nm[idx[:40], 1] = -aug.limit_nm[1]
    f = flags.run_flags(r, sc, lf)
    assert f.ua_saturated and "u_a saturated 13 % of the window" in f.lines()


def test_chatter_names_the_guards_reason(paper):
    sc, lf = paper
    r = _run(latched=True)
    r.u_a_nm[500:700, 1] = 0.05 * np.where(np.arange(200) % 2, 1.0, -1.0)
    f = flags.run_flags(r, sc, lf)
    assert f.chatter.startswith("chatter guard: u_a on pitch alternates tick to tick")
    r = _run(latched=True)                      # latched, but not by the guard
    assert flags.run_flags(r, sc, lf).chatter.startswith("a fault latched")
    assert flags.run_flags(_run(), sc, lf).chatter == ""      # a quiet run's u_a is not replayed


def test_loss_of_control_outside_the_window(paper):
    sc, lf = paper
    r = _run()
    r.euler_rad[1500:, 1] = np.radians(-48.0)   # t = 15 s, after the window closed
    f = flags.run_flags(r, sc, law_for("off", sc))
    assert f.loss_of_control == "pitch -48.0 deg at t = 15.00 s"
    assert f.lines() == ["LOSS OF CONTROL: pitch -48.0 deg at t = 15.00 s (beyond +-45 deg)"]
    r.euler_rad[1500:, 1] = np.radians(-44.9)
    assert flags.run_flags(r, sc, lf).loss_of_control == ""


def test_simulate_prints_the_flags(tmp_path):
    """paper-load cut to 2.5 s (load at 1 s, a 1 s window): one line per run, none flagged."""
    from mavaug.cli import main
    from mavaug.config import CONFIG_DIR
    text = (CONFIG_DIR / "paper-load.toml").read_text()
    for a, b in (("duration_s = 20.0", "duration_s = 2.5"), ("t0_s = 7.0", "t0_s = 1.0"),
                 ("window_s = 3.0", "window_s = 1.0"), ("t_s = 7.0", "t_s = 1.0")):
        text = text.replace(a, b)
    for name in ("vehicle.toml", "l1.toml", "mrac.toml"):
        text = text.replace(f'"{name}"', f'"{(CONFIG_DIR / name).as_posix()}"')
    (tmp_path / "short.toml").write_text(text)
    r = CliRunner().invoke(main, ["simulate", str(tmp_path / "short.toml"), "--law", "l1"])
    assert r.exit_code == 0, r.output
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("  flags, ")]
    assert lines == ["  flags, l1: none (bounds, u_a saturation, chatter, +-45 deg)",
                     "  flags, adaptive disabled: none (bounds, u_a saturation, chatter, +-45 deg)"]
