"""The preflight check passes the shipped laws on every vehicle of configs/vehicles/ with every
baseline kind (opt-in: ``pytest -m family``; the unit tier checks a subset)."""

from __future__ import annotations

import pytest

from mavaug import family
from mavaug.analysis.preflight import preflight
from mavaug.config import law_for, load_vehicle
from mavaug.config.vehicle import BASELINE_KINDS
from sitl_plant.baseline_rules import vehicle_with_baseline

pytestmark = pytest.mark.family


@pytest.mark.parametrize("path", family.vehicle_files(), ids=lambda p: p.stem)
@pytest.mark.parametrize("baseline", BASELINE_KINDS)
@pytest.mark.parametrize("kind", ("l1", "mrac"))
def test_the_shipped_laws_pass_the_preflight(path, baseline, kind):
    v = vehicle_with_baseline(load_vehicle(path), baseline)
    pf = preflight(law_for(kind), v)
    assert pf.ok, pf.lines
    assert min(a.scale_limit for a in pf.discrete.axes) > 4.0
