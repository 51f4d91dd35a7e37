"""The Ray engine against the local engine on one grid (``mjslip bench``'s Ray figures).

The grid (``GRID_*``: 12 episodes of the seed-001 manoeuvres) runs once with
the local engine and once as Ray tasks on a local Ray instance with as many
CPUs as the local engine's workers. Ray's start-up (the instance, and its
worker processes started and importing mjslip: ``ray_engine.warm_up``) is
timed on its own (``ray_startup_s``) and left out of its sweep's wall time, so
``ray_overhead_ratio`` = Ray sweep wall time / local sweep wall time is the
cost of scheduling, serialising and shipping the episodes back to the driver.
Without Ray installed the figures are None and ``ray_note`` says why.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from mjslip.errors import UserError

GRID_SCENARIOS = ("slalom-18m", "slalom-36m", "sine-with-dwell", "double-lane-change")
GRID_SPEEDS_KMH = (60.0, 80.0, 100.0)
GRID_MUS = (0.8,)


def overhead(workers: int = 2) -> dict:
    from mjslip.runs.sweep import ray_engine
    from mjslip.runs.sweep.executor import sweep
    from mjslip.runs.sweep.grid import grid_points
    try:
        ray_engine.import_ray()
    except UserError as exc:
        return {"ray_overhead_ratio": None, "ray_startup_s": None, "ray_note": str(exc)}
    points = grid_points(list(GRID_SCENARIOS), list(GRID_SPEEDS_KMH), list(GRID_MUS), [0])
    with tempfile.TemporaryDirectory(prefix="mjslip-bench-ray-") as tmp:
        local = sweep(Path(tmp) / "local", points, workers=workers, progress=False, echo=False)
        ray, started, startup_s = ray_engine.start(workers, None)
        began = time.perf_counter()
        ray_engine.warm_up(ray, workers)
        startup_s += time.perf_counter() - began
        try:
            remote = sweep(Path(tmp) / "ray", points, workers=workers, progress=False,
                           echo=False, engine="ray")
        finally:
            if started:
                ray.shutdown()
    per_min = 60.0 * len(points)
    return {
        "ray_grid_episodes": len(points),
        "ray_workers": workers,
        "ray_startup_s": round(startup_s, 2),
        "ray_sweep_wall_s": round(remote["wall_time_s"], 2),
        "local_sweep_wall_s": round(local["wall_time_s"], 2),
        "ray_episodes_per_min": round(per_min / remote["wall_time_s"], 1),
        "local_episodes_per_min": round(per_min / local["wall_time_s"], 1),
        "ray_overhead_ratio": round(remote["wall_time_s"] / local["wall_time_s"], 3),
    }
