"""The synthetic validation: the bundled SITL flies a chirp on each axis in turn and
``identify`` must give back the vehicle it flew.

The vehicle is configs/vehicle.toml as the 3-DOF x-frame SITL (``mode = "attitude"``,
``frame = "x"``) with gyro noise 0.005 rad/s, its baseline flying level throughout; the
excitation is a logarithmic chirp 0.5-15 Hz of 15 % of the torque limit added to u_b as u_a,
60 s per axis (mavaug/identify/synthetic.py). The plant's motors are nonlinear (thrust k Omega^2,
the throttle map, the mixer's inverse), so the lag found is the effective one: within 1 % of
motors.lag_s on roll and pitch, 6 % on yaw (drag torque). The delay found is 1.8 ms against
input_delay_s = 2 ms: the motor is stepped before the body in each 0.5 ms physics step, a
quarter-millisecond less delay than the FIFO's.
"""

from __future__ import annotations

import math

import pytest

from mavaug.config import load_vehicle
from mavaug.identify import identify
from mavaug.identify.output import fitted_vehicle, plot, text_table, vehicle_toml
from mavaug.identify.synthetic import fly_chirps, sysid_vehicle, truth

pytestmark = pytest.mark.unit

VEHICLE = "configs/vehicle.toml"


@pytest.fixture(scope="module")
def flight():
    vehicle = sysid_vehicle(load_vehicle(VEHICLE), gyro_noise_rad_s=0.005)
    fl = fly_chirps(vehicle, duration_s=60.0, amplitude_frac=0.15, f0_hz=0.5, f1_hz=15.0)
    return fl, identify(fl.log)


def test_inertia_within_5_percent_and_lag_within_20_percent_on_every_axis(flight):
    fl, ident = flight
    tr = truth(fl.vehicle)
    for i, fit in enumerate(ident.axes):
        t = tr[fit.axis]
        inertia = ident.inertia_kg_m2(i)
        assert inertia.value == pytest.approx(t["inertia_kg_m2"], rel=0.05), fit.axis
        assert fit.tau_s.value == pytest.approx(t["tau_s"], rel=0.20), fit.axis
        # and much closer than the brief's bounds (the numbers docs/IDENTIFY.md reports)
        assert inertia.value == pytest.approx(t["inertia_kg_m2"], rel=0.01), fit.axis
        assert inertia.lo <= t["inertia_kg_m2"] <= inertia.hi, (fit.axis, inertia)
        assert fit.tau_s.value == pytest.approx(t["tau_s"], rel=0.08), fit.axis
        assert fit.delay_s.value == pytest.approx(t["delay_s"], abs=0.001), fit.axis
        assert fit.a.value == pytest.approx(t["a"], abs=0.05), fit.axis


def test_every_axis_is_a_model_fitted_on_its_own_chirp(flight):
    fl, ident = flight
    assert ident.ok, [f.reasons for f in ident.axes]
    for fit, (ax, t0, t1) in zip(ident.axes, fl.chirps):
        assert fit.axis == ("roll", "pitch", "yaw")[ax]
        # the stretch is the axis's own chirp (found from u_a), not the 188 s log
        assert fit.stretch_s[0] == pytest.approx(t0, abs=1.0)
        assert fit.stretch_s[1] == pytest.approx(t1, abs=1.0)
        assert fit.vaf_heldout > 0.95
        assert fit.b.half_width_frac < 0.02
        e = fit.excitation
        assert e.source == "reference" and e.coherence > 0.95
        assert 0.5 <= e.band_hz[0] < 1.0 and 10.0 < e.band_hz[1] <= 15.0
        assert e.saturated_frac == 0.0


def test_the_vehicle_file_reads_back_with_the_fit(flight, tmp_path):
    """--out's file: the schema's keys from the template, mode attitude, frame x, the fitted
    inertia / damping / lag / delay / limit / rate, and the fit in its comment block."""
    fl, ident = flight
    template = load_vehicle(VEHICLE)
    veh = fitted_vehicle(ident, template)
    path = tmp_path / "identified.toml"
    path.write_text(vehicle_toml(ident, veh, VEHICLE))
    back = load_vehicle(str(path))
    assert back == veh
    assert back.mode == "attitude" and back.frame == "x"
    assert back.torque_limit_nm == template.torque_limit_nm
    assert back.control_rate_hz == 500.0 and back.physics_rate_hz == 2000.0
    for i in range(3):
        assert back.inertia_kg_m2[i] == pytest.approx(ident.inertia_kg_m2(i).value, rel=1e-12)
        assert back.damping_nm_s_rad[i] <= 0.0
    assert back.motors.lag_s == pytest.approx(0.015, rel=0.05)
    assert back.input_delay_s == pytest.approx(0.0018, abs=0.0005)
    assert back.mass_kg == template.mass_kg and back.baseline == template.baseline
    text = path.read_text()
    assert text.count(": MODEL") == 3 and "95 % intervals" in text and "--force" not in text


def test_the_table_and_the_figure(flight, tmp_path):
    _, ident = flight
    text = text_table(ident)
    assert text.count("MODEL") == 3 and "REFUSED" not in text
    assert "kg m^2" in text and "rad/s^2" in text
    png = tmp_path / "f.png"
    plot(ident, png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 50_000


def test_json_has_every_number(flight):
    import json

    _, ident = flight
    d = json.loads(json.dumps(ident.as_dict()))
    roll = d["axes"]["roll"]
    assert roll["verdict"] == "model" and roll["reasons"] == []
    assert roll["inertia_kg_m2"]["lo95"] < roll["inertia_kg_m2"]["value"] \
        < roll["inertia_kg_m2"]["hi95"]
    assert math.isfinite(roll["tau_s"]["value"]) and roll["excitation"]["source"] == "reference"
