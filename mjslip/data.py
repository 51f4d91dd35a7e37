"""Sweep datasets: read what ``mjslip sweep`` wrote.

A sweep directory holds ``manifest.json`` and ``episodes/*.parquet`` (one
file per episode, the columns of ``Episode.as_dict()``; see
``mjslip.sweep``). ``load(DIR)`` returns every episode whose status is "ok"
as one ``pyarrow.Table`` (call ``.to_pandas()`` on it if pandas is
installed; mjslip itself does not need pandas), with five metadata columns
in front of the log columns:

    episode    str      the episode id (also the file's stem)
    scenario   str      scenario name
    speed_kmh  float64  grid speed
    mu         float64  grid road friction
    seed       int64    noise seed

Each file's SHA-256 is checked against the manifest before it is read; a
missing or changed file raises ``UserError`` naming it. Episodes with status
"error" have no file and are left out (``manifest(DIR)`` lists them).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from mjslip.errors import UserError

MANIFEST = "manifest.json"
MANIFEST_FORMAT = "mjslip-sweep/1"
META_COLUMNS = ("episode", "scenario", "speed_kmh", "mu", "seed")


def sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def manifest(out_dir: str | Path) -> dict:
    """The parsed ``manifest.json`` of a sweep directory.

    ``{"format": "mjslip-sweep/1", "episodes": [entry, ...]}``; an entry has
    ``id``, ``scenario``, ``source``, ``parameters`` (``speed_kmh``, ``mu``,
    ``seed``, ``sets``), ``status`` ("ok" | "error"), ``error`` (message or
    None), ``metrics`` (None on error), ``file`` (relative to the directory;
    None on error), ``sha256``, ``ticks``, ``wall_time_s`` and
    ``sim_time_s``.
    """
    path = Path(out_dir) / MANIFEST
    if not path.is_file():
        raise UserError(f"{path}: no such file; {out_dir} is not a sweep directory")
    try:
        obj = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: not valid JSON: {exc}") from None
    if (not isinstance(obj, dict) or obj.get("format") != MANIFEST_FORMAT
            or not isinstance(obj.get("episodes"), list)):
        raise UserError(f"{path}: not an mjslip sweep manifest (expected format "
                        f"{MANIFEST_FORMAT!r} and an 'episodes' list)")
    return obj


def verified_path(out_dir: Path, entry: dict) -> Path:
    """The entry's file, after checking that it exists and matches its checksum."""
    path = Path(out_dir) / entry["file"]
    if not path.is_file():
        raise UserError(f"{path}: missing (listed in {Path(out_dir) / MANIFEST}); "
                        "rerun the sweep to recompute it")
    actual = sha256_file(path)
    if actual != entry["sha256"]:
        raise UserError(f"{path}: checksum mismatch (sha256 {actual[:12]}..., manifest says "
                        f"{entry['sha256'][:12]}...); the file was changed after the sweep "
                        "wrote it; rerun the sweep to recompute it")
    return path


def load(out_dir: str | Path, columns: list[str] | None = None) -> pa.Table:
    """All "ok" episodes of a sweep as one ``pyarrow.Table`` (see the module doc).

    ``columns`` picks log columns to read (the metadata columns always come
    first); by default all. Rows keep each episode's tick order; episodes
    come in manifest order. An empty sweep gives a table with no rows.
    """
    out_dir = Path(out_dir)
    tables = []
    for entry in manifest(out_dir)["episodes"]:
        if entry.get("status") != "ok":
            continue
        path = verified_path(out_dir, entry)
        table = pq.read_table(path, columns=columns)
        n = table.num_rows
        p = entry["parameters"]
        meta = {
            "episode": pa.repeat(pa.scalar(entry["id"], pa.string()), n),
            "scenario": pa.repeat(pa.scalar(entry["scenario"], pa.string()), n),
            "speed_kmh": pa.repeat(pa.scalar(float(p["speed_kmh"]), pa.float64()), n),
            "mu": pa.repeat(pa.scalar(float(p["mu"]), pa.float64()), n),
            "seed": pa.repeat(pa.scalar(int(p["seed"]), pa.int64()), n),
        }
        tables.append(pa.table({**meta, **{c: table.column(c) for c in table.column_names}}))
    if not tables:
        schema = pa.schema([("episode", pa.string()), ("scenario", pa.string()),
                            ("speed_kmh", pa.float64()), ("mu", pa.float64()),
                            ("seed", pa.int64())])
        return schema.empty_table()
    # Episodes written by different versions may differ in columns: missing
    # ones are filled with nulls rather than refused.
    return pa.concat_tables(tables, promote_options="default")
