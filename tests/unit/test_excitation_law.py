"""The excitation law (``sysid``, mavaug/laws/excitation.py): bounded, zero at the ends of each
window, the chirp's sweep where its formula puts it, the 3211's steps where D puts them."""

from __future__ import annotations

import ast
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import chirp

from mavaug.augmenter import Augmenter
from mavaug.companion.sysid import excitation_law
from mavaug.config import as_kind, law_for, load_vehicle
from mavaug.laws import LawInput, law_names, make_law
from mavaug.laws import excitation

pytestmark = pytest.mark.unit

LIMIT_NM = (2.0, 2.0, 0.3)
DT_S = 0.002
INP = LawInput((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def _play(plan, dt_s=DT_S, limit=LIMIT_NM):
    """(t_s, u_a (n, 3), f_hz (n, 3)) of the whole schedule, stepped at dt_s."""
    law = excitation.ExcitationLaw(plan, limit)
    n = int(math.ceil(plan.total_s / dt_s)) + 5
    t, u, f = np.empty(n), np.empty((n, 3)), np.empty((n, 3))
    for k in range(n):
        u[k] = law.step(INP, dt_s).u_a_nm
        t[k] = law.t_s
        f[k] = law.estimates()["exc_f_hz"]
    assert law.finished
    return t, u, f


CHIRP = excitation.ExcitationPlan(axes=(1,), signal="chirp", amplitude_frac=0.2, f_min_hz=1.0,
                                  f_max_hz=8.0, duration_s=10.0, lead_s=1.0, tail_s=1.0)


def test_the_chirp_is_bounded_by_frac_times_the_limit_and_on_its_axis_only():
    t, u, _ = _play(CHIRP)
    a = 0.2 * LIMIT_NM[1]
    assert np.max(np.abs(u[:, 1])) <= a
    assert np.max(np.abs(u[:, 1])) > 0.999 * a            # and reaches it
    assert np.all(u[:, 0] == 0.0) and np.all(u[:, 2] == 0.0)


def test_the_chirp_is_scipys_logarithmic_chirp_times_the_taper():
    t, u, _ = _play(CHIRP)
    w = (t > 1.0) & (t < 11.0)
    tau = t[w] - 1.0
    ref = chirp(tau, 1.0, 10.0, 8.0, method="logarithmic", phi=-90)
    taper = np.array([excitation.taper(x, 10.0, 1.0) for x in tau])
    np.testing.assert_allclose(u[w, 1], 0.4 * taper * ref, rtol=0, atol=1e-12)
    # the taper: 0 at the ends, the cosine over the first second, 1 in the middle
    assert excitation.taper(0.0, 10.0, 1.0) == 0.0 and excitation.taper(10.0, 10.0, 1.0) == 0.0
    assert excitation.taper(0.5, 10.0, 1.0) == pytest.approx(0.5)
    assert excitation.taper(9.75, 10.0, 1.0) == pytest.approx(0.5 * (1 - math.cos(math.pi * 0.25)))
    assert excitation.taper(1.0, 10.0, 1.0) == 1.0 and excitation.taper(5.0, 10.0, 1.0) == 1.0


def test_zero_at_both_ends_of_the_window_and_at_rest():
    t, u, _ = _play(CHIRP)
    a = 0.4
    rest = (t <= 1.0) | (t >= 11.0)
    assert np.all(u[rest] == 0.0)
    assert u[0, 1] == 0.0 and u[-1, 1] == 0.0
    # the envelope rises from 0: the first 50 ms of the window stay under 1 % of A
    first = (t > 1.0) & (t < 1.05)
    last = (t > 10.95) & (t < 11.0)
    assert np.max(np.abs(u[first, 1])) < 0.01 * a
    assert np.max(np.abs(u[last, 1])) < 0.01 * a
    # no step of the output larger than A 2 pi f dt at the frequency reached (no jump)
    steps = np.abs(np.diff(u[:, 1]))
    assert np.max(steps) <= a * 2 * math.pi * 8.0 * DT_S * 1.01


@pytest.mark.parametrize("tau_s", [0.0, 2.5, 5.0, 7.5, 10.0])
def test_instantaneous_frequency_is_f0_k_to_the_tau_over_t(tau_s):
    f0, f1, big_t = 1.0, 8.0, 10.0
    want = f0 * (f1 / f0) ** (tau_s / big_t)
    assert excitation.chirp_freq_hz(tau_s, f0, f1, big_t) == pytest.approx(want, rel=1e-12)
    # and it is d phase / dt / 2 pi
    h = 1e-6
    lo, hi = max(0.0, tau_s - h), min(big_t, tau_s + h)
    num = (excitation.chirp_phase_rad(hi, f0, f1, big_t) - excitation.chirp_phase_rad(lo, f0, f1,
                                                                                      big_t)) / (
        2 * math.pi * (hi - lo))
    assert num == pytest.approx(want, rel=1e-6)


def test_the_sweep_crosses_zero_at_the_rate_its_frequency_says():
    """The output's half-periods (zero crossings) against f(t) at their midpoints: within 1 %."""
    t, u, f = _play(CHIRP, dt_s=0.0005)
    w = (t > 2.0) & (t < 10.0)                             # inside the taper-free part
    tt, uu = t[w], u[w, 1]
    s = np.signbit(uu)
    k = np.nonzero(s[1:] != s[:-1])[0]
    # the crossing times, interpolated
    tz = tt[k] - uu[k] * (tt[k + 1] - tt[k]) / (uu[k + 1] - uu[k])
    half = np.diff(tz)
    mid = 0.5 * (tz[1:] + tz[:-1])
    f_meas = 0.5 / half
    f_want = 1.0 * 8.0 ** ((mid - 1.0) / 10.0)
    assert len(f_meas) > 40
    np.testing.assert_allclose(f_meas, f_want, rtol=0.01)
    # the law's own exc_f_hz says the same on the excited axis, 0 on the others
    np.testing.assert_allclose(f[w, 1], 1.0 * 8.0 ** ((tt - 1.0) / 10.0), rtol=1e-9)
    assert np.all(f[:, 0] == 0.0) and np.all(f[:, 2] == 0.0)


def test_the_law_counts_time_by_summing_dt():
    law = excitation.ExcitationLaw(CHIRP, LIMIT_NM)
    rng = np.random.default_rng(3)
    t = 0.0
    for dt in rng.uniform(0.0005, 0.02, 800):
        out = law.step(INP, float(dt)).u_a_nm
        t += float(dt)
        assert law.t_s == t
        _, u, _ = excitation.excitation(CHIRP, t)
        assert out[1] == u * 0.4
    law.reset()
    assert law.t_s == 0.0 and law.estimates()["exc_nm"] == (0.0, 0.0, 0.0)


def test_all_axes_play_roll_pitch_yaw_in_turn_with_rest_between():
    plan = dataclasses.replace(CHIRP, axes=(0, 1, 2), duration_s=4.0, rest_s=3.0)
    assert plan.windows == ((0, 1.0, 5.0), (1, 8.0, 12.0), (2, 15.0, 19.0))
    assert plan.total_s == pytest.approx(20.0)
    t, u, _ = _play(plan)
    for axis, start, end in plan.windows:
        inside = (t > start) & (t < end)
        a = 0.2 * LIMIT_NM[axis]
        assert np.max(np.abs(u[inside, axis])) > 0.99 * a
        assert np.max(np.abs(u[inside, axis])) <= a
        others = [i for i in range(3) if i != axis]
        assert np.all(u[inside][:, others] == 0.0)
    busy = np.zeros(len(t), bool)
    for _, start, end in plan.windows:
        busy |= (t > start) & (t < end)
    assert np.all(u[~busy] == 0.0)                         # the rests are rests


@settings(max_examples=60, deadline=None)
@given(frac=st.floats(1e-3, excitation.FRAC_MAX), f_min=st.floats(0.05, 5.0),
       ratio=st.floats(1.01, 100),
       dur=st.floats(1.0, 8.0), dt=st.floats(1e-4, 0.02),
       signal=st.sampled_from(excitation.SIGNALS),
       lim=st.tuples(*[st.floats(0.01, 50.0)] * 3))
def test_bounded_by_frac_times_the_limit_for_any_plan(frac, f_min, ratio, dur, dt, signal, lim):
    plan = excitation.ExcitationPlan(axes=(0, 1, 2), signal=signal, amplitude_frac=frac,
                                     f_min_hz=f_min, f_max_hz=f_min * ratio, duration_s=dur,
                                     rest_s=0.5, lead_s=0.2, tail_s=0.2)
    try:
        plan.check()
    except excitation.PlanError:
        assert signal == "3211" and plan.repeats_3211 < 1
        return
    law = excitation.ExcitationLaw(plan, lim)
    n = int(plan.total_s / dt) + 2
    for _ in range(min(n, 4000)):
        u = law.step(INP, dt).u_a_nm
        for i in range(3):
            assert abs(u[i]) <= frac * lim[i]
        assert sum(1 for x in u if x != 0.0) <= 1           # one axis at a time


def test_3211_steps_are_3_2_1_1_units_of_d_with_alternating_repetitions():
    plan = excitation.ExcitationPlan(axes=(1,), signal="3211", amplitude_frac=0.25, f_min_hz=1.0,
                                     f_max_hz=8.0, duration_s=10.0, lead_s=1.0, tail_s=1.0)
    d = plan.delta_3211_s
    assert d == pytest.approx(0.1373 / math.sqrt(8.0))
    assert plan.repeats_3211 == int(10.0 / (14 * d))
    a = 0.25 * LIMIT_NM[1]
    law = excitation.ExcitationLaw(plan, LIMIT_NM)
    t0 = plan.windows[0][1]

    def at(t):
        return excitation.excitation(plan, t)[1] * a

    for rep in range(plan.repeats_3211):
        sign = 1.0 if rep % 2 == 0 else -1.0
        s = t0 + rep * 14 * d
        # the middle of each pulse: +A, -A, +A, -A; then the rest of 7 D
        for mid, level in ((1.5, 1), (4.0, -1), (5.5, 1), (6.5, -1), (8.0, 0), (13.5, 0)):
            assert at(s + mid * d) == sign * level * a, (rep, mid)
        # each edge: exactly half way 1/16 D after it, the new level from 1/8 D after it
        for edge, before, after in ((0.0, 0, 1), (3.0, 1, -1), (5.0, -1, 1), (6.0, 1, -1),
                                    (7.0, -1, 0)):
            half = sign * a * 0.5 * (before + after)
            assert at(s + (edge + 1 / 16) * d) == pytest.approx(half, abs=1e-12)
            assert at(s + (edge + 1 / 8 + 1e-9) * d) == pytest.approx(sign * after * a)
    # nothing after the last whole repetition, nor outside the window
    end_reps = t0 + plan.repeats_3211 * 14 * d
    tt = np.arange(end_reps + 1e-6, plan.windows[0][2], 0.001)
    assert all(at(x) == 0.0 for x in tt)
    assert at(t0 - 1e-6) == 0.0
    # the law plays the same thing; bounded; zero first and last
    out = [law.step(INP, DT_S).u_a_nm[1] for _ in range(int(plan.total_s / DT_S) + 2)]
    assert out[0] == 0.0 and out[-1] == 0.0
    assert max(abs(x) for x in out) == pytest.approx(a)


def test_3211_half_power_band_is_band_3211_over_d():
    fs = 1000.0                                           # samples per D
    x = np.arange(0.0, 8.0, 1 / fs)
    u = np.array([excitation.multistep_3211(v) for v in x])
    n = 2 ** 23                                           # 1.2e-4 / D apart
    p = np.abs(np.fft.rfft(u, n)) ** 2
    f = np.fft.rfftfreq(n, 1 / fs)                        # in units of 1 / D
    idx = np.nonzero(p >= 0.5 * p.max())[0]
    assert np.all(np.diff(idx) == 1)                      # one band
    assert f[idx[0]] == pytest.approx(excitation.BAND_3211[0], rel=0.01)
    assert f[idx[-1]] == pytest.approx(excitation.BAND_3211[1], rel=0.01)
    plan = excitation.ExcitationPlan(signal="3211", f_min_hz=1.0, f_max_hz=8.0, duration_s=10.0)
    lo, hi = plan.band_hz()
    assert math.sqrt(lo * hi) == pytest.approx(math.sqrt(8.0), rel=0.01)   # centred


@pytest.mark.parametrize("field,value,words", [
    ("amplitude_frac", 0.31, "0 < FRAC <= 0.3"),
    ("amplitude_frac", 0.0, "0 < FRAC <= 0.3"),
    ("amplitude_frac", float("nan"), "a finite number"),
    ("f_min_hz", 9.0, "0 < f_min < f_max"),
    ("duration_s", -1.0, "> 0 s"),
    ("axes", (1, 1), "distinct axes"),
    ("axes", (), "distinct axes"),
    ("signal", "prbs", "one of chirp, 3211"),
    ("rest_s", -0.1, ">= 0 s"),
])
def test_a_bad_plan_is_refused_in_one_line_naming_the_setting(field, value, words):
    with pytest.raises(excitation.PlanError) as exc:
        dataclasses.replace(CHIRP, **{field: value}).check()
    msg = str(exc.value)
    assert msg.startswith(f"{field} = ") and words in msg and "\n" not in msg


def test_a_3211_that_does_not_fit_its_window_is_refused():
    plan = dataclasses.replace(CHIRP, signal="3211", f_min_hz=0.1, f_max_hz=0.2, duration_s=5.0)
    with pytest.raises(excitation.PlanError, match="at least one 3211 repetition"):
        plan.check()


def test_the_factory_plays_the_plan_set_for_it_on_the_vehicles_limits():
    vehicle = load_vehicle("vehicle")
    assert "sysid" not in law_names()          # not a control law: registered for a run only
    with excitation_law(CHIRP):
        assert "sysid" in law_names() and excitation.current_plan() == CHIRP
        lf = as_kind(law_for("off"), "sysid")
        law = make_law(lf.law, vehicle)
        assert isinstance(law, excitation.ExcitationLaw) and law.kind == "sysid"
        assert law.plan == CHIRP
        assert law.amplitude_nm == tuple(0.2 * x for x in vehicle.torque_limit_nm)
    assert "sysid" not in law_names() and excitation.current_plan() == excitation.DEFAULT_PLAN
    assert excitation.ExcitationLaw.from_config(lf.law, vehicle).plan == excitation.DEFAULT_PLAN
    with pytest.raises(excitation.PlanError):
        with excitation_law(dataclasses.replace(CHIRP, amplitude_frac=0.5)):
            pass
    assert "sysid" not in law_names() and excitation.current_plan() == excitation.DEFAULT_PLAN


def test_under_the_augmenter_u_a_is_the_excitation_once_the_engage_ramp_is_over():
    vehicle = load_vehicle("vehicle")
    with excitation_law(CHIRP):
        aug = Augmenter(as_kind(law_for("off"), "sysid"), vehicle)
    law = aug.law
    n = int(CHIRP.total_s / DT_S) + 3
    for k in range(n):
        u = aug.step(k * DT_S, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        assert u == law.estimates()["exc_nm"]       # the lead covers the ramp: no clipping
    assert law.finished and aug.gain == 1.0 and not aug.transition


def test_the_law_module_imports_only_math_dataclasses_functools_and_the_law_types():
    src = Path(excitation.__file__).read_text()
    mods = set()
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Import):
            mods.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            mods.add(node.module)
    assert mods == {"__future__", "math", "dataclasses", "functools", "mavaug.laws.types"}


def test_the_runner_refuses_a_plan_the_vehicle_cannot_fly_in_one_line():
    from mavaug.companion.sysid import plan_errors
    ok = dataclasses.replace(CHIRP, axes=(0, 1, 2), amplitude_frac=0.3)
    assert plan_errors(ok, 500.0, LIMIT_NM, (2.0, 2.0, 0.3)) is None
    fast = dataclasses.replace(CHIRP, f_max_hz=60.0)
    assert plan_errors(fast, 500.0, LIMIT_NM, LIMIT_NM) == (
        "--f-max 60: above 0.1 x the control rate 500 Hz; allowed: at most 50 Hz")
    # an amplitude the augmenter would clip is refused, naming the axis and the largest FRAC
    msg = plan_errors(ok, 500.0, LIMIT_NM, (0.5, 2.0, 0.3))
    assert msg == ("--amplitude 0.3: 0.6 N m on roll is above the augmenter's u_a limit there, "
                   "0.5 N m (the law file's [augmenter]); allowed: at most 0.25")
