"""A campaign's results on disk: one Parquet file per batch in ``episodes/``, and a manifest.

Layout of the output directory::

    campaign.json                     the manifest: the spec, the episode count, the batch size
    episodes/part-000000.parquet      batch 0: episodes [0, B), one row per episode and law
    episodes/part-000001.parquet      batch 1: episodes [B, 2 B) ...
    *.png, worst/                     what ``mavaug campaign report`` writes

``episodes/`` holds the partitions and nothing else a reader would take for one, so
``pandas.read_parquet(DIR / "episodes")`` and ``pyarrow.dataset.dataset(DIR / "episodes")`` read
the whole table (the temporary files of a write start with a dot, which both skip).

A partition is written to a temporary file in ``episodes/`` and moved into place with
``os.replace``: a campaign killed mid-write leaves either the whole partition or none (and a
``.tmp`` file that :func:`done_batches` ignores and a resume removes). Every data page carries
a CRC (``write_page_checksum``) and the whole file's SHA-256 is written beside it (a dot file,
``.part-000000.parquet.sha256``), both checked when a partition is read
(:func:`check_partition`), so a partition that was truncated, emptied or had a bit flipped is
found: a resume reruns its batch,
a report names it. ``--resume`` runs only the batches whose partition is missing or damaged, with
the batch size of the manifest, so the table it ends with is the one an uninterrupted run writes
(:func:`read_table` sorts by episode and law).

An output directory of the earlier layout (the partitions beside ``campaign.json``, and the
columns before the indicators against the desired response) is refused in one line by
``--resume`` and by the report (:func:`check_layout`): run it again into a new ``--out``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

MANIFEST = "campaign.json"
#: the folder of the partitions, inside the output directory
EPISODES = "episodes"
_PART = re.compile(r"^part-(\d{6})\.parquet$")
#: the manifest's keys
MANIFEST_KEYS = ("spec", "episodes", "laws", "batch_episodes")


class CampaignError(ValueError):
    """A campaign cannot start or be read (an output directory in the way, a manifest that
    differs or is damaged, a damaged partition): one line naming the file."""


def part_name(batch: int) -> str:
    """The file name of batch ``batch``'s partition.

    Parameters
    ----------
    batch : int
        The batch's number, from 0.

    Returns
    -------
    str
        ``part-NNNNNN.parquet``.
    """
    return f"part-{batch:06d}.parquet"


def episodes_dir(out_dir: Path) -> Path:
    """The folder of the partitions of ``out_dir``.

    Parameters
    ----------
    out_dir : Path
        The campaign's directory.

    Returns
    -------
    Path
        ``out_dir/episodes``.
    """
    return Path(out_dir) / EPISODES


def part_path(out_dir: Path, batch: int) -> Path:
    """The path of batch ``batch``'s partition in ``out_dir``.

    Parameters
    ----------
    out_dir : Path
        The campaign's directory.
    batch : int
        The batch's number, from 0.

    Returns
    -------
    Path
        The partition's path (it may not exist yet).
    """
    return episodes_dir(out_dir) / part_name(batch)


def write_json_atomic(path: Path, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary file and ``os.replace``.

    Parameters
    ----------
    path : Path
        The file to write.
    data : dict
        Plain JSON types; written indented, keys sorted.
    """
    _write_text_atomic(Path(path), json.dumps(data, indent=2, sort_keys=True))


def digest_path(part: Path) -> Path:
    """The file beside partition ``part`` holding its SHA-256 (a dot file: readers skip it).

    Parameters
    ----------
    part : Path
        A partition's path.

    Returns
    -------
    Path
        ``.<name>.sha256`` beside it.
    """
    part = Path(part)
    return part.with_name(f".{part.name}.sha256")


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _write_text_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_partition(out_dir: Path, batch: int, rows: list[dict]) -> Path:
    """Write ``rows`` as batch ``batch``'s partition, atomically, its SHA-256 beside it first
    (:func:`digest_path`); return its path.

    Parameters
    ----------
    out_dir : Path
        The campaign's directory.
    batch : int
        The batch's number, from 0.
    rows : list of dict
        One row per law and episode, the same keys in each.

    Returns
    -------
    Path
        The partition's path.
    """
    table = pa.Table.from_pylist(rows)
    final = part_path(out_dir, batch)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=final.parent, prefix=f".{final.name}.", suffix=".tmp")
    os.close(fd)
    try:
        pq.write_table(table, tmp, write_page_checksum=True)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        _write_text_atomic(digest_path(final), _sha256(tmp) + "\n")
        os.replace(tmp, final)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return final


def _read(path: Path) -> pa.Table:
    return pq.read_table(path, page_checksum_verification=True)


def check_partition(path: Path, rows: int | None = None) -> str | None:
    """Why the partition at ``path`` is damaged, or None if it is whole: its SHA-256 is the one
    written beside it (this covers the footer, which the pages' CRCs do not), its footer reads,
    every page's CRC matches, and it holds ``rows`` rows (when given).

    Parameters
    ----------
    path : Path
        A partition's path.
    rows : int, optional
        The rows the manifest says it holds.

    Returns
    -------
    str or None
        One phrase on what is wrong, or None.
    """
    dig = digest_path(path)
    try:
        want = dig.read_text().strip()
    except OSError:
        want = None
    try:
        meta = pq.ParquetFile(path).metadata
        n = _read(path).num_rows
    except Exception as exc:    # noqa: BLE001 - any failure to read it: damaged, named
        return " ".join(str(exc).split())[:160] or type(exc).__name__
    if n != meta.num_rows:
        return f"{n} rows read, {meta.num_rows} in its footer"
    if want is None:
        return f"no checksum ({dig.name} missing)"
    if _sha256(path) != want:
        return f"its SHA-256 is not the one in {dig.name}"
    if rows is not None and n != rows:
        return f"{n} rows, expected {rows}"
    return None


def done_batches(out_dir: Path) -> set[int]:
    """The batches whose partition file is in ``out_dir`` (whole or not).

    Parameters
    ----------
    out_dir : Path
        The campaign's directory.

    Returns
    -------
    set of int
        The batches' numbers.
    """
    d = episodes_dir(out_dir)
    if not d.is_dir():
        return set()
    out = set()
    for p in d.iterdir():
        m = _PART.match(p.name)
        if m:
            out.add(int(m.group(1)))
    return out


def old_layout(out_dir: Path) -> list[Path]:
    """Partitions of the earlier layout (beside the manifest) in ``out_dir``.

    Parameters
    ----------
    out_dir : Path
        The campaign's directory.

    Returns
    -------
    list of Path
        Their paths, sorted (empty for the current layout).
    """
    d = Path(out_dir)
    return sorted(p for p in d.iterdir() if _PART.match(p.name)) if d.is_dir() else []


def check_layout(out_dir: Path) -> None:
    """Refuse, in one line, an output directory of the earlier layout.

    Parameters
    ----------
    out_dir : Path
        The campaign's directory.

    Raises
    ------
    CampaignError
        ``out_dir`` holds partitions of the earlier layout.
    """
    old = old_layout(out_dir)
    if old:
        raise CampaignError(f"{out_dir}: a campaign of the earlier layout ({len(old)} "
                            f"partition(s) such as {old[0].name} beside {MANIFEST}, without the "
                            "columns measured against the desired response); allowed: run it "
                            "again into a new --out")


def remove_temporaries(out_dir: Path) -> int:
    """Remove what a killed write left behind (``.*.tmp``); return how many.

    Parameters
    ----------
    out_dir : Path
        The campaign's directory.

    Returns
    -------
    int
        The files removed.
    """
    n = 0
    for d in (Path(out_dir), episodes_dir(out_dir)):
        if d.is_dir():
            for p in d.glob(".*.tmp"):
                p.unlink(missing_ok=True)
                n += 1
    return n


def read_manifest(out_dir: Path) -> dict | None:
    """The manifest of ``out_dir``, or None if there is none.

    Parameters
    ----------
    out_dir : Path
        The campaign's directory.

    Returns
    -------
    dict or None
        The manifest's keys (:data:`MANIFEST_KEYS` among them).

    Raises
    ------
    CampaignError
        One line when the manifest is damaged (not JSON, or a key missing).
    """
    p = Path(out_dir) / MANIFEST
    if not p.is_file():
        return None
    try:
        man = json.loads(p.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CampaignError(f"{p}: damaged manifest (not JSON: {exc}); allowed: the file "
                            "mavaug campaign wrote (run the campaign again into a new --out)"
                            ) from None
    missing = [k for k in MANIFEST_KEYS if not isinstance(man, dict) or k not in man]
    if missing:
        raise CampaignError(f"{p}: damaged manifest (no {', '.join(missing)}); allowed: the "
                            "file mavaug campaign wrote (run the campaign again into a new --out)")
    return man


def expected_rows(man: dict) -> dict[int, int]:
    """Rows each batch's partition holds, from the manifest: episodes x laws.

    Parameters
    ----------
    man : dict
        The manifest (its ``batch_episodes``, ``episodes`` and ``laws``).

    Returns
    -------
    dict of int to int
        Batch number -> its rows.
    """
    b, n, laws = int(man["batch_episodes"]), int(man["episodes"]), len(man["laws"])
    return {i: (min(lo + b, n) - lo) * laws for i, lo in enumerate(range(0, n, b))}


def read_table(out_dir: Path) -> pa.Table:
    """Every partition of ``out_dir`` as one table, sorted by episode, then law in the
    manifest's law order; each partition checked (:func:`check_partition`) against the
    manifest's row count.

    Parameters
    ----------
    out_dir : Path
        The campaign's directory.

    Returns
    -------
    pyarrow.Table
        One row per law and episode (the columns of docs/CAMPAIGNS.md).

    Raises
    ------
    CampaignError
        One line naming a damaged partition or manifest, or the earlier layout.
    FileNotFoundError
        No partitions.
    """
    out_dir = Path(out_dir)
    check_layout(out_dir)
    man = read_manifest(out_dir) or {}
    want = expected_rows(man) if man else {}
    batches = sorted(done_batches(out_dir))
    if not batches:
        raise FileNotFoundError(f"{episodes_dir(out_dir)}: no partitions (part-*.parquet)")
    tables = []
    for b in batches:
        p = part_path(out_dir, b)
        if man and b not in want:
            raise CampaignError(f"{p}: batch {b} is not in the campaign ({len(want)} batches); "
                                "allowed: the partitions mavaug campaign wrote")
        why = check_partition(p, want.get(b))
        if why:
            raise CampaignError(f"{p}: damaged partition ({why}); allowed: rerun its batch with "
                                f"mavaug campaign SPEC --out {out_dir} --resume")
        tables.append(_read(p))
    table = pa.concat_tables(tables, promote_options="default")
    order = {k: i for i, k in enumerate(man.get("laws", []))}
    law_rank = pa.array([order.get(k, len(order)) for k in table.column("law").to_pylist()])
    table = table.append_column("_law_rank", law_rank)
    table = table.sort_by([("episode", "ascending"), ("_law_rank", "ascending")])
    return table.drop_columns(["_law_rank"])


def missing_batches(out_dir: Path) -> list[int]:
    """Batches of the manifest with no partition yet.

    Parameters
    ----------
    out_dir : Path
        The campaign's directory.

    Returns
    -------
    list of int
        The batches' numbers, sorted (empty without a manifest).

    Raises
    ------
    CampaignError
        The manifest is damaged.
    """
    man = read_manifest(out_dir)
    if not man:
        return []
    return sorted(set(expected_rows(man)) - done_batches(out_dir))
