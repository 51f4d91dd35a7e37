"""Compiled hot path: numba, and MuJoCo's C step functions callable from it.

The physics step loop (``mj_step1``, tyre model, ``mj_step2``) runs in one
numba-compiled function per control tick, calling libmujoco directly, so no
Python runs per physics step. ``njit`` caches compiled code on disk.
"""

from __future__ import annotations

import glob
import os

import llvmlite.binding
import mujoco
import numba
from numba import types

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
