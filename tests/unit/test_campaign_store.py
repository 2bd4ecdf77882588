"""The campaign's directory: atomic partitions in episodes/, what a killed write leaves, the
manifest's checks before any cluster starts, the table's order; damaged partitions (truncated,
emptied, a bit flipped, a wrong row count) rerun by a resume and named by a reader in one line;
a damaged manifest and the earlier layout refused in one line; the attitude columns (a loss of
control after the window) and the replay's lines."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest
from click.testing import CliRunner
from support.campaign import write_spec

from mavaug.campaign import store
from mavaug.campaign.replay import ReplayedRun, format_replay, portable
from mavaug.campaign.rows import attitude_columns
from mavaug.campaign.runner import CampaignError, auto_batch, plan, precheck, prepare
from mavaug.campaign.spec import load_spec
from mavaug.cli import main
from mavaug.config.loader import CONFIG_DIR

pytestmark = pytest.mark.unit


def _rows(episodes, laws=("off", "l1", "mrac")):
    return [{"episode": e, "law": k, "x": float(e) + 0.5 * i} for e in episodes
            for i, k in enumerate(laws)]


def test_partitions_manifest_and_resume_checks(tmp_path):
    spec = load_spec(write_spec(tmp_path / "spec.toml", episodes=5))
    out = tmp_path / "out"
    assert prepare(spec, out, resume=False, batch=2) == (2, set())
    assert store.read_manifest(out)["laws"] == ["off", "l1", "mrac"]
    p1 = store.write_partition(out, 1, _rows([3, 2], ("mrac", "off", "l1")))
    store.write_partition(out, 0, _rows([0, 1], ("l1", "off", "mrac")))
    assert p1 == out / "episodes" / "part-000001.parquet"
    (out / "episodes" / ".part-000002.parquet.x.tmp").write_bytes(b"half a file")  # killed
    assert store.done_batches(out) == {0, 1}
    t = store.read_table(out)
    assert [(r["episode"], r["law"]) for r in t.to_pylist()] == [
        (e, k) for e in range(4) for k in ("off", "l1", "mrac")]
    # the folder is the table for a stock reader (the dot files are skipped)
    import pyarrow.dataset as ds
    assert ds.dataset(out / "episodes").count_rows() == 12
    # without --resume the directory is refused before any cluster starts; with it, the
    # manifest's batch size and the partitions done come back and the temporary file goes
    with pytest.raises(CampaignError, match="--resume"):
        precheck(out, resume=False)
    precheck(out, resume=True)
    assert prepare(spec, out, resume=True, batch=99) == (2, {0, 1})
    assert not list(out.glob("**/.*.tmp"))
    with pytest.raises(CampaignError, match="different spec"):
        prepare(spec.with_episodes(6), out, resume=True, batch=2)
    # partitions with no manifest: refused
    (out / store.MANIFEST).unlink()
    with pytest.raises(CampaignError, match="no campaign.json"):
        precheck(out, resume=True)


def _flip(path, offset):
    d = bytearray(path.read_bytes())
    d[offset] ^= 0x04
    path.write_bytes(bytes(d))


@pytest.mark.parametrize("damage", ["truncated", "empty", "bit_in_page", "bit_in_footer",
                                    "rows", "no_digest"])
def test_a_damaged_partition_is_rerun_by_resume_and_named_by_the_report(tmp_path, damage):
    spec = load_spec(write_spec(tmp_path / "spec.toml", episodes=5))
    out = tmp_path / "out"
    prepare(spec, out, resume=False, batch=2)
    for b, eps in enumerate(([0, 1], [2, 3], [4])):
        store.write_partition(out, b, _rows(eps))
    p = store.part_path(out, 1)
    size = p.stat().st_size
    if damage == "truncated":
        p.write_bytes(p.read_bytes()[: size // 2])
    elif damage == "empty":
        p.write_bytes(b"")
    elif damage == "bit_in_page":
        _flip(p, 40)                      # inside the first column chunk's data
    elif damage == "bit_in_footer":
        _flip(p, size - 40)               # the footer's metadata: no page CRC covers it
    elif damage == "rows":                # a whole file of the wrong batch
        store.write_partition(out, 1, _rows([2]))
    else:
        store.digest_path(p).unlink()
    assert store.check_partition(store.part_path(out, 0), 6) is None
    assert store.check_partition(p, 6) is not None
    # the report names it in one line, exit status 2
    r = CliRunner().invoke(main, ["campaign", "report", str(out), "--no-plots"])
    assert r.exit_code == 2, r.output
    (line,) = r.output.strip().splitlines()
    assert line.startswith(f"mavaug: error: {p}: damaged partition (") and "--resume" in line
    # a resume removes it, says so in one line, and runs that batch again
    lines = []
    assert prepare(spec, out, resume=True, batch=2, info=lines.append) == (2, {0, 2})
    assert len(lines) == 1
    assert lines[0].startswith(f"{p}: damaged (") and "batch 1 runs again" in lines[0]
    assert not p.exists() and not store.digest_path(p).exists()


def test_a_damaged_manifest_and_the_earlier_layout_are_one_line(tmp_path):
    spec = load_spec(write_spec(tmp_path / "spec.toml", episodes=2))
    out = tmp_path / "out"
    prepare(spec, out, resume=False, batch=1)
    man = out / store.MANIFEST
    man.write_text(man.read_text()[:100])                # truncated
    for argv in (["campaign", "report", str(out)],
                 ["campaign", str(tmp_path / "spec.toml"), "--out", str(out), "--resume"],
                 ["campaign", "replay", str(out), "0"]):
        r = CliRunner().invoke(main, argv)
        assert r.exit_code == 2, (argv, r.output)
        (line,) = r.output.strip().splitlines()
        assert line.startswith(f"mavaug: error: {man}: damaged manifest (not JSON"), line
    man.write_text("{}")
    with pytest.raises(CampaignError, match="damaged manifest .no spec, episodes, laws"):
        store.read_manifest(out)
    # the earlier layout: partitions beside the manifest
    old = tmp_path / "old"
    prepare(spec, old, resume=False, batch=1)
    store.write_partition(old, 0, _rows([0]))
    store.part_path(old, 0).rename(old / "part-000000.parquet")
    r = CliRunner().invoke(main, ["campaign", str(tmp_path / "spec.toml"), "--out", str(old),
                                  "--resume"])
    assert r.exit_code == 2
    (line,) = r.output.strip().splitlines()
    assert "earlier layout" in line and "new --out" in line


def test_loss_of_control_counts_the_whole_episode():
    spec = load_spec("campaign-load")
    t = np.arange(800) * 0.01
    des = np.zeros(800)
    theta = np.zeros(800)
    theta[700:] = -np.radians(48.0)       # after a 3 s window that ended at t = 4 s
    run = types.SimpleNamespace(theta_rad=theta, t_s=t)
    a = attitude_columns(run, des, spec)
    assert a["lost_control"] and a["left_attitude_s"] == pytest.approx(7.0)
    assert a["max_abs_theta_deg"] == pytest.approx(48.0)
    ok = attitude_columns(types.SimpleNamespace(theta_rad=theta * 0.5, t_s=t), des, spec)
    assert not ok["lost_control"] and math.isnan(ok["left_attitude_s"])
    runs = [ReplayedRun("off", True, 48.0, 48.0, 7.0, 3.1, 0.0, -48.0),
            ReplayedRun("l1", False, 24.0, 24.0, math.nan, 1.0, 0.5, -24.0)]
    text = format_replay(3, spec, runs)
    assert "off: LOSS OF CONTROL (abs(theta) left +-45 deg at t = 7.000 s" in text
    assert "l1: LOSS" not in text and "paper" not in text


def test_replay_paths_are_config_names_or_relative(tmp_path):
    assert portable(CONFIG_DIR / "vehicle.toml", tmp_path) == "vehicle"
    assert portable(CONFIG_DIR / "vehicles" / "quad-250.toml", tmp_path) == \
        "vehicles/quad-250.toml"
    (tmp_path / "v.toml").write_text("")
    assert portable(tmp_path / "v.toml", tmp_path / "out" / "worst") == "../../v.toml"


def test_batches_cover_every_episode_once():
    assert plan(5, 2) == [(0, 0, 2), (1, 2, 4), (2, 4, 5)]
    assert auto_batch(10_000, 2) == 256 and auto_batch(4, 2) == 1 and auto_batch(100, 2) == 7


def _flag_table(with_flags: bool = True) -> dict:
    """4 episodes x (off, l1): l1 on its bound in episodes 0 and 1 (sigma, then lam), u_a
    saturated in 1, the guard tripped in 3; one on-bound share at 10 %, not above it."""
    from mavaug.campaign.report import INDICATORS

    n = 8
    cols = {"episode": np.repeat(np.arange(4), 2), "law": np.array(["off", "l1"] * 4),
            "lost_control": np.zeros(n, bool), "bounds_held": np.ones(n, bool),
            "limit_held": np.ones(n, bool), "fault_latched": np.zeros(n, bool),
            **{c: np.arange(n, dtype=float) for c in INDICATORS}}
    if with_flags:
        cols.update(bound_share=np.array([0, 0.4, 0, 0.2, 0, 0.1, 0, 0.0]),
                    bound_estimate=np.array(["", "sigma (pitch)", "", "lam (pitch)", "",
                                             "sigma (pitch)", "", ""]),
                    ua_saturated_share=np.array([0, 0, 0, 0.5, 0, 0, 0, 0.05]),
                    chatter=np.array([False] * 7 + [True]),
                    flag_text=np.array(["", "a", "", "b", "", "", "", "c"]))
    return cols


def test_the_report_counts_the_flagged_runs_per_law():
    from mavaug.campaign.report import format_summary, summarise

    s = summarise(_flag_table(), ["off", "l1"])
    assert s["laws"]["off"]["flags"] == {"runs": 4, "flagged": 0, "on_bound": 0,
                                         "ua_saturated": 0, "chatter": 0, "estimates": {}}
    assert s["laws"]["l1"]["flags"] == {"runs": 4, "flagged": 3, "on_bound": 2,
                                        "ua_saturated": 1, "chatter": 1,
                                        "estimates": {"lam (pitch)": 1, "sigma (pitch)": 1}}
    text = format_summary(s)
    assert ("  l1          3 / 4       runs flagged: on its bound 2 (lam (pitch) 1, "
            "sigma (pitch) 1), u_a saturated 1, chatter 1") in text
    assert "above 10 %" in text
    # a resumed campaign whose first partition was written before the flag columns: its rows
    # hold nulls there (pyarrow's concat fills them), and the counts leave them out
    cols = _flag_table()
    for c in ("bound_share", "bound_estimate", "ua_saturated_share", "chatter", "flag_text"):
        cols[c] = np.array([None] * 4 + cols[c][4:].tolist(), dtype=object)
    f = summarise(cols, ["off", "l1"])["laws"]["l1"]["flags"]
    assert f == {"runs": 2, "flagged": 1, "on_bound": 0, "ua_saturated": 0, "chatter": 1,
                 "estimates": {}}
    # a table written before the flag columns: no flag counts, no flags line
    s = summarise(_flag_table(with_flags=False), ["off", "l1"])
    assert "flags" not in s["laws"]["l1"] and "runs flagged" not in format_summary(s)
