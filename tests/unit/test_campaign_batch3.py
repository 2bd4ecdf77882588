"""The batch core's 3-DOF kernel (mavaug/campaign/kernel3.py, batch3.py) pinned to the scalar
engine: every recorded signal and estimate of every tick within 1e-9 of mavaug.engine.run on
the same seed, for every registered law and both baseline structures (the cascade, the SO(3)
geometric controller), on the campaign's episodes (thrust losses, loads off the pitch axis, an
extra delay switched on mid-run, sensor noise, inertia and motor-lag mismatch) flown by the
vehicle in 3-DOF; the scenario's own delay events; every family vehicle (x frame) with each
baseline on a 200 deg yaw step; the fault latch's way back to the scalar engine; and a baseline
kind the kernel does not know, named by batch.scalar_reason."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from support.campaign import with_delay_events, write_spec

from mavaug import engine
from mavaug.campaign import batch
from mavaug.campaign.episodes import context, draw
from mavaug.campaign.spec import load_spec
from mavaug.family import family_vehicle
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


def _geometric(vehicles):
    return [dataclasses.replace(v, baseline=dataclasses.replace(v.baseline, kind="geometric"))
            for v in vehicles]


@pytest.mark.parametrize("baseline", ["pid", "geometric"])
@pytest.mark.parametrize("law", sorted(law_names()))
def test_3dof_batch_core_matches_the_scalar_engine(tmp_path, law, baseline):
    ctx, eps, scenarios, vehicles = _episodes(tmp_path)
    if baseline == "geometric":
        vehicles = _geometric(vehicles)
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


@pytest.mark.parametrize("baseline", ["pid", "geometric"])
def test_the_scenarios_delay_events_in_3dof(tmp_path, baseline):
    ctx, eps, scenarios, vehicles = _episodes(tmp_path, n=3)
    if baseline == "geometric":
        vehicles = _geometric(vehicles)
    lf = ctx.law_files["l1"]
    plain = _both(eps, scenarios, vehicles, lf)[1]
    fast, slow, flown = _both(eps, [with_delay_events(s) for s in scenarios], vehicles, lf)
    assert flown == {"compiled": 3, "scalar": 0}
    assert _worst(fast, slow) <= 1e-9
    assert max(float(np.max(np.abs(a.euler_rad - b.euler_rad)))
               for a, b in zip(plain, slow)) > 1e-4          # the delay events act


@pytest.mark.parametrize("baseline", ["pid", "pd", "geometric"])
@pytest.mark.parametrize("name", ["quad-250", "quad-450", "micro-30g", "heavy-8kg"])
def test_a_family_vehicle_on_a_200_deg_yaw_step(tmp_path, name, baseline):
    """A family vehicle (x frame, the rule's gains for ``baseline``) steps its yaw by 200 deg:
    the cascade's yaw error crosses pi and wraps, the geometric one turns the short way."""
    ctx, eps, scenarios, _ = _episodes(tmp_path, n=2)
    quad = family_vehicle(name, baseline)
    ref = dataclasses.replace(scenarios[0].config.reference, axis="yaw", kind="step",
                              amplitude_deg=200.0, start_s=0.05)
    scenarios = [dataclasses.replace(s, config=dataclasses.replace(s.config, reference=ref))
                 for s in scenarios]
    for law in ("off", "l1"):       # l1 may trip the chatter guard on a 200 deg step: scalar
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


def test_a_baseline_kind_the_kernel_does_not_know_flies_scalar_and_says_so(tmp_path,
                                                                           monkeypatch):
    """Every kind a vehicle file may name is compiled today; one the 3-DOF core does not list
    (as a new kind would be until it is mirrored) is named by scalar_reason and flown scalar."""
    ctx, eps, scenarios, vehicles = _episodes(tmp_path, n=1, duration_s=1.0)
    lf = ctx.law_files["l1"]
    geo = _geometric(vehicles)
    assert batch.scalar_reason(lf, geo[0]) is None
    monkeypatch.setattr(batch.batch3, "COMPILED_BASELINES", ("pid", "pd"))
    monkeypatch.setattr(batch.batch3, "GeometricBaseline", type(None))
    assert batch.scalar_reason(lf, geo[0]) == (
        "law 'l1': the 'attitude' vehicle's 'geometric' baseline is not compiled (the 3-DOF "
        "batch core flies 'pid', 'pd')")
    fast, slow, flown = _both(eps, scenarios, geo, lf)
    assert flown == {"compiled": 0, "scalar": 1} and _worst(fast, slow) == 0.0
