"""One episode of a scenario: build, simulate, score, write the run directory."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import dataclasses

from mjslip.controllers.open_loop import OpenLoopDriver, SteerProgramme, multisine
from mjslip.controllers.path_follower import OvertakingDriver, PathFollower
from mjslip.traffic import Traffic
from mjslip import logs, metrics, plots
from mjslip.car import CarPhysics
from mjslip.errors import UserError
from mjslip.scenario import Scenario
from mjslip.sim import Episode, Simulation
from mjslip.world import build_world, uniform

CONTROLLERS = ("driver",)
"""``driver``: the scenario's reference (open-loop steering or path following)."""


def speed_profile(scenario: Scenario):
    """Reference speed against time, m/s: speed_phases, or speed_kmh throughout."""
    phases = scenario.reference.speed_phases
    if not phases:
        return scenario.speed_mps
    t = np.array([p[0] for p in phases])
    v = np.array([p[1] for p in phases]) / 3.6
    return lambda t_s: float(np.interp(t_s, t, v))


def steer_programme(scenario: Scenario, seed: int) -> SteerProgramme:
    """The scenario's open-loop steering; a sine with dwell in multiples of A gets A first."""
    st = scenario.steer
    amplitude = st.amplitude_rad
    if st.kind == "sine-dwell" and amplitude == 0.0:
        amplitude = st.amplitude_a * sine_dwell_a_rad(scenario)
    return SteerProgramme(st.kind, amplitude, st.start_s, st.frequency_hz, st.dwell_s,
                          st.bandwidth_hz, seed)


_A_CACHE: dict = {}


def sine_dwell_a_rad(scenario: Scenario) -> float:
    """A: road-wheel angle giving 0.3 g in a slowly increasing steer (FMVSS 126 S6.3).

    13.5 deg/s at the steering wheel (divided by the steering ratio) at the
    scenario's speed and mu, no noise; A is the steer at which the 0.25 s
    mean of ay first reaches 0.3 g. Cached per car, speed and mu.
    """
    key = (tuple(sorted(scenario.car.items())), scenario.speed_kmh, scenario.road.mu,
           scenario.sim.physics_rate_hz)
    if key not in _A_CACHE:
        pad = uniform(scenario.road.mu, -100.0, scenario.speed_mps * 20 + 200.0, 1000.0)
        world = build_world(pad, scenario.car, scenario.sim.physics_rate_hz)
        car = CarPhysics(world)
        rate = np.radians(13.5) / car.params.steering_ratio
        ramp = SteerProgramme("ramp", rate, 0.5)
        sim = Simulation(car, scenario.sim.control_rate_hz, "none", 0)
        # Long enough to pass 0.3 g with margin (twice the linear model's angle).
        linear = car.params.wheelbase_m * 0.3 * 9.81 / scenario.speed_mps ** 2
        duration = 0.5 + 2.0 * linear / rate + 1.0
        ep = sim.run(OpenLoopDriver(car.params, scenario.speed_mps, ramp), duration,
                     scenario.speed_mps)
        n = max(int(0.25 * scenario.sim.control_rate_hz), 1)
        ay = np.convolve(ep.column("ay_mps2"), np.ones(n) / n, mode="same")
        reached = np.flatnonzero(ay >= 0.3 * 9.81)
        if not len(reached):
            raise UserError(f"{scenario.source}: sine-dwell: the slowly increasing steer never "
                            f"reached 0.3 g at {scenario.speed_kmh:g} km/h on mu "
                            f"{scenario.road.mu:g}")
        _A_CACHE[key] = float(ep.column("steer_rad")[reached[0]])
    return _A_CACHE[key]


def make_controller(name: str, car: CarPhysics, scenario: Scenario, seed: int = 0):
    if name != "driver":
        raise UserError(f"--controller {name!r}: unknown; allowed: {', '.join(CONTROLLERS)}")
    ref = scenario.reference
    if ref.kind == "path":
        kw = dict(ay_max_g=ref.ay_max_g, coast_from_x_m=ref.coast_from_x_m)
        if ref.overtake:
            return OvertakingDriver(car.params, scenario.lane_path(ref.lane),
                                    scenario.road.lane_width_m, scenario.road.lanes, ref.lane,
                                    Traffic(scenario), speed_profile(scenario), **kw)
        return PathFollower(car.params, scenario.reference_path(), speed_profile(scenario), **kw)
    excitation = None
    if ref.torque_rms_nm > 0:
        tones = [multisine(ref.torque_rms_nm, scenario.steer.bandwidth_hz, seed * 4 + k + 1)
                 for k in range(4)]
        excitation = lambda t: np.array([f(t) for f in tones])  # noqa: E731
    return OpenLoopDriver(car.params, speed_profile(scenario), steer_programme(scenario, seed),
                          ref.coast_from_x_m, excitation)


def simulate(scenario: Scenario, seed: int = 0, controller: str = "driver"):
    """Run the scenario once; returns (episode, car)."""
    world = build_world(scenario.surfaces(), scenario.car, scenario.sim.physics_rate_hz,
                        where=scenario.source, cones=scenario.course()[0])
    car = CarPhysics(world)
    sim = Simulation(car, scenario.sim.control_rate_hz, scenario.sim.noise, seed)
    episode = sim.run(make_controller(controller, car, scenario, seed), scenario.duration_s,
                      scenario.speed_mps, start_pose=scenario.start_pose())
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
        "metrics": metrics.compute(log, scenario, car.params),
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
            title = (f"{scenario.name} at {scenario.speed_kmh:g} km/h, mu {scenario.road.mu:g}, "
                     f"seed {info['seed']}")
            plots.plot_run(log, tmp, title)
            plots.plot_track(log, scenario, tmp, title)

    return logs.write_run_dir(out_dir, write)


def default_out_dir(scenario: Scenario, seed: int) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{scenario.name}-seed{seed}-{stamp}"
