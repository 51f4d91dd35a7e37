"""Strict JSON out: every JSON file and ``--json`` output of mjslip is written by ``dumps``.

JSON has no NaN or infinity; Python's ``json`` writes them as bare ``NaN`` and
``Infinity`` unless told not to, which strict parsers reject. ``dumps`` turns
every non-finite float (Python's or numpy's, also inside arrays) into
``null``, numpy scalars and arrays into numbers and lists, and then refuses
anything else that is not JSON (``allow_nan=False`` guards the rule).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np


def plain(obj):
    """A copy of ``obj`` with only JSON types: non-finite floats as None, numpy as Python."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {key: plain(value) for key, value in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(value) for value in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, np.generic):
        return plain(obj.item())
    return obj


def dumps(obj, **kwargs) -> str:
    """``json.dumps`` of ``plain(obj)``, strict (keyword arguments as ``json.dumps``'s)."""
    return json.dumps(plain(obj), allow_nan=False, **kwargs)


def write(path: str | Path, obj, indent: int | None = 2) -> None:
    """``obj`` as a strict JSON file (with a final newline)."""
    Path(path).write_text(dumps(obj, indent=indent) + "\n")
