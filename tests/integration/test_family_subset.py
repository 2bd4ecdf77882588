"""A small corner of the family matrix in the fast tier: the 450-class, the pid baseline, L1,
a load and no fault (mavaug/family.py; the whole matrix is opt-in: ``pytest -m family``)."""

from __future__ import annotations

import math

import pytest

from mavaug import family

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def desired():
    return family.desired_response("quad-450", "pid")


def test_l1_cuts_the_450s_load_error_threefold(desired):
    off = family.family_run("quad-450", "pid", "off", "load", desired)
    on = family.family_run("quad-450", "pid", "l1", "load", desired)
    row = family.FamilyRow(off=off, on=on)
    assert off.avg_error_deg > 0.5                      # the load shows on the baseline alone
    assert row.error_ratio >= family.ERROR_RATIO_MIN, row.as_dict()
    assert on.peak_error_deg < off.peak_error_deg and not on.fault_latched
    assert 0.0 <= on.ua_sat_share <= 1.0 and math.isnan(off.on_bound_share)
    assert row.checks() == {"error_ratio": True}


def test_l1_leaves_the_450s_fault_free_step_alone(desired):
    off = family.family_run("quad-450", "pid", "off", "none", desired)
    on = family.family_run("quad-450", "pid", "l1", "none", desired)
    assert off.avg_error_deg == 0.0 and off.peak_error_deg == 0.0   # off is the desired run
    assert off.attitude_rms_deg > 0.5                  # the 5 deg step on roll and pitch
    row = family.FamilyRow(off=off, on=on)
    assert row.motor_step_ratio <= family.MOTOR_STEP_RATIO_MAX, row.as_dict()
    assert row.rms_ratio <= family.RMS_RATIO_MAX, row.as_dict()
    assert row.passed
