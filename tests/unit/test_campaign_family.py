"""A campaign over vehicles (mavaug/campaign/episodes.py, spec.py; configs/campaign-family.toml):
each episode draws its vehicle and baseline from the spec's lists, its faults sized by that
vehicle (a load a share of its mass, a thrust loss a share of a motor's hover thrust turned into
d by its throttle map, the motor lag a multiple of its own); the batch core flies each vehicle
and baseline as its own batch and gives the scalar engine's rows; a replay of an episode names
its vehicle and baseline and agrees with its rows; a spec without the keys draws as before; and
a bad vehicle or baseline is one line naming the key."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavaug.campaign import batch
from mavaug.campaign.episodes import context, draw, fleet_vehicle
from mavaug.campaign.replay import replay_episode, write_replay
from mavaug.campaign.rows import batch_rows
from mavaug.campaign.spec import load_spec
from mavaug.config import ConfigError
from sitl_plant.faults import d_for_thrust_loss_pct
from sitl_plant.motors import motor_params

pytestmark = pytest.mark.unit

VEHICLES = ("micro-30g", "quad-250", "quad-450", "heavy-8kg")

FAMILY = """\
[campaign]
name = "tiny-family"
scenario = "paper-load"
duration_s = {duration_s}
episodes = 24
seed = 3
laws = ["off", "l1", "mrac"]
vehicles = {vehicles}
baselines = ["pid", "pd", "geometric"]

[reference]
kinds = ["pulse"]
amplitudes_deg = [10.0, 20.0]
start_s = 0.1
period_s = 0.8

[load]
count = [1, 2]
mass_share = [0.02, 0.08]
arms = [1, 2, 3, 4]
t_s = [0.2, 0.8]

[thrust_loss]
count = [1, 1]
share_pct = [5.0, 20.0]
motors = [1, 2, 3, 4]
t_s = [0.2, 0.8]

[mismatch]
inertia_scale = [0.8, 1.25]
motor_lag_scale = [0.8, 1.25]
extra_delay_s = [0.0, 0.003]
delay_onset_s = [0.2, 0.8]
"""


def _spec(tmp_path, duration_s=1.0, vehicles=VEHICLES, **replace):
    text = FAMILY.format(duration_s=duration_s, vehicles=list(vehicles)).replace("'", '"')
    for old, new in replace.items():
        text = text.replace(old, new)
    p = tmp_path / "family.toml"
    p.write_text(text)
    return load_spec(p)


def test_the_draw_sizes_each_fault_by_its_episodes_vehicle(tmp_path):
    spec = _spec(tmp_path)
    eps = [draw(spec, i) for i in range(24)]
    assert all(e == draw(spec, e.index) for e in eps)           # deterministic
    assert {e.vehicle for e in eps} == set(VEHICLES)
    assert {e.baseline for e in eps} == {"pid", "pd", "geometric"}
    for e in eps:
        v = fleet_vehicle(spec, e.vehicle, e.baseline)
        assert v.baseline.kind == e.baseline and v.mode == "attitude"
        loads = [x for x in e.mc.events if x.kind == "load"]
        assert loads and all(0.02 * v.mass_kg <= x.mass_kg <= 0.08 * v.mass_kg for x in loads)
        (loss,) = [x for x in e.mc.events if x.kind == "thrust_loss"]
        assert loss.thrust_loss_pct == 0.0        # resolved into d by the vehicle's map
        lo, hi = (d_for_thrust_loss_pct(p, motor_params(v)) for p in (20.0, 5.0))
        assert lo <= loss.d_pct <= hi < 0.0
        assert 0.8 * v.motors.lag_s <= e.motor_lag_s <= 1.25 * v.motors.lag_s
    masses = {e.vehicle: fleet_vehicle(spec, e.vehicle).mass_kg for e in eps}
    assert masses["heavy-8kg"] / masses["micro-30g"] > 100      # the family spans sizes


def test_the_batch_core_gives_the_scalar_engines_rows_over_the_family(tmp_path):
    spec = _spec(tmp_path)
    before = dict(batch.FLOWN)
    fast = batch_rows(spec, 0, 12, core="batch")
    compiled = batch.FLOWN["compiled"] - before["compiled"]
    slow = batch_rows(spec, 0, 12, core="scalar")
    assert [(r["episode"], r["law"], r["vehicle"], r["baseline"]) for r in fast] == [
        (r["episode"], r["law"], r["vehicle"], r["baseline"]) for r in slow]
    assert compiled >= 30                           # 12 episodes x 3 laws, few fall back
    worst = 0.0
    for a, b in zip(fast, slow):
        for k, x in a.items():
            if k == "run_s" or isinstance(x, str):
                assert k == "run_s" or x == b[k], k
                continue
            y = b[k]
            if not (isinstance(x, float) and math.isnan(x) and math.isnan(y)):
                worst = max(worst, abs(float(x) - float(y)))
    assert worst <= 1e-9
    for r in slow:                                  # the loads' moment, sized by the vehicle
        tlim = fleet_vehicle(spec, r["vehicle"], r["baseline"]).torque_limit_nm
        assert r["load_moment_share"] == pytest.approx(r["load_moment_nm"] / min(tlim[:2]))
    assert max(r["load_moment_nm"] for r in slow) / min(
        r["load_moment_nm"] for r in slow) > 100       # in N m the sizes differ 100-fold
    off = [r for r in slow if r["law"] == "off"]
    l1 = [r for r in slow if r["law"] == "l1"]
    assert np.median([r["avg_error_deg"] for r in off]) > 1.5 * np.median(
        [r["avg_error_deg"] for r in l1])   # the faults bite and the law helps, within 1 s


def test_a_replay_names_the_episodes_vehicle_and_agrees_with_its_rows(tmp_path):
    spec = _spec(tmp_path)
    e = next(draw(spec, i) for i in range(24) if draw(spec, i).baseline == "geometric")
    rows = {r["law"]: r for r in batch_rows(spec, e.index, e.index + 1, core="scalar")}
    path = write_replay(spec, e.index, tmp_path / "worst", list(rows.values()))
    text = path.read_text()
    assert f'vehicle = "vehicles/{e.vehicle}.toml"' in text and 'kind = "geometric"' in text
    for run in replay_episode(spec, path, e.index):
        r = rows[run.law]
        assert abs(run.max_error_deg - r["max_error_deg"]) <= 1e-6, run.law
        assert abs(run.avg_error_deg - r["avg_error_deg"]) <= 1e-6, run.law


def test_a_spec_without_the_keys_draws_and_flies_as_before(tmp_path):
    spec = load_spec("campaign-load")
    assert not spec.campaign.vehicles and spec.load.mass_share is None
    e = draw(spec, 5)
    assert (e.vehicle, e.baseline) == ("", "")
    ctx = context(spec)
    assert ctx.fleet(e.vehicle, e.baseline) == (ctx.base, ctx.law_files)
    assert "vehicle" not in batch_rows(spec, 5, 6, core="scalar")[0]


@pytest.mark.parametrize("edit,key,says", [
    ({'"heavy-8kg"]': '"heavy-9kg"]'}, "campaign.vehicles", "no such vehicle"),
    ({'vehicles = ': 'vehicles = ["vehicle.toml"] #'}, "campaign.vehicles", "'attitude'"),
    ({'"geometric"]': '"lqr"]'}, "campaign.baselines", "one of 'pid', 'pd', 'geometric'"),
    ({'vehicles = ': '# vehicles = '}, "campaign.baselines", "3-DOF vehicles"),
    ({'mass_share = [0.02, 0.08]': 'mass_share = [0.2, 0.08]'}, "load.mass_share", "lo <= hi"),
])
def test_a_bad_fleet_key_is_one_line_naming_it(tmp_path, edit, key, says):
    with pytest.raises(ConfigError) as exc:
        _spec(tmp_path, **edit)
    line = str(exc.value)
    assert "\n" not in line and key in line and says in line, line


def test_the_shipped_family_spec_loads_and_draws_every_vehicle_and_baseline():
    spec = load_spec("campaign-family")
    eps = [draw(spec, i) for i in range(60)]
    assert {(e.vehicle, e.baseline) for e in eps} == {
        (v, b) for v in VEHICLES for b in ("pid", "pd", "geometric")}
