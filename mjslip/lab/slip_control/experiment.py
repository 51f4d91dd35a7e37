"""``mjslip experiment slip-control``: seed 000's NARMA-L2 slip control, end to end, against the
classical baselines.

1. Identification data: sweeps of ``straight-accel-low-mu`` (the traction loop, at the
   motor) and ``straight-braking`` (the braking loop, on the modulator) driven by the
   ``random-slip`` controller (``DIR/sweeps/identify-LOOP``, resumable).
2. Identification of each loop (``identify``) on the shipped estimator's slip ratios, at
   each d of ``Grid.horizons``, the one its closed loop scores best kept
   (``identify.choose_horizon``, on the tuning protocol's mu 0.6):
   validation R and MSE against epoch (seed 000's Figs. 6 and 7; its R = 0.999 and best
   validation MSE 5.8e-10 quoted beside ours), models in ``DIR/models/narma-l2-VEHICLE``.
3. Closed loop: every grid point run by ``driver``, the production-style baselines
   ``abs-rules``, ``esc-rules`` and ``pid``, and ``narma-l2`` (the models of step 2) on the
   estimator's slip ratios, and ``pid`` and ``narma-l2`` again on the truth
   (``--estimator oracle``), over seeds; one row per run in ``tables.json``, medians with
   their spread in ``report.md``.
4. The slip loops' goals, each with its verdict.

Every sweep, the closed loop's included (``DIR/sweeps/closed-loop``), is a job on the sweep
engine (``mjslip.runs.sweep.job``): rerunning with the same DIR resumes it, it survives a
worker's death, and runs in ``workers`` processes or on Ray (``engine``); each run prints
a progress line on stderr. A run whose simulation diverges (the car left the road) is a
row with its error and ``lost_control`` 1, not the end of the experiment.
"""

from __future__ import annotations

import dataclasses
import shutil
import time
from pathlib import Path

import numpy as np

from mjslip import atomic, jsonio, progress
from mjslip.controllers import narma_l2
from mjslip.errors import UserError
from mjslip.lab.slip_control import identify
from mjslip.lab.slip_control.evaluate import scores, spread
from mjslip.runs import run
from mjslip.runs.sweep import ray_engine
from mjslip.runs.sweep.executor import sweep
from mjslip.runs.sweep.grid import grid_points
from mjslip.runs.sweep.job import run_job

CONFIGS = (("driver", None), ("abs-rules", None), ("esc-rules", None), ("pid", None),
           ("narma-l2", None), ("pid", "oracle"), ("narma-l2", "oracle"))
TRACE_CONFIGS = (("driver", None), ("abs-rules", None), ("pid", None), ("narma-l2", None))
"""Whose slip traces the report draws (esc-rules brakes as abs-rules on a straight line)."""
SCORES = ("cones_hit", "passed", "lost_control", "peak_abs_beta_rad", "max_lateral_deviation_m",
          "slip_rms_error", "max_wheel_locked_s", "time_to_speed_s", "stopping_distance_m",
          "brake_speed_mps", "stopping_distance_over_ideal")
SEED000_R, SEED000_MSE = 0.999, 5.8375e-10
IDENT_SETS = {"traction": [], "braking": ["duration_s=30"]}
"""A random-slip stop lasts until rest, from up to 130 km/h on mu 0.2 about 27 s."""


@dataclasses.dataclass(frozen=True)
class Grid:
    ident: dict
    """Per loop, its identification sweep's (speeds, mus, seeds)."""
    points: tuple
    """(scenario, speeds or None for its own, mus or None for its own)."""
    seeds: tuple
    max_epochs: int
    horizons: tuple = identify.HORIZONS
    """The d each slip loop's closed loop chooses from (``identify.choose_horizon``)."""


DLC_SPEEDS = {0.6: tuple(range(44, 64, 2)), 1.0: tuple(range(54, 80, 2))}
"""ISO 3888-2 speeds per friction: past both cars' highest passing speeds with the driver
alone (seed000 54 / 60 km/h, bmw320i 58 / 73 on mu 0.6 / 1.0), so the goal's "the driver's
highest passing speed" is inside the grid."""
IDENT_MUS = (0.2, 0.45, 0.7, 1.0)
FULL = Grid({"traction": ((10, 20, 40, 60), IDENT_MUS, (0, 1, 2, 3)),
             "braking": ((50, 80, 110, 130), IDENT_MUS, (0, 1, 2, 3))},
            (("straight-accel-low-mu", None, (0.3, 0.6, 0.8, 1.0)),
             ("straight-braking", (60, 80, 100), (0.3, 0.6, 0.8, 1.0)),
             ("split-mu-braking", None, None), ("mu-step", None, None),
             ("turns-90", None, (0.6, 0.8, 1.0)),
             ("slalom-18m", (40, 50), (0.6, 0.8, 1.0)),
             ("double-lane-change", DLC_SPEEDS[0.6], (0.6,)),
             ("double-lane-change", (50,), (0.8,)),
             ("double-lane-change", DLC_SPEEDS[1.0], (1.0,))),
            (0, 1, 2), 300)
QUICK = Grid({"traction": ((20,), (0.45,), (0,)), "braking": ((80,), (0.45,), (0,))},
             (("straight-accel-low-mu", None, (0.3,)), ("straight-braking", (100,), (0.3,)),
              ("double-lane-change", (46, 50), (0.6,))),
             (0,), 15, (1,))


def say(message: str) -> None:
    progress.line(f"[slip-control] {message}")


KIND = f"{__name__}:closed_loop_episode"


def closed_loop_episode(plan, options: dict):
    """One closed-loop run on the sweep engine (its episode function, ``GridPoint.kind``):
    the controller reads the identified loops of ``options["models"]``
    (``RunPlan.controller_models``); the time to speed joins the metrics."""
    plan = dataclasses.replace(plan, controller_models=Path(options["models"]))
    episode = run.simulate(plan)
    return plan, episode, {"time_to_speed_s": time_to_speed(episode.as_dict(), plan)}


def time_to_speed(log, plan) -> float | None:
    """Under full drive: seconds from the pedal to 10 m/s above the entry speed (None if
    never reached, or no full drive)."""
    t0 = plan.scenario.reference.full_drive_from_s
    if t0 >= plan.duration_s:
        return None
    after = log["t_s"] >= t0
    reached = np.flatnonzero(after & (log["vx_mps"] >= plan.entry_speed_mps + 10.0))
    return float(log["t_s"][reached[0]] - t0) if len(reached) else None


def points_of(grid: Grid, vehicle: str, models: Path) -> list:
    """The closed loop's grid points: per scenario, speed and mu, every configuration over
    the seeds."""
    out = []
    for scenario, speeds, mus in grid.points:
        for speed in speeds or (None,):
            for mu in mus or (None,):
                for controller, estimator in CONFIGS:
                    out += grid_points([scenario], None if speed is None else [speed],
                                       None if mu is None else [mu], list(grid.seeds),
                                       controller=controller, estimator=estimator,
                                       vehicles=[vehicle], kind=KIND,
                                       options=(f"models={models.resolve()}",))
    return out


def row(point, entry: dict) -> dict:
    """One closed-loop run's row: its grid point and scores (a run whose simulation diverged:
    its error, ``lost_control`` 1)."""
    return {"error": entry["error"], "scenario": point.scenario, "speed_kmh": point.speed_kmh,
            "mu": point.mu, "seed": point.seed, "controller": point.controller,
            "feedback": "oracle" if point.estimator == "oracle" else "estimated",
            "estimator": point.estimator, "wall_s": entry["wall_time_s"],
            **scores(entry, SCORES)}


def closed_loop(points: list, out_dir: Path, workers: int, engine: str = "local",
                address: str | None = None) -> list[dict]:
    """The closed-loop runs as one job on the sweep engine (``out_dir``: resumable)."""
    t0, count = time.perf_counter(), [0]

    def progress(point, entry) -> None:
        count[0] += 1
        r = row(point, entry)
        say(f"run {count[0]}/{len(points)}: {r['scenario']} {r['speed_kmh']:g} km/h mu "
            f"{r['mu']:g} seed {r['seed']} {r['controller']} ({r['feedback']}), "
            f"{time.perf_counter() - t0:.0f} s")

    entries = run_job(points, out_dir, name="experiment slip-control", workers=workers,
                      engine=engine, address=address, on_episode=progress)
    return [row(p, e) for p, e in zip(points, entries)]


def medians(rows: list[dict]) -> list[dict]:
    """Median and (min, max) over seeds per scenario, speed, mu, controller and feedback."""
    return spread(rows, ("scenario", "speed_kmh", "mu", "controller", "feedback"), SCORES,
                  "seeds")


def _cell(table, scenario, controller, feedback="estimated", mu=None, speed=None):
    for e in table:
        if (e["scenario"], e["controller"], e["feedback"]) == (scenario, controller, feedback) \
                and (mu is None or e["mu"] == mu) and (speed is None or e["speed_kmh"] == speed):
            return e
    return None


def goals(table: list[dict], ident: dict) -> list[dict]:
    """The slip loops' goals (medians over seeds, on estimates), each with its measured
    value and verdict; a goal whose runs are not in the grid is left out."""
    out = []
    for loop, r in ident.items():
        s = r["identification"]
        out.append({"goal": f"identification ({loop}, validation): d-step error <= 0.005 "
                            "(slip ratio), R on the increments >= 0.95, R on the levels >= "
                            "0.999", "value": s["one_step_rms"],
                    "r_increments": s["r_increments"], "r_levels": s["r_levels"],
                    "met": s["one_step_rms"] <= 0.005 and s["r_increments"] >= 0.95
                    and s["r_levels"] >= 0.999})
    med = lambda e, k: e[k]["median"] if e is not None and e[k] is not None else None
    baselines = ("abs-rules", "pid")
    accel = {c: med(_cell(table, "straight-accel-low-mu", c, mu=0.3), "slip_rms_error")
             for c in ("narma-l2",) + baselines}
    if None not in accel.values():
        n = accel["narma-l2"]
        out.append({"goal": "straight-accel-low-mu mu 0.3: RMS slip error <= 0.02 and below "
                            "abs-rules' and pid's", "value": n, **accel,
                    "met": n <= 0.02 and all(n < accel[c] for c in baselines)})
    for e in table:
        if (e["scenario"], e["controller"], e["feedback"], e["mu"]) != (
                "straight-braking", "narma-l2", "estimated", 0.3):
            continue
        over, locked = med(e, "stopping_distance_over_ideal"), med(e, "max_wheel_locked_s")
        others = {c: med(_cell(table, "straight-braking", c, mu=0.3, speed=e["speed_kmh"]),
                         "stopping_distance_over_ideal") for c in baselines}
        # A run that does not stop within its duration has no distance: not met.
        out.append({"goal": f"straight-braking {e['speed_kmh']:g} km/h mu 0.3: stop within "
                            "5 % of v0^2/(2 mu g), no wheel locked > 0.1 s, shorter than "
                            "abs-rules and pid", "value": over, "max_wheel_locked_s": locked,
                    **{f"{c}_over_ideal": v for c, v in others.items()},
                    "met": bool(over is not None and locked is not None and over <= 0.05
                                and locked <= 0.1
                                and all(v is not None and over < v for v in others.values()))})
    for scenario in ("split-mu-braking", "mu-step"):
        e, abs_rules = (_cell(table, scenario, c) for c in ("narma-l2", "abs-rules"))
        if e is None or abs_rules is None:
            continue
        dist, locked = med(e, "stopping_distance_m"), med(e, "max_wheel_locked_s")
        theirs = med(abs_rules, "stopping_distance_m")
        stops = dist is not None or theirs is None  # mu-step is a drive: no stop to compare
        out.append({"goal": f"{scenario}: no wheel locked > 0.1 s, stop at least as short as "
                            "abs-rules'", "value": locked, "stopping_distance_m": dist,
                    "abs_rules_stopping_distance_m": theirs,
                    "met": bool(locked is not None and locked <= 0.1 and stops
                                and (theirs is None or dist <= theirs))})
    for mu in (0.6, 1.0):
        highest = {}
        for c in ("driver", "narma-l2"):
            passing = [e["speed_kmh"] for e in table
                       if (e["scenario"], e["controller"], e["feedback"], e["mu"]) ==
                       ("double-lane-change", c, "estimated", mu) and med(e, "passed") == 1.0]
            highest[c] = max(passing) if passing else None
        if highest["driver"] is None:
            continue
        top = max(e["speed_kmh"] for e in table if (e["scenario"], e["mu"]) ==
                  ("double-lane-change", mu))
        if highest["driver"] >= top:  # the grid does not find the driver's limit
            out.append({"goal": f"double-lane-change mu {mu:g}: not evaluated, the driver "
                                f"passes the grid's highest speed ({top:g} km/h)",
                        "value": None, "met": None})
            continue
        mine = highest["narma-l2"]
        beta = {c: med(_cell(table, "double-lane-change", c, mu=mu, speed=highest["driver"]),
                       "peak_abs_beta_rad") for c in ("driver", "narma-l2")}
        out.append({"goal": f"double-lane-change mu {mu:g}: highest passing speed at least "
                            "the driver's, peak |beta| there at most 0.7 of the driver's",
                    "value": mine, "driver_highest_kmh": highest["driver"],
                    "peak_beta_deg": {c: None if v is None else float(np.degrees(v))
                                      for c, v in beta.items()},
                    "met": bool(mine is not None and mine >= highest["driver"]
                                and None not in beta.values()
                                and beta["narma-l2"] <= 0.7 * beta["driver"])})
    return out


def run_experiment(out, quick: bool = False, vehicle: str | None = None,
                   workers: int = 2, engine: str = "local", address: str | None = None,
                   grid: Grid | None = None) -> dict:
    """The experiment into ``out`` (see the module doc); ``engine``/``address``: the sweeps'
    engine (``mjslip sweep --engine``); ``grid``: another grid than ``FULL`` or ``QUICK``."""
    from mjslip.lab.slip_control import report
    grid = grid or (QUICK if quick else FULL)
    vehicle = vehicle or "seed000"
    out = Path(out)
    if workers < 1:
        raise UserError(f"--workers {workers}: allowed: 1 or more")
    out.mkdir(parents=True, exist_ok=True)
    sets = [f"vehicle={vehicle}"]
    sweeps = {f"identify-{loop}": grid_points([identify.SCENARIOS[loop]], list(speeds),
                                               list(mus), list(seeds),
                                               sets + IDENT_SETS[loop], "random-slip", None)
              for loop, (speeds, mus, seeds) in grid.ident.items()}
    for name, grid_of in sweeps.items():
        t0 = time.perf_counter()
        summary = sweep(out / "sweeps" / name, grid_of, workers=workers, progress=True,
                        echo=False, engine=engine, address=address)
        say(f"{name} sweep: {summary['ok']} ok ({summary['lost_control']} lost control), "
            f"{time.perf_counter() - t0:.0f} s")
    models = out / "models"
    mine = models / f"narma-l2-{vehicle}"
    # The stability loop is identified by its own pipeline (mjslip.lab.yaw_moment): the
    # shipped model, where the vehicle has one.
    from mjslip.controllers import narma_yaw
    shipped = narma_l2.vehicle_dir(vehicle) / narma_yaw.LOOP
    if shipped.is_dir():
        shutil.copytree(shipped, mine / narma_yaw.LOOP, dirs_exist_ok=True)
    ident, histories = {}, {}
    for loop in identify.LOOPS:
        t0 = time.perf_counter()
        ctl = identify.choose_horizon([str(out / "sweeps" / name) for name in sweeps], loop,
                                      mine, vehicle, max_epochs=grid.max_epochs,
                                      horizons=grid.horizons)
        # A rerun identifies again (deterministic: the same model) over its earlier one.
        ctl.save(mine / loop, replace=True)
        ident[loop] = {k: ctl.record[k] for k in identify.RECORD_KEYS + ("val_mse",)
                       if k in ctl.record}
        ident[loop].update(d=ctl.d, n_u=ctl.n_u, n_y=ctl.n_y, hidden=ctl.hidden)
        target, pred = ctl.validation
        keep = np.random.default_rng(0).permutation(len(target))[:3000]
        histories[loop] = {**ctl.record["history"], "target": target[keep],
                           "prediction": pred[keep]}
        say(f"identified {loop}: validation R {ctl.record['val_r']:.4f} in "
            f"{time.perf_counter() - t0:.0f} s")
    with ray_engine.session(engine, workers, address):
        rows = closed_loop(points_of(grid, vehicle, models), out / "sweeps" / "closed-loop",
                           workers, engine, address)
    table = medians(rows)
    tables = {"vehicle": vehicle, "quick": quick, "identification": ident,
              "seed000": {"r": SEED000_R, "best_val_mse": SEED000_MSE},
              "closed_loop": table, "runs": rows, "goals": goals(table, ident)}
    atomic.write(out / "tables.json", lambda p: jsonio.write(p, tables, indent=1))
    report.write(out, tables, histories, TRACE_CONFIGS, models)
    return tables
