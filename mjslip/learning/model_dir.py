"""A trained estimator on disk: a directory with ``weights.npz`` and ``model.json``.

    DIR/weights.npz   the learned arrays (float64), numpy's zip of .npy files
    DIR/model.json    {"schema": "mjslip-model/1", "estimator": NAME,
                       "inputs": [...], "outputs": [...], "units": {...},
                       "weights_sha256": HEX, "arrays": {name: shape},
                       "state": {...the estimator's own metadata...},
                       "training": {...}, "metrics": {...}}

``model.json`` is the record ``ModelRecord`` (``mjslip.schema``): written by
``schema.to_json`` and checked by ``schema.build``, so a key of the wrong kind,
or one this version does not know, is refused by name.

Loading never unpickles: the JSON is parsed as JSON, the arrays are read
with ``allow_pickle=False``, and the weights file must match the SHA-256 and
the shapes the JSON records, so a truncated, edited or swapped file is
refused before the estimator sees it. Every refusal is one ``UserError``
(the CLI's exit 2) naming the directory and what is wrong. Writing goes
through ``mjslip.atomic``: a model directory is complete or absent.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import zipfile
from pathlib import Path

import numpy as np

from mjslip.errors import UserError
from mjslip import atomic, jsonio, schema
from mjslip.schema import REQUIRED, field

SCHEMA = "mjslip-model/1"
WEIGHTS, META = "weights.npz", "model.json"


@dataclasses.dataclass(frozen=True, kw_only=True)
class ModelRecord:
    """What ``model.json`` holds (the module doc)."""

    schema: str = field(REQUIRED, "the format", choices=(SCHEMA,))
    estimator: str = field(REQUIRED, "the estimator, or the controller model, it is for")
    inputs: tuple[str, ...] = field(REQUIRED, "the input columns, in order", items=str)
    outputs: tuple[str, ...] = field(REQUIRED, "the output columns, in order", items=str)
    units: dict = field({}, "each column's unit")
    control_dt_s: float | None = field(None, "the control period it was trained at, s",
                                       low=0, high=10)
    car: dict | None = field(None, "the car it was trained for (``estimators.car_of``)")
    state: dict = field({}, "the model's own settings")
    training: dict = field({}, "how it was trained")
    metrics: dict = field({}, "how well it did")
    weights_sha256: str = field(REQUIRED, "SHA-256 of weights.npz")
    arrays: dict = field(REQUIRED, "each array's shape")


def is_model_dir(path: str | Path) -> bool:
    return (Path(path) / META).is_file()


def write(out_dir: str | Path, meta: dict, arrays: dict[str, np.ndarray],
          replace: bool = False) -> Path:
    """Write a model directory (``meta`` without the schema and checksum fields);
    ``replace``: an existing model directory there is replaced (anything else is refused)."""
    buffer = io.BytesIO()
    arrays = {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in arrays.items()}
    np.savez(buffer, **arrays)
    blob = buffer.getvalue()
    try:
        record = schema.to_json(schema.build(ModelRecord, {
            "schema": SCHEMA, **meta, "weights_sha256": hashlib.sha256(blob).hexdigest(),
            "arrays": {k: list(v.shape) for k, v in arrays.items()}}, where="model record"),
            skip_defaults=True)
    except UserError as exc:  # the caller's metadata: a bug, not the user's input
        raise ValueError(str(exc)) from None
    out_dir = Path(out_dir)
    check_writable(out_dir, replace)

    def fill(tmp: Path) -> None:
        (tmp / WEIGHTS).write_bytes(blob)
        jsonio.write(tmp / META, record, indent=1)

    return atomic.write(out_dir, fill, directory=True, replace=replace)


def check_writable(out_dir: Path, replace: bool = False) -> None:
    """Refuse a model directory's destination that is a file or a non-empty directory (with
    ``replace``, other than a model directory), before anything is computed for it."""
    out_dir = Path(out_dir)
    if not out_dir.exists() or (out_dir.is_dir() and not any(out_dir.iterdir())):
        return
    if replace and is_model_dir(out_dir):
        return
    raise UserError(f"{out_dir}: exists and is not an empty directory"
                    f"{' nor a model directory' if replace else ''}; a model is written "
                    "into a new one")


def read(model_dir: str | Path) -> tuple[dict, dict[str, np.ndarray]]:
    """(metadata, arrays) of a model directory, checked; UserError if anything is off."""
    model_dir = Path(model_dir)
    where = f"model {model_dir}"
    try:
        meta = json.loads((model_dir / META).read_text())
    except OSError as exc:
        raise UserError(f"{where}: cannot read {META} ({exc.strerror})") from None
    except ValueError as exc:
        raise UserError(f"{where}: {META} is not valid JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("schema") != SCHEMA:
        found = meta.get("schema") if isinstance(meta, dict) else type(meta).__name__
        raise UserError(f"{where}: schema {found!r} is not {SCHEMA!r} (a model from another "
                        "mjslip version, or not a model); retrain it with this version")
    schema.build(ModelRecord, meta, where=f"{where}: {META}")
    try:
        blob = (model_dir / WEIGHTS).read_bytes()
    except OSError as exc:
        raise UserError(f"{where}: cannot read {WEIGHTS} ({exc.strerror})") from None
    if hashlib.sha256(blob).hexdigest() != meta["weights_sha256"]:
        raise UserError(f"{where}: {WEIGHTS} does not match the checksum in {META} (truncated "
                        "or changed); retrain or copy the model again")
    try:
        with np.load(io.BytesIO(blob), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (ValueError, OSError, zipfile.BadZipFile) as exc:
        raise UserError(f"{where}: {WEIGHTS} is not a readable .npz ({exc})") from None
    shapes = {k: list(v.shape) for k, v in arrays.items()}
    if shapes != meta["arrays"]:
        raise UserError(f"{where}: arrays {shapes} differ from those {META} lists "
                        f"{meta['arrays']}")
    bad = [k for k, v in arrays.items() if v.dtype != np.float64 or not np.isfinite(v).all()]
    if bad:
        raise UserError(f"{where}: arrays {bad} are not finite float64")
    return meta, arrays
