"""Compiled hot path: numba, and MuJoCo's C step functions callable from it.

The physics step loop (``mj_step1``, tyre model, ``mj_step2``) runs in one
numba-compiled function per control tick, calling libmujoco directly, so no
Python runs per physics step. ``njit`` caches compiled code on disk.

numba checks a cached function only against its own file, not the files of
the functions it inlines (``car.py``'s loop calls ``tyre.py``). So the cache
lives in a directory keyed by a hash of all of mjslip's sources: any edit
starts a fresh cache (``~/.cache/mjslip/numba/<hash>``, or NUMBA_CACHE_DIR
when the user sets it).
"""

from __future__ import annotations

import glob
import hashlib
import os
from pathlib import Path


def _cache_dir() -> str:
    digest = hashlib.sha256()
    for source in sorted(Path(__file__).resolve().parent.glob("*.py")):
        digest.update(source.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(base / "mjslip" / "numba" / digest.hexdigest()[:16])


_USER_CACHE = "NUMBA_CACHE_DIR" in os.environ
if not _USER_CACHE:
    os.environ["NUMBA_CACHE_DIR"] = _cache_dir()

import llvmlite.binding  # noqa: E402
import mujoco  # noqa: E402
import numba  # noqa: E402
from numba import types  # noqa: E402

if not _USER_CACHE:  # numba may have been imported (and read its config) before us
    numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]

njit = numba.njit(cache=True)


def _load_libmujoco() -> None:
    folder = os.path.dirname(mujoco.__file__)
    found = sorted(glob.glob(os.path.join(folder, "libmujoco.so*"))
                   + glob.glob(os.path.join(folder, "libmujoco*.dylib"))
                   + glob.glob(os.path.join(folder, "mujoco*.dll")))
    if not found:
        raise ImportError(f"libmujoco not found in {folder}")
    llvmlite.binding.load_library_permanently(found[0])


_load_libmujoco()
_model_data = types.void(types.voidptr, types.voidptr)
mj_step1 = types.ExternalFunction("mj_step1", _model_data)
mj_step2 = types.ExternalFunction("mj_step2", _model_data)
