"""The batch core (mavaug/campaign/batch.py, kernel.py) pinned to the scalar engine: every
recorded signal and estimate of every tick within 1e-9 of mavaug.engine.run on the same seed, for
every registered law, over episodes with thrust losses, loads, an extra delay switched on
mid-run, sensor noise, an inertia and a motor-lag mismatch; and the safety wrapper's fault latch
(an episode the compiled path leaves is flown by the scalar engine)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from support.campaign import write_spec

from mavaug import engine
from mavaug.campaign import batch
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
