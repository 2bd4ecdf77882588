"""The vehicle family (configs/vehicles/), the baseline rule and kinds, the family's faults."""

from __future__ import annotations

import dataclasses
import math

import pytest

from mavaug.config import (BaselineConfig, ConfigError, EventConfig, ReferenceConfig,
                           ScenarioConfig, load_scenario, load_vehicle)
from mavaug.family import LOAD_ARM_FRACTION, LOAD_WEIGHT_FRACTION, THRUST_LOSS_PCT, \
    fault_events, vehicle_files
from sitl_plant import dynamics as dyn
from sitl_plant.baseline import Baseline, make_baseline
from sitl_plant.baseline_geometric import GeometricBaseline, attitude_error
from sitl_plant.baseline_rules import (PHASE_MARGIN_DEG, baseline_gains, baseline_toml,
                                       crossover_rad_s, main, phase_margin,
                                       vehicle_with_baseline)
from sitl_plant.faults import d_for_thrust_loss_pct, load_points_m, loaded_body
from sitl_plant.motors import MotorBank
from sitl_plant.sim import Plant

pytestmark = pytest.mark.unit

FILES = vehicle_files()
IDS = [p.stem for p in FILES]


def _vehicles():
    return [load_vehicle(p) for p in FILES]


def test_the_family_has_four_3dof_x_vehicles_spanning_100x_in_inertia():
    vs = _vehicles()
    assert len(vs) >= 4
    for p, v in zip(FILES, vs):
        assert (v.mode, v.frame) == ("attitude", "x"), p.name
        assert v.control_rate_hz in (250.0, 400.0, 500.0), p.name
        assert v.baseline.kind == "pid", p.name
    roll = sorted(v.inertia_kg_m2[0] for v in vs)
    assert roll[-1] / roll[0] >= 100.0
    # each its own torque limits, motor lag and delay
    assert len({v.torque_limit_nm for v in vs}) == len(vs)
    assert len({(v.motors.lag_s, v.input_delay_s) for v in vs}) >= 3


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_each_file_holds_the_rules_pid_gains(path):
    v = load_vehicle(path)
    rule = baseline_gains(v, "pid")
    for f in dataclasses.fields(BaselineConfig):
        got, want = getattr(v.baseline, f.name), getattr(rule, f.name)
        if isinstance(want, str):
            assert got == want, f.name
        else:
            assert got == pytest.approx(want, rel=1e-9, abs=1e-15), f"{path.name}: {f.name}"


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_the_rule_puts_the_pid_crossover_at_omega_c_with_its_phase_margin(path):
    v = load_vehicle(path)
    w_c = crossover_rad_s(v)
    # the dead time and the lag take exactly the phase budget at omega_c
    dead = v.input_delay_s + 0.5 / v.control_rate_hz
    assert math.degrees(math.atan(w_c * v.motors.lag_s) + w_c * dead) == pytest.approx(
        math.degrees(math.atan(5.0) + math.atan(4.0)) - 90.0 - PHASE_MARGIN_DEG, abs=1e-9)
    for axis in (0, 1, 2):
        w, pm = phase_margin(vehicle_with_baseline(v, "pid"), axis)
        assert w == pytest.approx(w_c, rel=1e-6)
        assert pm == pytest.approx(PHASE_MARGIN_DEG, abs=1e-6)
        # pd (a D lead, no integrator lag) and geometric (no integrator) keep more margin
        assert phase_margin(vehicle_with_baseline(v, "pd"), axis)[1] > PHASE_MARGIN_DEG + 10.0
        assert phase_margin(vehicle_with_baseline(v, "geometric"), axis)[1] > \
            PHASE_MARGIN_DEG + 10.0


def test_the_rules_kinds_share_the_rigid_body_poles():
    v = load_vehicle(FILES[0])
    pid, pd, geo = (baseline_gains(v, k) for k in ("pid", "pd", "geometric"))
    assert pd.rate_i_nm_rad == (0.0,) * 3 and pd.integrator_limit_nm == (0.0,) * 3
    assert all(d > 0.0 for d in pd.rate_d_nm_s2_rad) and pid.rate_d_nm_s2_rad == (0.0,) * 3
    for ax in range(3):
        assert pd.rate_p_nm_s_rad[ax] == pid.rate_p_nm_s_rad[ax]
        assert geo.geometric_komega_nm_s_rad[ax] == pid.rate_p_nm_s_rad[ax]
        assert geo.geometric_kr_nm_rad[ax] == pytest.approx(
            pid.rate_p_nm_s_rad[ax] * pid.attitude_p_1_s[ax], rel=1e-15)
        assert pid.rate_i_nm_rad[ax] == pytest.approx(
            pid.rate_p_nm_s_rad[ax] * crossover_rad_s(v) / 5.0, rel=1e-15)
    with pytest.raises(ValueError, match="baseline kind 'lqr'"):
        baseline_gains(v, "lqr")


def test_the_rules_table_prints_what_loads_back(tmp_path, capsys):
    path = FILES[-1]
    assert main([str(path), "geometric"]) == 0
    table = capsys.readouterr().out
    assert table.startswith("[vehicle.baseline]\nkind = \"geometric\"\n")
    text = path.read_text().split("\n[vehicle.baseline]\n")[0] + "\n" + table
    mine = tmp_path / "mine.toml"
    mine.write_text(text)
    v = load_vehicle(mine)
    assert v.baseline.kind == "geometric"
    assert v.baseline.geometric_kr_nm_rad == pytest.approx(
        baseline_gains(v, "geometric").geometric_kr_nm_rad, rel=1e-11)
    assert baseline_toml(v.baseline).count("\n") == 1 + len(dataclasses.fields(BaselineConfig))
    assert main(["no-such-vehicle.toml"]) == 2
    assert "no-such-vehicle.toml" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# baseline kinds


def test_pd_has_no_integrator_and_pid_does():
    cfg = BaselineConfig(rate_p_nm_s_rad=(0.2,) * 3, rate_i_nm_rad=(1.0,) * 3,
                         integrator_limit_nm=(1.0,) * 3, attitude_p_1_s=(0.0,) * 3)
    pd = Baseline(dataclasses.replace(cfg, kind="pd"), (2.5, 2.5, 0.6), 0.002)
    pid = Baseline(cfg, (2.5, 2.5, 0.6), 0.002)
    for _ in range(500):
        u_pd = pd.step((0.0,) * 3, (0.0, -0.5, 0.0), (0.0,) * 3)
        u_pid = pid.step((0.0,) * 3, (0.0, -0.5, 0.0), (0.0,) * 3)
    assert pd.integ_nm == [0.0, 0.0, 0.0]
    assert u_pd[1] == 0.2 * 0.5                      # P alone, after 1 s of a rate error
    assert u_pid[1] == pytest.approx(0.2 * 0.5 + 1.0 * 0.5 * 1.0)   # P + the integral


def test_make_baseline_builds_the_kind_the_vehicle_names():
    v = load_vehicle("vehicle.toml")                 # the paper's test-bed: pid, pitch mode
    b = make_baseline(v, v.control_dt_s, axes=(1,))
    assert type(b) is Baseline and b.axes == (1,) and b.kp == list(v.baseline.rate_p_nm_s_rad)
    g = make_baseline(vehicle_with_baseline(load_vehicle(FILES[0]), "geometric"), 0.002)
    assert type(g) is GeometricBaseline and g.inertia == load_vehicle(FILES[0]).inertia_kg_m2


def test_the_geometric_error_and_the_gyroscopic_term():
    assert attitude_error((0.01, 0.0, 0.0), (0.0, 0.0, 0.0)) == pytest.approx(
        (math.sin(0.01), 0.0, 0.0), abs=1e-15)
    assert attitude_error((0.0, 0.2, 0.0), (0.0, 0.05, 0.0))[1] == pytest.approx(math.sin(0.15))
    # yaw across +-pi is a small error, not 2 pi
    assert attitude_error((0.0, 0.0, math.pi - 0.01), (0.0, 0.0, -math.pi + 0.01))[2] == \
        pytest.approx(-math.sin(0.02))
    cfg = BaselineConfig(geometric_kr_nm_rad=(1.0, 2.0, 3.0),
                         geometric_komega_nm_s_rad=(0.1, 0.2, 0.3), kind="geometric")
    j = (0.01, 0.02, 0.04)
    g = GeometricBaseline(cfg, j, (10.0, 10.0, 10.0), 0.002)
    w = (1.0, 2.0, 3.0)
    u = g.step((0.0,) * 3, w, (0.0,) * 3)
    cross = (w[1] * j[2] * w[2] - w[2] * j[1] * w[1], w[2] * j[0] * w[0] - w[0] * j[2] * w[2],
             w[0] * j[1] * w[1] - w[1] * j[0] * w[0])
    assert u == pytest.approx(tuple(-k * x + c for k, x, c in zip((0.1, 0.2, 0.3), w, cross)))
    small = GeometricBaseline(cfg, j, (0.1, 0.1, 0.1), 0.002)
    assert small.step((0.5, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3)[0] == -0.1   # clipped


def test_a_geometric_baseline_in_pitch_mode_is_refused(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[vehicle]\nmode = "pitch"\n[vehicle.baseline]\nkind = "geometric"\n')
    with pytest.raises(ConfigError) as exc:
        load_vehicle(path)
    assert "vehicle.baseline.kind" in str(exc.value) and "'attitude'" in str(exc.value)


@pytest.mark.parametrize("path", FILES, ids=IDS)
@pytest.mark.parametrize("kind", ["geometric", "pd", "pid"])
def test_each_baseline_holds_a_step_on_each_vehicle(path, kind):
    v = vehicle_with_baseline(load_vehicle(path), kind)
    ref = math.radians(5.0)
    sc = ScenarioConfig(duration_s=5.0, reference=ReferenceConfig(
        kind="step", axis="pitch", amplitude_deg=5.0, start_s=0.2))
    plant = Plant(v, sc)
    n = int(round(5.0 / plant.dt_s))
    peak = 0.0
    for k in range(n):
        plant.advance((0.0, 0.0, 0.0))
        if k * plant.dt_s > 3.5:          # 3.3 s after the step (the heavy pid's slow tail)
            e = plant.truth.euler_rad
            peak = max(peak, abs(e[1] - ref), abs(e[0]), abs(e[2]))
    assert peak < math.radians(0.05), f"{path.stem} {kind}: {math.degrees(peak):.4f} deg"
    assert max(abs(x) for x in plant.truth.omega_rad_s) < 1e-3


# ---------------------------------------------------------------------------------------------
# the family's faults


def _plant_with(v, events, baseline_off=True):
    if baseline_off:   # u_b = 0: the moments the fault makes show in the rates alone
        z = (0.0,) * 3
        v = dataclasses.replace(v, baseline=BaselineConfig(attitude_p_1_s=z, rate_p_nm_s_rad=z,
                                                           rate_i_nm_rad=z))
    return Plant(v, ScenarioConfig(duration_s=1.0, events=tuple(events)))


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_the_load_is_a_tenth_of_the_weight_at_half_an_arm(path):
    v = load_vehicle(path)
    (ev,) = fault_events(v, "load")
    ev = dataclasses.replace(ev, t_s=0.0)
    assert ev.mass_kg == LOAD_WEIGHT_FRACTION * v.mass_kg and ev.arm_fraction == 0.5
    plant = _plant_with(v, [ev])
    plant.advance()
    m_l, big_m = ev.mass_kg, v.mass_kg
    a = v.arm_length_m / math.sqrt(2.0)       # arm 1 of the X frame: (a, a)
    assert load_points_m(plant.mixer.arm_xy_m, plant.faults)[0] == pytest.approx(
        (LOAD_ARM_FRACTION * a, LOAD_ARM_FRACTION * a), rel=1e-15)
    # the rotors' moment about the shifted centre of mass: |c| M g, split on roll and pitch
    tau = m_l * dyn.GRAVITY_M_S2 * LOAD_ARM_FRACTION * a * big_m / (big_m + m_l)
    total = math.hypot(tau, tau)
    assert total == pytest.approx(0.1 * big_m * dyn.GRAVITY_M_S2 * (v.arm_length_m / 2) / 1.1,
                                  rel=1e-12)
    _, j = loaded_body(v.inertia_kg_m2, big_m, load_points_m(plant.mixer.arm_xy_m,
                                                             plant.faults), plant.faults.load_kg)
    p, q, _ = plant.truth.omega_rad_s
    dt = plant.dt_s
    # after one tick from rest: J omega = tau dt (roll +, pitch -: the load at front right)
    got = ((j[0] * p + j[1] * q) / dt, (j[3] * p + j[4] * q) / dt)
    assert got == pytest.approx((tau, -tau), rel=1e-3)   # the damping takes ~1e-4 in a tick


def test_a_load_at_the_tip_is_todays_load_bit_for_bit():
    v = load_vehicle(FILES[0])
    old = _plant_with(v, [EventConfig(t_s=0.0, kind="load", arm=3, mass_kg=0.005)])
    new = _plant_with(v, [EventConfig(t_s=0.0, kind="load", arm=3, mass_kg=0.005,
                                      arm_fraction=1.0)])
    for _ in range(20):
        old.advance()
        new.advance()
    assert old.truth == new.truth
    assert load_points_m(old.mixer.arm_xy_m, old.faults) == old.mixer.arm_xy_m
    pitch = load_vehicle("vehicle.toml")
    half = Plant(pitch, ScenarioConfig(events=(EventConfig(t_s=0.0, kind="load", arm=3,
                                                           mass_kg=0.5, arm_fraction=0.5),)))
    half.advance()
    tip = Plant(pitch, ScenarioConfig(events=(EventConfig(t_s=0.0, kind="load", arm=3,
                                                          mass_kg=0.5),)))
    tip.advance()
    assert half._load_pitch_nm == pytest.approx(0.5 * tip._load_pitch_nm, rel=1e-15)


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_the_thrust_loss_takes_a_fifth_of_the_motors_hover_thrust(path):
    v = load_vehicle(path)
    (ev,) = fault_events(v, "thrust-loss")
    assert ev.thrust_loss_pct == THRUST_LOSS_PCT and ev.d_pct == 0.0 and ev.motor == 1
    plant = _plant_with(v, [dataclasses.replace(ev, t_s=0.0)])
    plant.advance()
    d = plant.faults.d_pct
    assert d[0] == d_for_thrust_loss_pct(20.0, plant.motor) < 0.0 and d[1:] == (0.0,) * 3
    # the motor settles at 80 % of its hover thrust under the hover throttle
    hover = plant.mixer.throttle_pct((0.0, 0.0, 0.0), plant.thrust_total_n)
    bank = MotorBank(plant.motor, plant.physics_dt_s, 4)
    bank.set_faults(d, 0, 1.0)
    for _ in range(int(20 * v.motors.lag_s / plant.physics_dt_s)):
        om = bank.step(hover)
    f_hover = plant.thrust_total_n / 4
    assert plant.motor.k_thrust_n_s2 * om[0] ** 2 / f_hover == pytest.approx(0.8, rel=1e-9)
    assert plant.motor.k_thrust_n_s2 * om[1] ** 2 / f_hover == pytest.approx(1.0, rel=1e-9)
    # d_pct keeps its meaning
    plain = _plant_with(v, [EventConfig(t_s=0.0, kind="thrust_loss", motor=2, d_pct=-12.0)])
    plain.advance()
    assert plain.faults.d_pct == (0.0, -12.0, 0.0, 0.0)


@pytest.mark.parametrize("event, key", [
    ('kind = "thrust_loss"\nd_pct = -5.0\nthrust_loss_pct = 20.0', "events[0].d_pct"),
    ('kind = "load"\nthrust_loss_pct = 20.0', "events[0].thrust_loss_pct"),
    ('kind = "thrust_loss"\narm_fraction = 0.5', "events[0].arm_fraction"),
    ('kind = "load"\narm_fraction = 1.5', "events[0].arm_fraction"),
])
def test_contradictory_event_fields_are_refused(tmp_path, event, key):
    path = tmp_path / "sc.toml"
    path.write_text(f'[scenario]\nvehicle = "vehicle.toml"\n[[events]]\nt_s = 1.0\n{event}\n')
    with pytest.raises(ConfigError) as exc:
        load_scenario(path)
    assert f"'{key}'" in str(exc.value)
