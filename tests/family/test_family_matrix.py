"""The family matrix (mavaug/family.py): every vehicle of configs/vehicles/ x baseline x shipped
law x fault, the law against off, each row's criteria asserted (opt-in: ``pytest -m family``;
``mavaug family`` prints the same table). About 20 s."""

from __future__ import annotations

import functools

import pytest

from mavaug import family

pytestmark = pytest.mark.family

VEHICLES = [p.stem for p in family.vehicle_files()]


@functools.cache
def _desired(vehicle: str, baseline: str):
    return family.desired_response(vehicle, baseline)


@functools.cache
def _off(vehicle: str, baseline: str, fault: str) -> family.FamilyIndicators:
    return family.family_run(vehicle, baseline, "off", fault, _desired(vehicle, baseline))


@pytest.mark.parametrize("fault", family.FAULTS)
@pytest.mark.parametrize("law", family.DEFAULT_LAWS)
@pytest.mark.parametrize("baseline", family.BASELINE_KINDS)
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_family_row(vehicle, baseline, law, fault):
    row = family.FamilyRow(off=_off(vehicle, baseline, fault),
                           on=family.family_run(vehicle, baseline, law, fault,
                                                _desired(vehicle, baseline)))
    assert not row.on.fault_latched, f"{row.key}: the law latched a fault"
    if fault == "none":
        assert row.motor_step_ratio <= family.MOTOR_STEP_RATIO_MAX, \
            f"{row.key}: motor step RMS on/off {row.motor_step_ratio:.3f}"
        assert row.rms_ratio <= family.RMS_RATIO_MAX, \
            f"{row.key}: attitude RMS on/off {row.rms_ratio:.4f}"
    else:
        assert row.error_ratio >= family.ERROR_RATIO_MIN, \
            f"{row.key}: average error off/on {row.error_ratio:.2f} " \
            f"({row.off.avg_error_deg:.3f} / {row.on.avg_error_deg:.3f} deg)"
