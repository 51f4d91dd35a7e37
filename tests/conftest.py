"""Shared fixtures for the vehicle-core suites.

Every test runs the real MuJoCo simulation (no mocks). Runs are short and
memoised per process, so several tests can assert different properties of
one episode without paying for it twice. numba compiles the hot path once per
process (cached on disk), so the first simulation of a session is slower.
"""

from __future__ import annotations

import numpy as np

from mjslip import run as run_mod
from mjslip import scenario as scenario_mod
from mjslip.params import WHEELS

#: Columns that are NaN by design when no estimator is attached.
UNESTIMATED_COLUMNS = ("beta_hat_rad",)

_RUN_CACHE: dict = {}


def simulate_straight(speed_kmh: float = 80.0, mu: float | None = None,
                      sets: tuple[str, ...] = (), seed: int = 0):
    """Load the ``straight`` scenario with overrides and simulate it (memoised).

    Returns (scenario, episode, car). Callers must not mutate the episode.
    """
    key = (speed_kmh, mu, tuple(sets), seed)
    if key not in _RUN_CACHE:
        sc = scenario_mod.load("straight", speed_kmh=speed_kmh, mu=mu, sets=list(sets))
        episode, car = run_mod.simulate(sc, seed)
        _RUN_CACHE[key] = (sc, episode, car)
    return _RUN_CACHE[key]


def assert_log_finite(episode) -> None:
    """Every logged value is finite, except the estimate columns (NaN: no estimator)."""
    keep = [i for i, c in enumerate(episode.columns) if c not in UNESTIMATED_COLUMNS]
    table = episode.table[:, keep]
    bad = ~np.isfinite(table)
    if bad.any():
        rows, cols = np.nonzero(bad)
        names = sorted({episode.columns[keep[c]] for c in cols})
        raise AssertionError(f"non-finite values in {names} (first at row {rows[0]})")


def total_fz(log: dict[str, np.ndarray]) -> np.ndarray:
    return sum(log[f"fz_{w}_n"] for w in WHEELS)

