"""Log files: Parquet tables with mjslip metadata, JSON documents, and output-path checks.

A log's Parquet schema metadata holds one JSON object under the key
``mjslip``; its ``schema`` entry names the log layout
(``mjslip.sim.layout.LOG_SCHEMA``) and ``payload_sha256`` the checksum of
its data (``payload_sha256``): a file can be checked on its own, without the
manifest that lists it.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mjslip.errors import UserError
from mjslip.sim.layout import LOG_SCHEMA


def payload_sha256(table: pa.Table) -> str:
    """SHA-256 of a table's data: each column's name, type and values, in column order.

    Independent of the Parquet encoding, so the same table read back gives the same digest.
    """
    digest = hashlib.sha256()
    for name, column in zip(table.column_names, table.columns):
        values = np.ascontiguousarray(column.to_numpy(zero_copy_only=False))
        digest.update(f"{name}\0{column.type}\0{values.shape[0]}\0".encode())
        digest.update(values.tobytes() if values.dtype != object else
                      json.dumps(values.tolist(), default=jsonable).encode())
    return digest.hexdigest()


def write_parquet(path, columns: dict[str, np.ndarray], metadata: dict) -> None:
    """A log table into ``path`` (a file path or a pyarrow output stream); ``metadata``
    (JSON-able) is stored with the schema version and the payload checksum added."""
    table = pa.table({k: pa.array(np.asarray(v)) for k, v in columns.items()})
    meta = {"schema": LOG_SCHEMA, **metadata, "payload_sha256": payload_sha256(table)}
    table = table.replace_schema_metadata({"mjslip": json.dumps(meta, default=jsonable)})
    pq.write_table(table, path)


def payload_intact(path: Path) -> bool | None:
    """Whether a log file's data matches the checksum in its own metadata (False also for
    a file that cannot be read as Parquet; None: a readable file with no checksum)."""
    try:
        expected = parquet_metadata(path).get("payload_sha256")
        if expected is None:
            return None
        return payload_sha256(pq.read_table(path)) == expected
    except (OSError, ValueError, pa.ArrowException):
        return False


def parquet_metadata(path: Path) -> dict:
    """The ``mjslip`` metadata object of a log file ({} if it has none)."""
    raw = (pq.read_schema(path).metadata or {}).get(b"mjslip")
    return json.loads(raw) if raw else {}


def read_parquet(path: Path) -> dict[str, np.ndarray]:
    table = pq.read_table(path)
    return {name: table.column(name).to_numpy() for name in table.column_names}


def write_json(path: Path, obj) -> None:
    path.write_text(json.dumps(obj, indent=2, sort_keys=False, default=jsonable) + "\n")


def jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def check_out_dir(out_dir) -> None:
    """Refuse an --out that is empty text, exists and is not empty, or cannot be created (a
    probe directory is made and removed in its nearest existing ancestor, before anything is
    simulated)."""
    if str(out_dir).strip() == "":
        raise UserError("--out '': an empty path; name a directory (or leave --out out for "
                        "the default under runs/)")
    out_dir = Path(out_dir)
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise UserError(f"--out {out_dir}: exists and is not an empty directory; "
                        "choose a new directory (nothing is overwritten)")
    ancestor = out_dir.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise UserError(f"--out {out_dir}: {ancestor} is a file, so the directory cannot be "
                        "created")
    check_writable(ancestor, f"--out {out_dir}")


def check_writable(directory: Path, what: str) -> None:
    """Refuse a directory nothing can be written in (a probe directory made and removed),
    before anything is simulated; ``what`` names the option in the message."""
    try:
        probe = tempfile.mkdtemp(prefix=".mjslip-probe.", dir=directory)
    except OSError as exc:
        raise UserError(f"{what}: cannot write in {directory} ({exc.strerror})") from None
    shutil.rmtree(probe, ignore_errors=True)
