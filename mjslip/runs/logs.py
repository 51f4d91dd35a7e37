"""Log files: Parquet tables with mjslip metadata.

A log's Parquet schema metadata holds one JSON object under the key
``mjslip``; its ``schema`` entry names the log layout
(``mjslip.sim.layout.LOG_SCHEMA``) and ``payload_sha256`` the checksum of
its data (``payload_sha256``): a file can be checked on its own, without the
manifest that lists it.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mjslip import jsonio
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
                      jsonio.dumps(values.tolist()).encode())
    return digest.hexdigest()


def write_parquet(path, columns: dict[str, np.ndarray], metadata: dict) -> None:
    """A log table into ``path`` (a file path or a pyarrow output stream); ``metadata``
    (JSON-able) is stored with the schema version and the payload checksum added."""
    table = pa.table({k: pa.array(np.asarray(v)) for k, v in columns.items()})
    meta = {"schema": LOG_SCHEMA, **metadata, "payload_sha256": payload_sha256(table)}
    table = table.replace_schema_metadata({"mjslip": jsonio.dumps(meta)})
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
