"""``mjslip bench``: the closed loop against bare MuJoCo stepping, one core.

closed_loop_rtf: simulated seconds per wall second of a 20 s ``straight``
drive at the scenario's default rates, with everything a run does per tick
(tyre model every physics step, sensors, driver, log row, divergence
checks) plus writing the log (parquet and summary, no plots) into a
temporary directory. World building is not timed; numba compilation is
excluded by one untimed warm-up run.

bare_step_rtf: ``mujoco.rollout`` stepping the same compiled model from the
same initial state (``CarPhysics.reset``) for the same number of physics
steps: no tyre forces, no Python per step. ``ratio`` = closed / bare is the
share of bare MuJoCo speed the closed loop keeps.

Both figures are medians over ``repeats`` timed runs.
"""

from __future__ import annotations

import resource
import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from mjslip import run as run_mod
from mjslip import scenario as scenario_mod
from mjslip.car import CarPhysics
from mjslip.sim import Simulation
from mjslip.world import build_world

SCENARIO = "straight"
DURATION_S = 20.0


def _closed_loop_once(sc, car: CarPhysics, out_root: Path, index: int) -> tuple[float, float]:
    """One logged drive; returns (simulated s, wall s)."""
    start = time.perf_counter()
    sim = Simulation(car, sc.sim.control_rate_hz, sc.sim.noise, seed=0)
    episode = sim.run(run_mod.make_controller("open-loop", car, sc), sc.duration_s, sc.speed_mps)
    info = run_mod.summary(sc, episode, car, 0, "open-loop")
    run_mod.write_run(out_root / f"run{index}", sc, episode, info, with_plots=False)
    return episode.sim_time_s, time.perf_counter() - start


def _bare_once(model: mujoco.MjModel, data: mujoco.MjData, state0: np.ndarray, nstep: int,
               state_out: np.ndarray, sensor_out: np.ndarray) -> float:
    """Wall seconds of nstep MuJoCo steps from state0 (outputs preallocated)."""
    start = time.perf_counter()
    rollout.rollout(model, data, state0, nstep=nstep, state=state_out, sensordata=sensor_out)
    return time.perf_counter() - start


def run(repeats: int = 5) -> dict:
    """Benchmark report (see the module doc); medians over ``repeats`` runs."""
    if repeats < 1:
        raise ValueError("repeats must be >= 1")
    sc = scenario_mod.load(SCENARIO, sets=[f"duration_s={DURATION_S:g}"])
    world = build_world(sc.surfaces(), sc.car, sc.sim.physics_rate_hz, where=sc.source)
    car = CarPhysics(world)

    closed, sim_s = [], 0.0
    with tempfile.TemporaryDirectory(prefix="mjslip-bench-") as tmp:
        _closed_loop_once(sc, car, Path(tmp), -1)  # warm-up: numba compile / cache load
        for i in range(repeats):
            sim_s, wall_s = _closed_loop_once(sc, car, Path(tmp), i)
            closed.append(sim_s / wall_s)

    substeps = int(round(car.timestep_s ** -1 / sc.sim.control_rate_hz))
    nstep = int(round(sim_s / car.timestep_s))  # = ticks x substeps of the drive
    car.reset(sc.speed_mps)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(car.model, spec))
    mujoco.mj_getState(car.model, car.data, state0, spec)
    data = mujoco.MjData(car.model)
    state_out = np.empty((1, nstep, state0.size))
    sensor_out = np.empty((1, nstep, car.model.nsensordata))
    _bare_once(car.model, data, state0, nstep, state_out, sensor_out)  # warm-up
    bare = [nstep * car.timestep_s / _bare_once(car.model, data, state0, nstep, state_out,
                                                 sensor_out)
            for _ in range(repeats)]

    closed_rtf = statistics.median(closed)
    bare_rtf = statistics.median(bare)
    return {
        "scenario": SCENARIO,
        "sim_time_s": sim_s,
        "physics_steps": nstep,
        "substeps_per_tick": substeps,
        "closed_loop_rtf": round(closed_rtf, 2),
        "bare_step_rtf": round(bare_rtf, 2),
        "ratio": round(closed_rtf / bare_rtf, 4),
        "closed_loop_rtf_all": [round(x, 2) for x in closed],
        "bare_step_rtf_all": [round(x, 2) for x in bare],
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "physics_rate_hz": sc.sim.physics_rate_hz,
        "control_rate_hz": sc.sim.control_rate_hz,
        "repeats": repeats,
    }
