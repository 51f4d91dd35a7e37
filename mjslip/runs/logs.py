"""Log files: Parquet tables with mjslip metadata, JSON documents, and output-path checks.

A log's Parquet schema metadata holds one JSON object under the key
``mjslip``; its ``schema`` entry names the log layout
(``mjslip.sim.layout.LOG_SCHEMA``).
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mjslip.errors import UserError
from mjslip.sim.layout import LOG_SCHEMA


def write_parquet(path: Path, columns: dict[str, np.ndarray], metadata: dict) -> None:
    """A log table; ``metadata`` (JSON-able) is stored with the schema version added."""
    table = pa.table({k: pa.array(np.asarray(v)) for k, v in columns.items()})
    meta = {"schema": LOG_SCHEMA, **metadata}
    table = table.replace_schema_metadata({"mjslip": json.dumps(meta, default=jsonable)})
    pq.write_table(table, path)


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
    try:
        probe = tempfile.mkdtemp(prefix=".mjslip-probe.", dir=ancestor)
    except OSError as exc:
        raise UserError(f"--out {out_dir}: cannot write in {ancestor} ({exc.strerror})") from None
    shutil.rmtree(probe, ignore_errors=True)
