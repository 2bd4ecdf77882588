"""The batch core (mavaug/laws/l1_kernel.py) flies L1 with the lead C(s) (filter_shape =
"lead"), pinned to the scalar engine: every recorded signal and estimate of every tick within
1e-9 of mavaug.engine.run on the same seed (as tests/unit/test_campaign_batch.py does for the
registered laws), over episodes with faults, an extra delay, noise and model mismatch."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support.campaign import write_spec

from mavaug import engine
from mavaug.campaign import batch
from mavaug.campaign.episodes import context, draw
from mavaug.campaign.spec import load_spec

pytestmark = pytest.mark.unit

SIGNALS = ("euler_rad", "ref_rad", "omega_rad_s", "u_b_nm", "u_a_nm", "u_cmd_nm")


def test_the_compiled_core_flies_the_lead_filter_as_the_scalar_law(tmp_path):
    spec = load_spec(write_spec(tmp_path / "spec.toml", episodes=4, seed=31, duration_s=1.0,
                                delay=(0.001, 0.006)))
    ctx = context(spec)
    eps = [draw(spec, i) for i in range(4)]
    setups = [ctx.setup(e) for e in eps]
    shipped = ctx.law_files["l1"]
    lf = dataclasses.replace(shipped, law=dataclasses.replace(
        shipped.law, filter_shape="lead", filter_lead_x_act=0.4, filter_tau_f_x_act=0.05))
    base = dataclasses.replace(shipped, law=dataclasses.replace(shipped.law, filter_shape="poles"))
    law = engine.setup(setups[0].scenario, lf, None, setups[0].vehicle)[1].law
    assert batch._known(law) == "l1" and law.p.tau_f_s > 0.0
    before = dict(batch.FLOWN)
    fast = batch.run_batch([s.scenario for s in setups], lf, [s.vehicle for s in setups],
                           [e.mc.extra_delay_s for e in eps], [e.mc.delay_onset_s for e in eps])
    assert batch.FLOWN["compiled"] - before["compiled"] == len(eps)
    slow = [engine.run(s.scenario, lf, vehicle=s.vehicle, extra_delay_s=e.mc.extra_delay_s,
                       extra_delay_onset_s=e.mc.delay_onset_s) for s, e in zip(setups, eps)]
    plain = [engine.run(s.scenario, base, vehicle=s.vehicle, extra_delay_s=e.mc.extra_delay_s,
                        extra_delay_onset_s=e.mc.delay_onset_s) for s, e in zip(setups, eps)]
    worst = lead_vs_plain = 0.0
    for a, b, c in zip(fast, slow, plain):
        assert np.array_equal(a.t_s, b.t_s) and a.fault_latched == b.fault_latched
        for k in SIGNALS:
            worst = max(worst, float(np.max(np.abs(getattr(a, k) - getattr(b, k)))))
        for k in b.estimates:
            worst = max(worst, float(np.max(np.abs(a.estimates[k] - b.estimates[k]))))
        lead_vs_plain = max(lead_vs_plain, float(np.max(np.abs(b.u_a_nm - c.u_a_nm))))
    assert worst <= 1e-9
    assert lead_vs_plain > 1e-3          # the lead is not the paper's filter in disguise
