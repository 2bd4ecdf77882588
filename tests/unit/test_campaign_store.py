"""The campaign's directory: atomic partitions, what a killed write leaves, the manifest's
checks before any cluster starts, and the table's order."""

from __future__ import annotations

import pytest
from support.campaign import write_spec

from mavaug.campaign import store
from mavaug.campaign.runner import CampaignError, auto_batch, plan, precheck, prepare
from mavaug.campaign.spec import load_spec

pytestmark = pytest.mark.unit


def _rows(episodes, laws=("off", "l1")):
    return [{"episode": e, "law": k, "x": float(e) + 0.5 * i} for e in episodes
            for i, k in enumerate(laws)]


def test_partitions_manifest_and_resume_checks(tmp_path):
    spec = load_spec(write_spec(tmp_path / "spec.toml", episodes=5))
    out = tmp_path / "out"
    assert prepare(spec, out, resume=False, batch=2) == (2, set())
    assert store.read_manifest(out)["laws"] == ["off", "l1", "mrac"]
    store.write_partition(out, 1, _rows([3, 2], ("mrac", "off", "l1")))
    store.write_partition(out, 0, _rows([0, 1], ("l1", "off", "mrac")))
    (out / ".part-000002.parquet.x.tmp").write_bytes(b"half a file")  # a killed write
    assert store.done_batches(out) == {0, 1}
    t = store.read_table(out)
    assert [(r["episode"], r["law"]) for r in t.to_pylist()] == [
        (e, k) for e in range(4) for k in ("off", "l1", "mrac")]
    # without --resume the directory is refused before any cluster starts; with it, the
    # manifest's batch size and the partitions done come back and the temporary file goes
    with pytest.raises(CampaignError, match="--resume"):
        precheck(out, resume=False)
    precheck(out, resume=True)
    assert prepare(spec, out, resume=True, batch=99) == (2, {0, 1})
    assert not list(out.glob(".*.tmp"))
    with pytest.raises(CampaignError, match="different spec"):
        prepare(spec.with_episodes(6), out, resume=True, batch=2)
    # partitions with no manifest: refused
    (out / store.MANIFEST).unlink()
    with pytest.raises(CampaignError, match="no campaign.json"):
        precheck(out, resume=True)


def test_batches_cover_every_episode_once():
    assert plan(5, 2) == [(0, 0, 2), (1, 2, 4), (2, 4, 5)]
    assert auto_batch(10_000, 2) == 256 and auto_batch(4, 2) == 1 and auto_batch(100, 2) == 7
