"""The slip controllers' tuning grids, on conditions the goals do not score.

``python3 -m mjslip.lab.slip_control.tune [pid|abs-rules|narma-l2]`` runs every candidate of
the controller's grid (``KP_GRID`` x ``KI_GRID`` for ``pid``; ``abs-rules``' threshold grid;
``narma-l2``'s slip loops' fall rates) on ``straight-accel-low-mu`` and ``straight-braking``
at mu 0.6, on the default car and its default estimator, and prints one JSON row per
candidate with the RMS slip-ratio error of the traction run against the peak-slip targets
(``mjslip.runs.metrics.slip_control``), the stops over the ideal one and the longest lock.
The protocol is ``narma-l2``'s ``TUNING_PROTOCOL`` (a ``Protocol``'s fields: three stops
from 60, 80 and 100 km/h and seeds 0-2, no lock over 0.1 s), and the baselines it is scored
against are tuned on the same, with their own lock limit of 0.5 s (``protocol``). The
objective is what the goals
ask: the sum over the stops of the median stop over v0^2 / (2 mu g), plus the traction
run's median RMS slip-ratio error, among the candidates within the protocol's lock limit;
the best candidate is the controller's constants. The scored conditions (mu 0.3, both
cars) are not in it. ``score`` also runs one part of the protocol (the traction run or the
stops) on another vehicle and another directory of identified loops: how the slip loops'
closed loop chooses their horizon (``identify.choose_horizon``).
"""

from __future__ import annotations

import dataclasses
import itertools
import sys

import numpy as np

from mjslip import jsonio
from mjslip.protocols.scenario import load
from mjslip.runs import metrics, run
from mjslip.runs.plan import make_plan

SCENARIOS = ("straight-accel-low-mu", "straight-braking")
MU = 0.6


@dataclasses.dataclass(frozen=True)
class Protocol:
    brake_speeds_kmh: tuple = (None,)
    """The stops' initial speeds (None: the scenario's own)."""
    seeds: tuple = (0,)
    lock_limit_s: float = 0.5


BASELINE_LOCK_LIMIT_S = 0.5
"""The baselines' lock limit: the PI law hands the wheel back at walking pace, where it
locks for about 0.35 s on mu 0.6."""


def candidates(controller: str) -> list[dict]:
    """The keyword arguments of each candidate of the controller's grid."""
    from mjslip.controllers import REGISTRY
    cls = REGISTRY.get(controller)
    grid = cls.TUNING_GRID
    return [dict(zip(grid, values)) for values in itertools.product(*grid.values())]


def protocol(controller: str) -> Protocol:
    """The controller's ``TUNING_PROTOCOL``; a baseline (a controller without one) is tuned
    on ``narma-l2``'s, the controller it is scored against, with ``BASELINE_LOCK_LIMIT_S``."""
    from mjslip.controllers import REGISTRY
    own = getattr(REGISTRY.get(controller), "TUNING_PROTOCOL", None)
    if own is not None:
        return Protocol(**own)
    return dataclasses.replace(protocol("narma-l2"), lock_limit_s=BASELINE_LOCK_LIMIT_S)


def _run(controller: str, settings: dict, name: str, speed, seed: int, vehicle: str,
         models) -> dict:
    from mjslip.controllers import REGISTRY
    plan = make_plan(load(name, speed_kmh=speed, mu=MU, vehicle=vehicle), seed, controller,
                     controller_models=models)
    log = run.simulate(plan, controller=REGISTRY.get(controller)(plan, seed, **settings))
    return metrics.compute(log.as_dict(), plan)


PARTS = {"traction": SCENARIOS[0], "braking": SCENARIOS[1]}
"""The protocol's two parts, by the loop each scores."""


def score(controller: str, settings: dict, seed: int | None = None, vehicle: str = "seed000",
          models=None, how: Protocol | None = None, parts=tuple(PARTS)) -> dict:
    """One candidate's scores on the tuning conditions (``seed``: that seed alone), on
    ``vehicle`` and, for the identified controllers, the loops in ``models``
    (``RunPlan.controller_models``; None: the shipped ones); ``how``: another protocol than
    the controller's; ``parts``: the traction run, the stops, or both (the objective sums
    the parts run)."""
    how = how or protocol(controller)
    seeds = how.seeds if seed is None else (seed,)
    row = {"controller": controller, **settings}
    run_ = lambda name, speed, s: _run(controller, settings, name, speed, s, vehicle, models)
    locks, cost = [], 0.0
    if "traction" in parts:
        accel = [run_(SCENARIOS[0], None, s) for s in seeds]
        rms = float(np.median([m["slip_rms_error"] for m in accel]))
        row[f"{SCENARIOS[0]}_slip_rms_error"] = rms
        locks += [m["max_wheel_locked_s"] for m in accel]
        cost += rms
    if "braking" in parts:
        stops, brake_rms = [], []
        for speed in how.brake_speeds_kmh:
            runs = [run_(SCENARIOS[1], speed, s) for s in seeds]
            over = [m.get("stopping_distance_over_ideal") for m in runs]
            stops.append(float(np.median(over)) if None not in over else None)
            brake_rms.append(float(np.median([m["slip_rms_error"] for m in runs])))
            locks += [m["max_wheel_locked_s"] for m in runs]
        one = len(stops) == 1  # a one-stop protocol: its figures as numbers
        row[f"{SCENARIOS[1]}_slip_rms_error"] = brake_rms[0] if one else brake_rms
        row["stopping_distance_over_ideal"] = stops[0] if one else stops
        finite = None not in stops and all(np.isfinite(stops))
        cost = cost + sum(stops) if finite else None
    row["max_wheel_locked_s"] = max(locks)
    row["objective"] = cost if cost is not None and max(locks) <= how.lock_limit_s else None
    return row


def main(argv: list[str]) -> int:
    controller = argv[0] if argv else "pid"
    rows = []
    for settings in candidates(controller):
        rows.append(score(controller, settings))
        print(jsonio.dumps(rows[-1]), flush=True)
    best = min((r for r in rows if r["objective"] is not None), key=lambda r: r["objective"])
    print(jsonio.dumps({"best": best}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
