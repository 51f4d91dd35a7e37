"""Fault injection for the sweep tests: run mjslip's command line and SIGKILL it at a named
point (test-suite only; the product has no hooks for it).

    python tests/faults.py POINT N mjslip-arguments...

The process kills itself with SIGKILL on the N-th call of POINT's function, before the call
does anything: exactly what a power cut or the OOM killer does there.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys

POINTS = {
    # The sweep's parent, right before it writes the manifest (the first call: after it took
    # the lock, before the directory is marked as a sweep).
    "manifest-save": ("mjslip.runs.sweep.manifest", "Manifest", "save"),
    # An episode's Parquet file, right before it is written to its temporary name.
    "episode-write": ("mjslip.runs.logs", None, "write_parquet"),
}


def arm(point: str, nth: int) -> None:
    module_name, class_name, name = POINTS[point]
    owner = importlib.import_module(module_name)
    if class_name:
        owner = getattr(owner, class_name)
    real = getattr(owner, name)
    calls = [0]

    def wrapper(*args, **kwargs):
        calls[0] += 1
        if calls[0] == nth:
            sys.stderr.flush()
            os.kill(os.getpid(), signal.SIGKILL)
        return real(*args, **kwargs)

    setattr(owner, name, wrapper)


def command(point: str, nth: int, *args: str) -> list[str]:
    """The argv that runs ``mjslip ARGS`` with the fault armed."""
    return [sys.executable, os.path.abspath(__file__), point, str(nth), *args]


if __name__ == "__main__":
    arm(sys.argv[1], int(sys.argv[2]))
    from mjslip import cli
    sys.exit(cli.main(sys.argv[3:]))
