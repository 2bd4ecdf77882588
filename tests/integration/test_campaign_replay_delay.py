"""A worst episode with an extra input delay replays exactly: the replay scenario carries the
delay as a ``delay`` event at the engine's onset tick (mavaug/campaign/replay.py), and a
scenario's delay event acts as mavaug.engine.run's extra_delay_s at extra_delay_onset_s."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mavaug import engine
from mavaug.campaign.episodes import context, draw
from mavaug.campaign.replay import write_replay
from mavaug.campaign.spec import load_spec
from mavaug.config import law_for, load_scenario
from mavaug.config.scenario import EventConfig
from mavaug.campaign.draws import run_episode
from support.campaign import write_spec

pytestmark = pytest.mark.integration


def test_an_episode_with_a_delay_onset_replays_to_the_bit(tmp_path):
    spec = load_spec(write_spec(tmp_path / "spec.toml", episodes=4, seed=5, batch=2,
                                delay=(0.004, 0.006)))
    ctx = context(spec)
    ep = draw(spec, 1)
    assert ep.mc.extra_delay_s > 0.0 and 0.2 <= ep.mc.delay_onset_s <= 0.8
    st = ctx.setup(ep)
    lf = ctx.law_files["l1"]
    ref = run_episode(st.scenario, lf, st.vehicle, ep.mc.extra_delay_s, ep.mc.delay_onset_s)
    sc = load_scenario(write_replay(spec, 1, tmp_path / "worst"))
    (delay,) = [e for e in sc.config.events if e.kind == "delay"]
    assert delay.delay_s == ep.mc.extra_delay_s and delay.t_s >= ep.mc.delay_onset_s
    run = engine.run(sc, law_for("l1", sc))
    for name in ("euler_rad", "u_a_nm", "u_cmd_nm", "u_b_nm"):
        assert np.array_equal(getattr(run, name), getattr(ref, name)), name
    # and without the event the same file flies otherwise: the delay is really in it
    other = engine.run(sc, law_for("l1", sc), events=False)
    assert not np.array_equal(other.u_cmd_nm, ref.u_cmd_nm)


def test_a_scenario_delay_event_is_the_engines_delay_onset():
    sc = load_scenario("paper-load")
    lf = law_for("l1", sc)
    ev = EventConfig(t_s=7.5, kind="delay", delay_s=0.005)
    cfg = dataclasses.replace(sc.config, events=(*sc.config.events, ev), duration_s=9.0)
    with_event = engine.run(dataclasses.replace(sc, config=cfg), lf)
    cfg0 = dataclasses.replace(sc.config, duration_s=9.0)
    by_arg = engine.run(dataclasses.replace(sc, config=cfg0), lf, extra_delay_s=0.005,
                        extra_delay_onset_s=7.5)
    assert np.array_equal(with_event.euler_rad, by_arg.euler_rad)
    assert np.array_equal(with_event.u_a_nm, by_arg.u_a_nm)
