"""The batch core (mavaug/campaign/batch.py, kernel.py) pinned to the scalar engine: every
recorded signal and estimate of every tick within 1e-9 of mavaug.engine.run on the same seed, for
every registered law, over episodes with thrust losses, loads, an extra delay switched on
mid-run, sensor noise, an inertia and a motor-lag mismatch, and the scenario's own delay events
(the FIFO grown and shrunk at their physics step); and the safety wrapper's fault latch (an
episode the compiled path leaves is flown by the scalar engine)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from support.campaign import with_delay_events, write_spec

from mavaug import engine
from mavaug.campaign import batch, kernel, rows
from mavaug.chatter import ChatterGuard, ChatterSettings
from mavaug.config import law_for
from mavaug.flags import SHARE_MAX
from mavaug.campaign.episodes import context, draw
from mavaug.campaign.spec import load_spec
from mavaug.laws import law_names

pytestmark = pytest.mark.unit

SIGNALS = ("euler_rad", "ref_rad", "omega_rad_s", "u_b_nm", "u_a_nm", "u_cmd_nm")


def _episodes(tmp: Path, n: int = 6):
    spec = load_spec(write_spec(tmp / "spec.toml", episodes=n, seed=31, duration_s=1.0,
                                delay=(0.001, 0.006)))
    ctx = context(spec)
    eps = [draw(spec, i) for i in range(n)]
    return ctx, eps, [ctx.setup(e) for e in eps]


def _both(ctx, eps, setups, lf):
    fast = batch.run_batch([s.scenario for s in setups], lf, [s.vehicle for s in setups],
                           [e.mc.extra_delay_s for e in eps], [e.mc.delay_onset_s for e in eps])
    slow = [engine.run(s.scenario, lf, vehicle=s.vehicle, extra_delay_s=e.mc.extra_delay_s,
                       extra_delay_onset_s=e.mc.delay_onset_s) for s, e in zip(setups, eps)]
    return fast, slow


def _worst(fast, slow) -> float:
    worst = 0.0
    for a, b in zip(fast, slow):
        assert a.t_s.shape == b.t_s.shape and set(a.estimates) == set(b.estimates)
        assert np.array_equal(a.t_s, b.t_s) and a.fault_latched == b.fault_latched
        for k in SIGNALS:
            worst = max(worst, float(np.max(np.abs(getattr(a, k) - getattr(b, k)))))
        for k in b.estimates:
            worst = max(worst, float(np.max(np.abs(a.estimates[k] - b.estimates[k]))))
    return worst


def test_a_scenarios_delay_events_resize_the_kernels_fifo(tmp_path):
    ctx, eps, setups = _episodes(tmp_path, n=3)
    lf = ctx.law_files["l1"]
    plain, _ = _both(ctx, eps, setups, lf)
    setups = [dataclasses.replace(s, scenario=with_delay_events(s.scenario)) for s in setups]
    before = dict(batch.FLOWN)
    fast, slow = _both(ctx, eps, setups, lf)
    assert batch.FLOWN["compiled"] - before["compiled"] == len(eps)
    assert _worst(fast, slow) <= 1e-9
    assert max(float(np.max(np.abs(a.euler_rad - b.euler_rad)))
               for a, b in zip(plain, slow)) > 1e-4          # the delay events act


def test_the_episodes_hold_every_fault_kind(tmp_path):
    _, eps, setups = _episodes(tmp_path)
    kinds = {e.kind for ep in eps for e in ep.mc.events}
    assert kinds == {"thrust_loss", "load"}
    assert all(0.001 <= ep.mc.extra_delay_s for ep in eps)
    assert len({s.vehicle.inertia_kg_m2 for s in setups}) == len(eps)
    assert len({s.vehicle.motors.lag_s for s in setups}) == len(eps)
    assert any(s.vehicle.sensors.gyro_noise_rad_s > 0 for s in setups)


@pytest.mark.parametrize("law", sorted(law_names()))
def test_batch_core_matches_the_scalar_engine(tmp_path, law):
    ctx, eps, setups = _episodes(tmp_path)
    lf = ctx.law_files.get(law) or dataclasses.replace(
        ctx.law_files["l1"], law=dataclasses.replace(ctx.law_files["l1"].law, kind=law))
    before = dict(batch.FLOWN)
    fast, slow = _both(ctx, eps, setups, lf)
    assert _worst(fast, slow) <= 1e-9
    compiled = batch.FLOWN["compiled"] - before["compiled"]
    kind = batch._known(engine.setup(setups[0].scenario, lf, None, setups[0].vehicle)[1].law)
    # the laws the kernel mirrors fly compiled; any other law falls back to the scalar engine
    assert compiled == (len(eps) if kind else 0), (law, kind, compiled)
    assert any(np.ptp(r.theta_rad) > 0.05 for r in slow)      # the episodes move


def test_a_fault_latch_leaves_the_compiled_path_for_the_scalar_engine(tmp_path):
    ctx, eps, setups = _episodes(tmp_path, n=3)
    lf = ctx.law_files["l1"]
    lf = dataclasses.replace(lf, augmenter=dataclasses.replace(lf.augmenter, explode_limit=0.05))
    before = dict(batch.FLOWN)
    fast, slow = _both(ctx, eps, setups, lf)
    assert any(r.fault_latched for r in slow)
    assert _worst(fast, slow) <= 1e-9
    latched = sum(r.fault_latched for r in slow)
    assert batch.FLOWN["scalar"] - before["scalar"] >= latched


def _too_fast(lf, x: float):
    """``lf`` with every adaptation bandwidth ``x`` times its own."""
    table = "adaptation_x_tick" if lf.law.kind == "l1" else "adaptation_x_act"
    fast = {k: v * x for k, v in dataclasses.asdict(getattr(lf.law, table)).items()}
    return dataclasses.replace(lf, law=dataclasses.replace(lf.law, **{
        table: dataclasses.replace(getattr(lf.law, table), **fast)}))


def test_a_chattering_law_leaves_the_compiled_path_and_both_flag_it(tmp_path):
    """An MRAC 3x too fast chatters on some episodes: the kernel's copy of the chatter guard
    sends those to the scalar engine (whose guard latches), and the rows' flags agree."""
    ctx, eps, setups = _episodes(tmp_path)
    lf = _too_fast(ctx.law_files["mrac"], 3.0)
    before = dict(batch.FLOWN)
    fast, slow = _both(ctx, eps, setups, lf)
    latched = [r.fault_latched for r in slow]
    assert any(latched) and not all(latched), latched
    assert _worst(fast, slow) <= 1e-9
    assert batch.FLOWN["compiled"] - before["compiled"] == latched.count(False)
    for a, b, st, ep in zip(fast, slow, setups, eps):
        fa = rows.flag_columns(a, lf, st.vehicle, ep.first_fault_s)
        assert fa == rows.flag_columns(b, lf, st.vehicle, ep.first_fault_s)
        assert fa["chatter"] == b.fault_latched
        assert ("chatter: chatter guard: u_a on pitch" in fa["flag_text"]) == b.fault_latched


def test_both_cores_give_the_same_flag_columns(tmp_path):
    spec = load_spec(write_spec(tmp_path / "spec.toml", episodes=8, seed=5, duration_s=1.0))
    fast = rows.batch_rows(spec, 0, 8, core="batch")
    slow = rows.batch_rows(spec, 0, 8, core="scalar")
    cols = ("bound_share", "bound_estimate", "ua_saturated_share", "chatter", "flag_text")
    assert [[r[c] for c in cols] for r in fast] == [[r[c] for c in cols] for r in slow]
    sat = [r for r in slow if r["ua_saturated_share"] > SHARE_MAX]
    assert sat and all(f"u_a saturated {100 * r['ua_saturated_share']:.0f} % of the window"
                       in r["flag_text"] for r in sat)
    assert all(r["flag_text"] == "" for r in slow if r["law"] == "off")
    assert any(r["bound_share"] > 0.0 and r["bound_estimate"] == "sigma (pitch)" for r in slow)
    assert all((r["bound_share"] > 0.0) == (r["bound_estimate"] != "") for r in slow)


def _guard_signals(n: int = 400) -> dict:
    """u (n, 3) N m against a limit of 1 N m: quiet, chatter from tick 200, a swing between the
    limits, one-sided saturation, chatter on roll only (these three trip the guard), white
    noise (its lag-1 autocorrelation is near 0: no trip)."""
    rng = np.random.default_rng(3)
    k = np.arange(n)
    quiet = np.zeros((n, 3))
    quiet[:, 1] = 0.3 * np.sin(k / 40.0)
    chatter = quiet.copy()
    chatter[200:, 1] += 0.1 * (-1.0) ** k[200:]
    swing = np.zeros((n, 3))
    swing[:, 1] = np.clip(2.0 * np.sign(np.sin(k / 6.0)), -1.0, 1.0)
    one_side = np.zeros((n, 3))
    one_side[:, 1] = 1.0
    roll = np.zeros((n, 3))
    roll[:, 0] = 0.05 * (-1.0) ** k
    noise = 0.2 * rng.standard_normal((n, 3))
    return {"quiet": quiet, "chatter": chatter, "swing": swing, "one_side": one_side,
            "roll": roll, "noise": noise}


@pytest.mark.parametrize("name", sorted(_guard_signals()))
def test_the_kernels_guard_trips_where_the_chatter_guard_does(name):
    u = _guard_signals()[name]
    lim = np.ones(3)
    s = ChatterSettings()
    g = batch._guard(law_for("l1").augmenter)
    guard = ChatterGuard(s, lim, "x")
    got, want = [], []
    for k in range(len(u)):
        want.append(guard.push(tuple(u[k])) is not None)
        if want[-1]:
            guard.reset()
        got.append((k + 1) % s.check_every == 0 and bool(kernel.guard_trips(u, k, lim, g)))
    first = want.index(True) + 1 if True in want else len(want)   # the guard resets there
    assert got[:first] == want[:first]
    assert (True in want) == (name in ("chatter", "swing", "roll")), name
