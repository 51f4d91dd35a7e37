"""What a command loads before it works: heavy imports only where they are used, compiled
code taken from the cache in every process, and the first run saying once that it
compiles. (The start-up times themselves are measured by ``mjslip bench``: ``startup_s``,
``refusal_s``, ``first_run_s``.)"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

HEAVY = ("mujoco", "numba", "matplotlib", "scipy", "scipy.linalg", "torch", "pyarrow",
         "clarabel")


# One fresh interpreter runs the commands one after another, each with its own stderr (its
# file descriptor 2, so that what a C library writes there counts too); the heavy modules
# listed after a command are all those loaded so far, so each is charged with what the
# commands before it loaded as well.
_CHILD = f"""\
import json, os, sys, tempfile
from mjslip import cli
results = []
for args in json.loads(sys.argv[1]):
    with tempfile.TemporaryFile() as err:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(err.fileno(), 2)
        try:
            code = cli.main(args)
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
        err.seek(0)
        results.append([code, [m for m in {HEAVY!r} if m in sys.modules],
                        err.read().decode()])
print(json.dumps(results))
"""


def _modules_after(commands: list[list[str]]) -> list[tuple[int, list[str], str]]:
    """Run ``mjslip ARGS`` for each ARGS of ``commands``, in order, in one fresh interpreter;
    for each: (exit status, heavy modules loaded by then, its stderr)."""
    proc = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(commands)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return [tuple(r) for r in json.loads(proc.stdout.strip().splitlines()[-1])]


REFUSED = [
    ["run", "no-such-scenario"],
    ["run", "straight", "--speed", "fast"],
    ["run", "straight", "--set", "road.mu=7"],
    ["run", "straight", "--set", "car.tyre_shape=1.2"],
    ["run", "straight", "--controller", "pdi"],
    ["run", "straight", "--estimator", "ekff"],
    ["run", "straight", "--out", ""],
    ["sweep", "no-such-scenario", "--out", "x"],
]
"""Commands refused for a bad argument."""


@pytest.fixture(scope="module")
def refused_then_run(tmp_path_factory) -> tuple[dict[tuple, tuple], tuple]:
    """Every command of ``REFUSED``, then a plain run without plots, in one fresh interpreter:
    ({refused command: its ``_modules_after``}, the run's). Refusals load nothing heavy (their
    test), so the run, last, is charged with its own imports alone."""
    out = tmp_path_factory.mktemp("startup") / "r"
    *refused, run = _modules_after(REFUSED + [["run", "straight", "--set", "duration_s=0.2",
                                               "--no-plots", "--out", str(out)]])
    return dict(zip(map(tuple, REFUSED), refused)), run


@pytest.mark.parametrize("args", REFUSED, ids=lambda a: " ".join(a))
def test_a_bad_argument_is_refused_before_any_simulation_code_loads(args, refused_then_run):
    status, loaded, err = refused_then_run[0][tuple(args)]
    assert status == 2, err
    assert loaded == [], f"refusing {args} loaded {loaded}"
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_a_run_loads_no_plotting_training_or_course_solver(refused_then_run):
    """A plain run without plots on a road without cones: no matplotlib, torch, scipy's
    splines or the course solver, and no scipy.linalg (0.2-0.3 s; the compiled tick calls
    no BLAS, and numba's own probe for it is deferred)."""
    status, loaded, err = refused_then_run[1]
    assert status == 0, err
    assert "matplotlib" not in loaded and "torch" not in loaded and "clarabel" not in loaded
    assert "scipy.linalg" not in loaded
    assert {"mujoco", "numba", "pyarrow"} <= set(loaded)


@pytest.mark.slow
def test_compiled_code_is_cached_and_reused_across_processes(tmp_path):
    """With an empty cache the first run compiles and says so once, on stderr; a second
    process compiles nothing (numba saves no new cache entry) and says nothing of it."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), NUMBA_DEBUG_CACHE="1")
    args = ["mjslip", "run", "straight", "--set", "duration_s=0.2", "--no-plots"]
    first = subprocess.run(args + ["--out", str(tmp_path / "a")], capture_output=True,
                           text=True, env=env, timeout=600)
    assert first.returncode == 0, first.stderr[-2000:]
    notices = [line for line in first.stderr.splitlines() if line.startswith("mjslip: compiling")]
    assert len(notices) == 1 and "once" in notices[0]
    assert "data saved" in first.stdout + first.stderr
    second = subprocess.run(args + ["--out", str(tmp_path / "b")], capture_output=True,
                            text=True, env=env, timeout=600)
    assert second.returncode == 0, second.stderr[-2000:]
    assert "mjslip: compiling" not in second.stderr
    assert "data saved" not in second.stdout + second.stderr, "a process compiled again"
    assert "data loaded" in second.stdout + second.stderr


def test_the_start_up_bench_times_a_command_and_names_a_wrong_exit():
    from mjslip.errors import UserError
    from mjslip.lab import bench_startup
    assert bench_startup._timed(["scenarios"]) > 0.0
    assert bench_startup._timed(bench_startup.REFUSED, expect=2) > 0.0
    with pytest.raises(UserError, match=r"`mjslip run no-such-scenario` exited 2 \(expected 0\)"):
        bench_startup._timed(bench_startup.REFUSED)
