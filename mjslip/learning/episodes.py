"""Training and test data: the episodes of a sweep, or one run's log, as numpy columns.

An ``Episode`` is one run: its grid point (scenario, speed, mu, seed) and
its log columns as float64 arrays, one row per control tick.
``mjslip.lab.datasets.from_sweep`` reads the episodes of a sweep (through
``mjslip.data.load``, the one log reader: ``mjslip.runs.logs``).

``Estimator.fit`` takes a list of episodes; ``mjslip.estimators.inputs_of``
builds an estimator's input matrix from one (commands taken a tick late,
as the running estimator sees them).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjslip.errors import UserError


@dataclasses.dataclass(frozen=True)
class Episode:
    """One run's grid point and log columns (float64, one row per tick)."""

    id: str
    scenario: str
    speed_kmh: float
    mu: float
    seed: int
    columns: dict[str, np.ndarray]
    vehicle: str = "seed000"
    """The vehicle preset that drove it (a model trained for one car is scored on its own)."""
    noise: str = "default"
    """The sensor noise model of its readings."""

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise UserError(f"episode {self.id}: no log column {name!r}") from None

    def __len__(self) -> int:
        return len(self.columns["t_s"])
