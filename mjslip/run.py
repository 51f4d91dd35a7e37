"""One episode of a scenario: build, simulate, score, write the run directory."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import dataclasses

from mjslip.controllers.open_loop import OpenLoopDriver, SteerProgramme
from mjslip.controllers.path_follower import PathFollower
from mjslip import logs, plots
from mjslip.car import CarPhysics
from mjslip.errors import UserError
from mjslip.params import WHEELS
from mjslip.scenario import Scenario
from mjslip.sim import Episode, Simulation
from mjslip.world import build_world

CONTROLLERS = ("driver",)
"""``driver``: the scenario's reference (open-loop steering or path following)."""


def metrics(log: dict[str, np.ndarray]) -> dict[str, float]:
    """Named scalar metrics of a run."""
    slip = np.array([log[f"slip_ratio_{w}"] for w in WHEELS])
    angle = np.array([log[f"slip_angle_{w}_rad"] for w in WHEELS])
    moving = np.hypot(log["vx_mps"], log["vy_mps"]) > 1.0
    return {
        "peak_ay_mps2": float(np.max(np.abs(log["ay_mps2"]))),
        "peak_abs_beta_rad": float(np.max(np.abs(log["beta_rad"]))),
        "peak_yaw_rate_radps": float(np.max(np.abs(log["yaw_rate_radps"]))),
        "max_abs_slip_ratio": float(np.max(np.abs(slip[:, moving]))) if moving.any() else 0.0,
        "max_abs_slip_angle_rad": float(np.max(np.abs(angle[:, moving]))) if moving.any() else 0.0,
        "mean_speed_mps": float(np.mean(log["vx_mps"])),
        "distance_m": float(np.sum(np.hypot(np.diff(log["x_m"]), np.diff(log["y_m"])))),
    }


def speed_profile(scenario: Scenario):
    """Reference speed against time, m/s: speed_phases, or speed_kmh throughout."""
    phases = scenario.reference.speed_phases
    if not phases:
        return scenario.speed_mps
    t = np.array([p[0] for p in phases])
    v = np.array([p[1] for p in phases]) / 3.6
    return lambda t_s: float(np.interp(t_s, t, v))


def make_controller(name: str, car: CarPhysics, scenario: Scenario):
    if name != "driver":
        raise UserError(f"--controller {name!r}: unknown; allowed: {', '.join(CONTROLLERS)}")
    if scenario.reference.kind == "path":
        return PathFollower(car.params, scenario.reference_path(), speed_profile(scenario),
                            ay_max_g=scenario.reference.ay_max_g)
    steer = SteerProgramme(**dataclasses.asdict(scenario.steer))
    return OpenLoopDriver(car.params, speed_profile(scenario), steer)


def simulate(scenario: Scenario, seed: int = 0, controller: str = "driver"):
    """Run the scenario once; returns (episode, car)."""
    world = build_world(scenario.surfaces(), scenario.car, scenario.sim.physics_rate_hz,
                        where=scenario.source)
    car = CarPhysics(world)
    sim = Simulation(car, scenario.sim.control_rate_hz, scenario.sim.noise, seed)
    episode = sim.run(make_controller(controller, car, scenario), scenario.duration_s,
                      scenario.speed_mps)
    return episode, car


def summary(scenario: Scenario, episode: Episode, car: CarPhysics, seed: int,
            controller: str) -> dict:
    log = episode.as_dict()
    return {
        "scenario": scenario.name,
        "source": scenario.source,
        "seed": seed,
        "controller": controller,
        "estimator": None,
        "parameters": scenario.as_dict(),
        "vehicle": car.params.summary(),
        "metrics": metrics(log),
        "ticks": int(episode.table.shape[0]),
        "sim_time_s": episode.sim_time_s,
        "wall_time_s": episode.wall_time_s,
        "real_time_factor": episode.sim_time_s / max(episode.wall_time_s, 1e-9),
    }


def write_run(out_dir: Path, scenario: Scenario, episode: Episode, info: dict,
              with_plots: bool = True) -> Path:
    log = episode.as_dict()

    def write(tmp: Path) -> None:
        logs.write_parquet(tmp / "log.parquet", log, {"scenario": scenario.name,
                                                     "seed": info["seed"]})
        logs.write_json(tmp / "summary.json", info)
        if with_plots:
            plots.plot_run(log, tmp, f"{scenario.name} at {scenario.speed_kmh:g} km/h, "
                                     f"mu {scenario.road.mu:g}, seed {info['seed']}")

    return logs.write_run_dir(out_dir, write)


def default_out_dir(scenario: Scenario, seed: int) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{scenario.name}-seed{seed}-{stamp}"
