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

HEAVY = ("mujoco", "numba", "matplotlib", "scipy", "torch", "pyarrow", "clarabel")


def _modules_after(args: list[str], env=None) -> tuple[int, list[str], str]:
    """Run ``mjslip ARGS`` in a fresh interpreter; (exit status, heavy modules loaded, stderr)."""
    code = ("import json, sys\nfrom mjslip import cli\ncode = cli.main(sys.argv[1:])\n"
            f"print(json.dumps([code, [m for m in {HEAVY!r} if m in sys.modules]]))")
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True,
                          text=True, env=env, timeout=300)
    status, loaded = json.loads(proc.stdout.strip().splitlines()[-1])
    return status, loaded, proc.stderr


@pytest.mark.parametrize("args", [
    ["run", "no-such-scenario"],
    ["run", "straight", "--speed", "fast"],
    ["run", "straight", "--set", "road.mu=7"],
    ["run", "straight", "--controller", "pdi"],
    ["run", "straight", "--out", ""],
    ["sweep", "no-such-scenario", "--out", "x"],
], ids=lambda a: " ".join(a))
def test_a_bad_argument_is_refused_before_any_simulation_code_loads(args, tmp_path):
    status, loaded, err = _modules_after(args)
    assert status == 2, err
    assert loaded == [], f"refusing {args} loaded {loaded}"
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_a_run_loads_no_plotting_training_or_course_solver(tmp_path):
    """A plain run without plots on a road without cones: no matplotlib, torch, scipy's
    splines or the course solver."""
    status, loaded, err = _modules_after(["run", "straight", "--set", "duration_s=0.2",
                                          "--no-plots", "--out", str(tmp_path / "r")])
    assert status == 0, err
    assert "matplotlib" not in loaded and "torch" not in loaded and "clarabel" not in loaded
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
