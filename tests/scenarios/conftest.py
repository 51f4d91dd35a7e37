"""Shared fixtures for the per-scenario suites (one module per file in ``scenarios/``).

Every module runs its scenario at one or more grid points (speed km/h, mu)
with the real simulation, no mocks: ``mjslip.scenario.load`` then
``mjslip.run.simulate``. Runs are memoised per process (``sim`` below), so
module-scoped fixtures and several tests share one episode.

The helpers are offered through the session fixture ``tools`` (a pytest
conftest is not importable by the test modules), and are written from the
documented definitions, not by calling the code under test, so that they
can recompute what the metrics report.
"""

from __future__ import annotations

import dataclasses
import types

import numpy as np
import pytest

from mjslip import metrics as metrics_mod
from mjslip import run as run_mod
from mjslip import scenario as scenario_mod
from mjslip.courses import CONE_RADIUS_M
from mjslip.params import GRAVITY_MPS2, WHEELS

#: Columns that are NaN by design when no estimator is attached.
UNESTIMATED_COLUMNS = ("beta_hat_rad",)


@dataclasses.dataclass(frozen=True)
class Run:
    """One simulated episode of a scenario and what a test needs from it."""

    scenario: scenario_mod.Scenario
    episode: object
    car: object
    seed: int

    @property
    def params(self):
        return self.car.params

    @property
    def log(self) -> dict[str, np.ndarray]:
        return self.episode.as_dict()

    @property
    def metrics(self) -> dict[str, float]:
        return metrics_mod.compute(self.log, self.scenario, self.car.params)


_RUNS: dict = {}


def run_scenario(name: str, speed_kmh: float | None = None, mu: float | None = None,
                 sets: tuple[str, ...] | list[str] = (), seed: int = 0) -> Run:
    """Load and simulate a scenario (memoised on all arguments). Do not mutate the result."""
    key = (name, speed_kmh, mu, tuple(sets), seed)
    if key not in _RUNS:
        sc = scenario_mod.load(name, speed_kmh=speed_kmh, mu=mu, sets=list(sets))
        episode, car = run_mod.simulate(sc, seed)
        _RUNS[key] = Run(sc, episode, car, seed)
    return _RUNS[key]


def fresh_run(name: str, speed_kmh=None, mu=None, sets=(), seed: int = 0) -> Run:
    """Like ``run_scenario`` but never memoised (for determinism checks)."""
    sc = scenario_mod.load(name, speed_kmh=speed_kmh, mu=mu, sets=list(sets))
    episode, car = run_mod.simulate(sc, seed)
    return Run(sc, episode, car, seed)


# --- helpers ---------------------------------------------------------------------------------

def assert_log_finite(episode) -> None:
    """Every logged value is finite, except the estimate columns (NaN: no estimator)."""
    keep = [i for i, c in enumerate(episode.columns) if c not in UNESTIMATED_COLUMNS]
    bad = ~np.isfinite(episode.table[:, keep])
    if bad.any():
        rows, cols = np.nonzero(bad)
        names = sorted({episode.columns[keep[c]] for c in cols})
        raise AssertionError(f"non-finite values in {names} (first at row {rows[0]})")


def project(path, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(arc length, lateral offset left positive) of every point, followed along the path."""
    s_hint, s_out, lat_out = None, np.empty(len(x)), np.empty(len(x))
    for i, (xi, yi) in enumerate(zip(x, y)):
        s_hint, lat = path.project(float(xi), float(yi), s_hint)
        s_out[i], lat_out[i] = s_hint, lat
    return s_out, lat_out


def cone_gaps(log, cones, half_length_m: float, half_width_m: float) -> np.ndarray:
    """(ticks, cones) distance from each cone centre to the body rectangle, m.

    Written from the rectangle's definition (centre at the CoM, axes along
    the yaw), independently of ``mjslip.metrics.cones_hit``.
    """
    cones = np.asarray(cones, dtype=float).reshape(-1, 2)
    out = np.empty((len(log["x_m"]), len(cones)))
    heading = np.stack([np.cos(log["yaw_rad"]), np.sin(log["yaw_rad"])], -1)
    normal = np.stack([-np.sin(log["yaw_rad"]), np.cos(log["yaw_rad"])], -1)
    centre = np.stack([log["x_m"], log["y_m"]], -1)
    for j, cone in enumerate(cones):
        rel = cone[None, :] - centre
        along = np.abs(np.einsum("ij,ij->i", rel, heading))
        across = np.abs(np.einsum("ij,ij->i", rel, normal))
        out[:, j] = np.hypot(np.clip(along - half_length_m, 0, None),
                             np.clip(across - half_width_m, 0, None))
    return out


def count_cone_hits(run: Run) -> int:
    cones = run.scenario.course()[0]
    if not len(cones):
        return 0
    gaps = cone_gaps(run.log, cones, run.params.body_half_length_m, run.params.body_half_width_m)
    return int(np.count_nonzero((gaps < CONE_RADIUS_M).any(axis=0)))


def course_end_x(scenario) -> float:
    """x where a cone course ends (the last knot before the run-out)."""
    knots = scenario.course()[1]
    return knots[-2][0]


def friction_utilisation(run: Run) -> np.ndarray:
    """Per tick: m |a_horizontal| / sum(mu_w Fz_w), the whole car's friction circle."""
    log = run.log
    grip = sum(log[f"mu_{w}"] * log[f"fz_{w}_n"] for w in WHEELS)
    accel = np.hypot(log["ax_mps2"], log["ay_mps2"])
    return run.params.mass_kg * accel / np.maximum(grip, 1.0)


def wheel_array(log, quantity: str) -> np.ndarray:
    """(4, ticks) of a per-wheel column, e.g. ``slip_ratio_{w}`` or ``fz_{w}_n``."""
    return np.array([log[quantity.format(w=w)] for w in WHEELS])


def lane_sections(x0: float, lengths, lanes) -> list[tuple]:
    """[(x_start, x_end, centre_y or None, width)] from section lengths and (centre, width)."""
    out, x = [], x0
    for length, (centre, width) in zip(lengths, lanes):
        out.append((x, x + length, centre, width))
        x += length
    return out


TOOLS = types.SimpleNamespace(
    run=run_scenario, fresh_run=fresh_run, assert_log_finite=assert_log_finite,
    project=project, cone_gaps=cone_gaps, count_cone_hits=count_cone_hits,
    course_end_x=course_end_x, friction_utilisation=friction_utilisation,
    wheel_array=wheel_array, lane_sections=lane_sections, G=GRAVITY_MPS2, WHEELS=WHEELS, CONE_RADIUS_M=CONE_RADIUS_M)


@pytest.fixture(scope="session")
def tools() -> types.SimpleNamespace:
    """Helpers: ``tools.run(name, speed_kmh, mu, sets, seed)`` (memoised) and the checks above."""
    return TOOLS
