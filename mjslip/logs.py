"""Run directories: log.parquet, summary.json and plots, written atomically.

Everything is written into a hidden temporary directory beside the target
and renamed into place at the end, so an interrupted or failed run leaves
no half-written run directory.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mjslip.errors import UserError


def write_parquet(path: Path, columns: dict[str, np.ndarray], metadata: dict | None = None) -> None:
    table = pa.table({k: pa.array(np.asarray(v)) for k, v in columns.items()})
    if metadata:
        table = table.replace_schema_metadata({"mjslip": json.dumps(metadata)})
    pq.write_table(table, path)


def read_parquet(path: Path) -> dict[str, np.ndarray]:
    table = pq.read_table(path)
    return {name: table.column(name).to_numpy() for name in table.column_names}


def write_json(path: Path, obj) -> None:
    path.write_text(json.dumps(obj, indent=2, sort_keys=False, default=_jsonable) + "\n")


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def check_out_dir(out_dir: Path) -> None:
    """Refuse an --out that exists and is not empty, or that cannot be created."""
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


def write_run_dir(out_dir: Path, write) -> Path:
    """Call write(tmp_dir) and move the result to out_dir atomically."""
    out_dir = Path(out_dir)
    check_out_dir(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        write(tmp)
        if out_dir.exists():
            out_dir.rmdir()  # empty, checked above
        os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_dir
