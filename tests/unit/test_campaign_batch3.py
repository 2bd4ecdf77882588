"""The batch core's 3-DOF kernel (mavaug/campaign/kernel3.py, batch3.py) pinned to the scalar
engine: every recorded signal and estimate of every tick within 1e-9 of mavaug.engine.run on
the same seed, for every registered law, on the campaign's episodes (thrust losses, loads off
the pitch axis, an extra delay switched on mid-run, sensor noise, inertia and motor-lag
mismatch) flown by the vehicle in 3-DOF; a family vehicle (configs/vehicles/quad-250.toml, x
frame) on a yaw reference whose error wraps; the fault latch's way back to the scalar engine;
and a baseline the kernel does not mirror (geometric) named by batch.scalar_reason."""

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
from mavaug.config import config_dir, load_vehicle
from mavaug.laws import law_names

pytestmark = pytest.mark.unit

SIGNALS = ("euler_rad", "ref_rad", "omega_rad_s", "u_b_nm", "u_a_nm", "u_cmd_nm")


def _episodes(tmp: Path, n: int = 4, duration_s: float = 1.5):
    """n episodes of the tiny spec, their vehicles flown in 3-DOF (``mode = "attitude"``)."""
    spec = load_spec(write_spec(tmp / "spec.toml", episodes=n, seed=31, duration_s=duration_s,
                                delay=(0.001, 0.006)))
    ctx = context(spec)
    eps = [draw(spec, i) for i in range(n)]
    setups = [ctx.setup(e) for e in eps]
    vehicles = [dataclasses.replace(s.vehicle, mode="attitude") for s in setups]
    return ctx, eps, [s.scenario for s in setups], vehicles


def _both(eps, scenarios, vehicles, lf):
    x = [e.mc.extra_delay_s for e in eps]
    t = [e.mc.delay_onset_s for e in eps]
    before = dict(batch.FLOWN)
    fast = batch.run_batch(scenarios, lf, vehicles, x, t)
    flown = {k: batch.FLOWN[k] - before[k] for k in before}
    slow = [engine.run(s, lf, vehicle=v, extra_delay_s=a, extra_delay_onset_s=b)
            for s, v, a, b in zip(scenarios, vehicles, x, t)]
    return fast, slow, flown


def _worst(fast, slow) -> float:
    worst = 0.0
    for a, b in zip(fast, slow):
        assert a.t_s.shape == b.t_s.shape and set(a.estimates) == set(b.estimates)
        assert np.array_equal(a.t_s, b.t_s) and a.fault_latched == b.fault_latched
        assert a.axis == b.axis
        for k in SIGNALS:
            worst = max(worst, float(np.max(np.abs(getattr(a, k) - getattr(b, k)))))
        for k in b.estimates:
            worst = max(worst, float(np.max(np.abs(a.estimates[k] - b.estimates[k]))))
    return worst


@pytest.mark.parametrize("law", sorted(law_names()))
def test_3dof_batch_core_matches_the_scalar_engine(tmp_path, law):
    ctx, eps, scenarios, vehicles = _episodes(tmp_path)
    lf = ctx.law_files.get(law) or dataclasses.replace(
        ctx.law_files["l1"], law=dataclasses.replace(ctx.law_files["l1"].law, kind=law))
    assert {e.kind for ep in eps for e in ep.mc.events} == {"thrust_loss", "load"}
    assert any(v.sensors.gyro_noise_rad_s > 0 for v in vehicles)
    fast, slow, flown = _both(eps, scenarios, vehicles, lf)
    assert _worst(fast, slow) <= 1e-9
    kind = batch._known(engine.setup(scenarios[0], lf, None, vehicles[0])[1].law)
    assert flown["compiled"] == (len(eps) if kind else 0), (law, kind, flown)
    assert batch.scalar_reason(lf, vehicles[0]) is None or not kind
    assert any(np.ptp(r.euler_rad[:, 1]) > 0.05 for r in slow)      # the episodes move
    assert any(np.ptp(r.euler_rad[:, 0]) > 1e-4 for r in slow)      # and off the pitch axis


@pytest.mark.parametrize("name,baseline", [("quad-250", "pid"), ("quad-450", "pd"),
                                           ("micro-30g", "pid"), ("heavy-8kg", "pid")])
def test_a_family_vehicle_on_a_wrapping_yaw_reference(tmp_path, name, baseline):
    """A family vehicle (x frame) steps its yaw by 200 deg: the yaw error crosses pi and wraps."""
    ctx, eps, scenarios, _ = _episodes(tmp_path, n=2)
    quad = load_vehicle(config_dir() / "vehicles" / f"{name}.toml")
    quad = dataclasses.replace(quad, baseline=dataclasses.replace(quad.baseline, kind=baseline))
    ref = dataclasses.replace(scenarios[0].config.reference, axis="yaw", kind="step",
                              amplitude_deg=200.0, start_s=0.05)
    scenarios = [dataclasses.replace(s, config=dataclasses.replace(s.config, reference=ref))
                 for s in scenarios]
    for law in ("off", "l1"):       # l1 (tuned for the test-bed) may chatter: flown scalar
        fast, slow, flown = _both(eps, scenarios, [quad] * 2, ctx.law_files[law])
        assert flown["compiled"] == sum(not r.fault_latched for r in slow)
        assert flown["compiled"] + flown["scalar"] == 2
        assert flown["compiled"] == 2 or law == "l1"
        assert _worst(fast, slow) <= 1e-9
        yaw_err = slow[0].ref_rad[:, 2] - slow[0].euler_rad[:, 2]
        assert np.max(np.abs(yaw_err)) > np.pi and np.max(np.abs(slow[0].u_b_nm[:, 2])) > 0.0


def test_a_fault_latch_leaves_the_3dof_kernel_for_the_scalar_engine(tmp_path):
    ctx, eps, scenarios, vehicles = _episodes(tmp_path, n=3)
    lf = ctx.law_files["l1"]
    lf = dataclasses.replace(lf, augmenter=dataclasses.replace(lf.augmenter, explode_limit=0.05))
    fast, slow, flown = _both(eps, scenarios, vehicles, lf)
    latched = sum(r.fault_latched for r in slow)
    assert latched and flown["scalar"] >= latched
    assert _worst(fast, slow) <= 1e-9


def test_the_geometric_baseline_flies_scalar_and_says_so(tmp_path):
    ctx, eps, scenarios, vehicles = _episodes(tmp_path, n=1, duration_s=1.0)
    geo = [dataclasses.replace(v, baseline=dataclasses.replace(v.baseline, kind="geometric"))
           for v in vehicles]
    lf = ctx.law_files["l1"]
    assert batch.scalar_reason(lf, geo[0]) == (
        "law 'l1': the 'attitude' vehicle's 'geometric' baseline is not compiled (the 3-DOF "
        "batch core flies the 'pid' and 'pd' baselines)")
    fast, slow, flown = _both(eps, scenarios, geo, lf)
    assert flown == {"compiled": 0, "scalar": 1} and _worst(fast, slow) == 0.0
