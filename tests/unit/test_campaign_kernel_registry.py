"""The compiled kernels are registered with their laws (mavaug/laws/registry.py, ``kernel=``),
and a law without one is flown by the scalar engine, with one line in the campaign's log naming
the law and why (mavaug.campaign.runner.core_lines): a law registered at run time (docs/LAWS.md
"A law registered at run time"), the rate damper of tests/support/damper.py, and the L1 law
registered again under another name without its kernel."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from support.campaign import write_spec
from support.damper import DamperLaw

from mavaug import engine
from mavaug.campaign import batch
from mavaug.campaign.episodes import context, draw
from mavaug.campaign.runner import core_lines
from mavaug.campaign.spec import load_spec
from mavaug.laws import register, registry, unregister
from mavaug.laws.l1 import L1Law

pytestmark = pytest.mark.unit

SIGNALS = ("euler_rad", "omega_rad_s", "u_b_nm", "u_a_nm", "u_cmd_nm")


@pytest.fixture
def laws():
    register("damper", DamperLaw.from_config)
    register("l1-bare", L1Law.from_config, L1Law.settings)
    register("l1-broken", L1Law.from_config, L1Law.settings, kernel="mavaug.laws.no_such_kernel")
    yield
    for name in ("damper", "l1-bare", "l1-broken"):
        unregister(name)


def test_the_built_in_laws_have_their_kernels_beside_them():
    for name in ("l1", "mrac", "off"):
        mod, why = registry.kernel(name)
        assert why is None and mod.__name__ == f"mavaug.laws.{name}_kernel"
        assert mod.estimate_names is not None and isinstance(mod.CODE, int)


def test_the_laws_package_imports_no_kernel_and_no_numba():
    code = ("import sys, mavaug.laws, mavaug.laws.registry as r; "
            "print(sorted(m for m in sys.modules if m == 'numba' or m.endswith('_kernel')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60).stdout.strip()
    assert out == "[]", out


def test_a_law_without_a_kernel_is_named_in_the_log_and_flown_by_the_scalar_engine(laws, tmp_path):
    spec = load_spec(write_spec(tmp_path / "s.toml", episodes=2, seed=3, duration_s=1.0))
    spec = dataclasses.replace(spec, campaign=dataclasses.replace(
        spec.campaign, laws=("off", "l1", "damper", "l1-bare", "l1-broken")))
    assert core_lines(spec, "batch") == [
        "law 'damper' has no compiled kernel registered: flown by the scalar engine, at its speed",
        "law 'l1-bare' has no compiled kernel registered: flown by the scalar engine, at its "
        "speed",
        "law 'l1-broken': its kernel mavaug.laws.no_such_kernel does not import (No module "
        "named 'mavaug.laws.no_such_kernel'): flown by the scalar engine, at its speed"]
    assert core_lines(spec, "scalar") == []
    ctx = context(spec)
    eps = [draw(spec, i) for i in range(2)]
    setups = [ctx.setup(e) for e in eps]
    for name, compiled in (("l1", 2), ("damper", 0), ("l1-bare", 0)):
        lf = ctx.law_files[name]
        before = dict(batch.FLOWN)
        fast = batch.run_batch([s.scenario for s in setups], lf, [s.vehicle for s in setups],
                               [e.mc.extra_delay_s for e in eps], [e.mc.delay_onset_s for e in eps])
        assert batch.FLOWN["compiled"] - before["compiled"] == compiled, name
        assert batch.FLOWN["scalar"] - before["scalar"] == 2 - compiled, name
        for r, s, e in zip(fast, setups, eps):
            slow = engine.run(s.scenario, lf, vehicle=s.vehicle, extra_delay_s=e.mc.extra_delay_s,
                              extra_delay_onset_s=e.mc.delay_onset_s)
            assert max(float(np.max(np.abs(getattr(r, k) - getattr(slow, k))))
                       for k in SIGNALS) <= 1e-9
            assert np.ptp(slow.u_a_nm[:, 1]) > 0.0, name       # the law acts
