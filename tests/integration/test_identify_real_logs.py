"""``identify`` on real flight logs nobody on this project wrote: five PX4 ULogs and one
ArduPilot dataflash log, read from ../shared/flightlogs beside the repository (never copied into
it). Each is an ordinary flight logged at the autopilot's default rates with little excitation:
every axis of every log must be refused, each for its own reasons (docs/IDENTIFY.md has the
table). The test skips where the folder is absent.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from mavaug.flightlogs import read_flight_log
from mavaug.identify import identify

FLIGHTLOGS = Path(__file__).resolve().parents[2] / ".." / "shared" / "flightlogs"

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(not FLIGHTLOGS.is_dir(),
                       reason=f"{FLIGHTLOGS} is absent: the real flight logs are kept beside the "
                              "repository, not in it"),
]

RATE = "is below 100 Hz"
# file, the grid rate found (Hz), what every axis's refusal must name
CASES = [
    ("sample.ulg", 47.4, (RATE, "held-out variance explained")),
    ("sample_log_small.ulg", 285.7, ("held-out variance explained", "coherence")),
    ("sample_px4_events.ulg", 50.0, (RATE, "torque demand too small")),
    ("sample_logging_tagged_and_default_params.ulg", 20.1, (RATE, "torque demand too small")),
    ("sample_appended_multiple.ulg", 9.85, (RATE, "only 95 samples")),
    ("ardupilot-copter-3.6.4-fmuv5.bin", 10.0, (RATE,)),
]


@pytest.mark.parametrize("name, rate_hz, must", CASES, ids=[c[0] for c in CASES])
def test_each_real_log_is_refused_with_its_reasons(name, rate_hz, must):
    log = read_flight_log(FLIGHTLOGS / name)
    assert log.rate_hz == pytest.approx(rate_hz, rel=0.01)
    assert log.torque_limit_nm is None          # neither PX4 nor ArduPilot log it in N m
    ident = identify(log)
    assert not ident.ok
    for fit in ident.axes:
        text = " | ".join(fit.reasons)
        assert not fit.ok
        for m in must:
            assert m in text, (fit.axis, text)


def test_the_fast_stretch_of_the_cube_orange_log_is_the_one_fitted():
    """sample_log_small.ulg logs its torque demand and rates only over a 6.3 s stretch at about
    280 Hz: that stretch is fitted, above the rate floor, and still refused (nothing excited)."""
    log = read_flight_log(FLIGHTLOGS / "sample_log_small.ulg")
    assert log.duration_s == pytest.approx(6.33, abs=0.05)
    assert log.streams["torque"].startswith("actuator_controls_0")
    assert log.streams["rate"].startswith("vehicle_angular_velocity")
    for fit in identify(log).axes:
        assert not any(RATE in r for r in fit.reasons)
        assert fit.excitation.coherence < 0.6


def test_the_ardupilot_log_says_how_slowly_it_logged():
    """SCHED_LOOP_RATE 400 Hz, but RATE at 1 Hz over the log and 10 Hz in its densest stretch:
    both are said, and the rate refuses every axis."""
    log = read_flight_log(FLIGHTLOGS / "ardupilot-copter-3.6.4-fmuv5.bin")
    notes = " | ".join(log.notes)
    assert "SCHED_LOOP_RATE 400 Hz" in notes and "1.04 Hz on average" in notes
    assert log.streams["torque"] == "RATE ROut/POut/YOut"
    assert log.streams["torque_rate_whole_log_hz"] == pytest.approx(1.04, abs=0.01)
    # yaw's slow response (0.4-0.7 Hz) is even explained on the held-out blocks, but a 10 Hz log
    # cannot resolve an actuator lag: the rate refuses it regardless
    yaw = identify(log).axes[2]
    assert yaw.vaf_heldout > 0.5 and any(RATE in r for r in yaw.reasons)
