"""A campaign's results on disk: one Parquet file per batch, and a manifest.

Layout of the output directory::

    campaign.json            the manifest: the spec, the episode count, the batch size
    part-000000.parquet      batch 0: episodes [0, B), one row per episode and law
    part-000001.parquet      batch 1: episodes [B, 2 B) ...

A partition is written to a temporary file in the same directory and moved into place with
``os.replace``: a campaign killed mid-write leaves either the whole partition or none (and a
``.tmp`` file that :func:`done_batches` ignores and a resume removes). ``--resume`` runs only the
batches whose partition is missing, with the batch size of the manifest, so the table it ends
with is the one an uninterrupted run writes (:func:`read_table` sorts by episode and law).
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

MANIFEST = "campaign.json"
_PART = re.compile(r"^part-(\d{6})\.parquet$")


def part_name(batch: int) -> str:
    """The file name of batch ``batch``'s partition."""
    return f"part-{batch:06d}.parquet"


def write_json_atomic(path: Path, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary file and ``os.replace``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, indent=2, sort_keys=True)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_partition(out_dir: Path, batch: int, rows: list[dict]) -> Path:
    """Write ``rows`` as batch ``batch``'s partition, atomically; return its path."""
    out_dir = Path(out_dir)
    table = pa.Table.from_pylist(rows)
    final = out_dir / part_name(batch)
    fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=f".{final.name}.", suffix=".tmp")
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, final)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return final


def done_batches(out_dir: Path) -> set[int]:
    """The batches whose partition is in ``out_dir``."""
    out = set()
    for p in Path(out_dir).iterdir():
        m = _PART.match(p.name)
        if m:
            out.add(int(m.group(1)))
    return out


def remove_temporaries(out_dir: Path) -> int:
    """Remove what a killed write left behind (``.*.tmp``); return how many."""
    n = 0
    for p in Path(out_dir).glob(".*.tmp"):
        p.unlink(missing_ok=True)
        n += 1
    return n


def read_manifest(out_dir: Path) -> dict | None:
    """The manifest of ``out_dir``, or None if there is none."""
    p = Path(out_dir) / MANIFEST
    if not p.is_file():
        return None
    return json.loads(p.read_text())


def read_table(out_dir: Path) -> pa.Table:
    """Every partition of ``out_dir`` as one table, sorted by episode, then law in the
    manifest's law order."""
    out_dir = Path(out_dir)
    parts = sorted(out_dir / part_name(b) for b in done_batches(out_dir))
    if not parts:
        raise FileNotFoundError(f"{out_dir}: no partitions (part-*.parquet)")
    table = pa.concat_tables([pq.read_table(p) for p in parts])
    man = read_manifest(out_dir) or {}
    order = {k: i for i, k in enumerate(man.get("laws", []))}
    law_rank = pa.array([order.get(k, len(order)) for k in table.column("law").to_pylist()])
    table = table.append_column("_law_rank", law_rank)
    table = table.sort_by([("episode", "ascending"), ("_law_rank", "ascending")])
    return table.drop_columns(["_law_rank"])
