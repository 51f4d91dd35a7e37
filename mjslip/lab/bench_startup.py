"""Start-up figures of ``mjslip bench``: what a command costs before and around its work.

Each figure is the wall time of a child process running the command line as a user
types it (``python -m mjslip.cli ...``, the console script's entry point):

- ``startup_s``: ``mjslip run straight --set duration_s=1 --no-plots`` with the compiled
  code already cached (one untimed run first fills the cache): imports, world building,
  cache loading, 1 s of simulation, writing the run directory. Median of ``repeats``.
- ``startup_plots_s``: the same run with its three plots (matplotlib's import and drawing).
- ``refusal_s``: a bad argument refused (``mjslip run`` of an unknown scenario, exit 2).
- ``first_run_s``: the ``startup_s`` command in a child whose numba cache is an empty
  temporary directory (``NUMBA_CACHE_DIR``): the first run after an install, compiling
  the physics loop and the tick functions. Measured once (it is long).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mjslip.errors import UserError

RUN = ["run", "straight", "--set", "duration_s=1", "--no-plots"]
REFUSED = ["run", "no-such-scenario"]


def _timed(args: list[str], env: dict | None = None, expect: int = 0) -> float:
    """Wall seconds of ``mjslip ARGS`` in a child process that must exit with ``expect``."""
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "mjslip.cli", *args], capture_output=True,
                          text=True, env=env)
    wall = time.perf_counter() - start
    if proc.returncode != expect:
        raise UserError(f"bench: `mjslip {' '.join(args)}` exited {proc.returncode} "
                        f"(expected {expect}): "
                        + (proc.stderr.strip().splitlines() or ["no output"])[-1])
    return wall


def startup(repeats: int = 5) -> dict:
    """The start-up figures of the module doc (medians over ``repeats`` runs)."""
    with tempfile.TemporaryDirectory(prefix="mjslip-bench-startup-") as tmp:
        out = Path(tmp)
        _timed(RUN + ["--out", str(out / "warm-up")])  # fills the cache, untimed
        warm = [_timed(RUN + ["--out", str(out / f"run{i}")]) for i in range(repeats)]
        plots = [_timed(RUN[:-1] + ["--out", str(out / f"plots{i}")]) for i in range(repeats)]
        refused = [_timed(REFUSED, expect=2) for _ in range(repeats)]
        env = dict(os.environ, NUMBA_CACHE_DIR=str(out / "empty-cache"))
        first = _timed(RUN + ["--out", str(out / "first")], env=env)
    return {"startup_s": round(statistics.median(warm), 3),
            "startup_s_all": [round(t, 3) for t in warm],
            "startup_plots_s": round(statistics.median(plots), 3),
            "refusal_s": round(statistics.median(refused), 3),
            "first_run_s": round(first, 2)}
