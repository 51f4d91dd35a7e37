"""Where a slip controller holds each wheel: the slip ratio of the tyre's force peak.

One map for every scored controller (``abs-rules``, ``pid``, ``esc-rules``, ``narma-l2``) and
for the score (``mjslip.runs.metrics.slip_control``): the slip ratio at which the car's own
tyre law (``mjslip.vehicle.tyres``, pure longitudinal slip) gives its largest drive force
(traction) and its largest brake force (braking), as a function of the road's friction and
the wheel's load. It is found numerically once per car: the law is evaluated on a grid of
friction (``MU_GRID``) and load (``LOAD_GRID``, in units of the wheel's static load), by a coarse
slip grid and a golden-section search; between grid points the map is bilinear.

A controller feeds it estimates only: the friction sensor's ``sensor_mu`` and the wheel's
estimated load (``estimated_loads``): the static load plus the load transfer the
accelerometer gives, longitudinal m ax h / l shared by the two wheels of an axle, lateral
m ay h / t on each axle in the share of its static load (a rigid body: the roll stiffness
split is not known to the controller). The score feeds it the truth (``mu_{w}``,
``fz_{w}_n``).
"""

from __future__ import annotations

import functools

import numpy as np

from mjslip.vehicle import tyres
from mjslip.vehicle.native import njit
from mjslip.vehicle.params import FRONT, LEFT

MU_GRID = np.round(np.arange(0.05, 1.55, 0.05), 2)
LOAD_GRID = np.round(np.arange(0.1, 3.01, 0.1), 2)
SLIP_STEP = 0.004
SLIP_MAX = 0.6
MIN_LOAD_SHARE = 0.1
"""The estimated load is held at or above this share of the static load."""
_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def _peak(model, tyre, fz0: float, sign: float) -> np.ndarray:
    """The slip ratio of the largest |Fx| on (MU_GRID, LOAD_GRID), sign +1 traction, -1 braking:
    the best point of a coarse slip grid, then a golden-section search between its
    neighbours (every cell at once)."""
    mu, share = (a.ravel() for a in np.meshgrid(MU_GRID, LOAD_GRID, indexing="ij"))
    fz = fz0 * share

    def force(kappa):  # kappa (cells, n) -> sign * Fx
        n = kappa.shape[1]
        fx, _ = model.forces(sign * kappa.ravel(), np.zeros(kappa.size), np.repeat(fz, n),
                             np.repeat(mu, n), np.full(kappa.size, fz0), tyre)
        return sign * fx.reshape(kappa.shape)

    grid = np.arange(1, int(round(SLIP_MAX / SLIP_STEP)) + 1) * SLIP_STEP
    best = np.argmax(force(np.broadcast_to(grid, (len(mu), len(grid)))), axis=1)
    low = np.maximum(best * SLIP_STEP, 0.0)  # grid[best] - one step
    high = (best + 2) * SLIP_STEP
    for _ in range(40):
        a = high - _GOLDEN * (high - low)
        b = low + _GOLDEN * (high - low)
        left = force(np.stack([a, b], axis=1))
        keep_low = left[:, 0] >= left[:, 1]
        high = np.where(keep_low, b, high)
        low = np.where(keep_low, low, a)
    return (sign * (low + high) / 2).reshape(len(MU_GRID), len(LOAD_GRID))


@functools.cache
def _tables(tyre_model: str, tyre, fz0_front: float, fz0_rear: float):
    model = tyres.get(tyre_model)
    tables = {}
    for axle, fz0 in (("front", fz0_front), ("rear", fz0_rear)):
        tables[axle] = (_peak(model, tyre, fz0, 1.0), _peak(model, tyre, fz0, -1.0))
    return tables


class PeakSlip:
    """The peak-slip map of one car, per wheel (fl, fr, rl, rr): ``at`` for a controller's
    tick, ``table`` for a log."""

    def __init__(self, params):
        self.params = params
        fz0 = params.static_load_n
        tables = _tables(params.tyre_model, params.tyre, float(fz0[0]), float(fz0[2]))
        # (wheel, mu, load) for traction and for braking.
        self.traction = np.stack([tables["front" if f else "rear"][0] for f in FRONT])
        self.braking = np.stack([tables["front" if f else "rear"][1] for f in FRONT])
        self.fz0 = fz0
        # estimated_loads' coefficients (the module doc): load = fz0 + per_ax ax + per_ay ay.
        p = params
        length = p.wheelbase_m
        axle_share = np.where(FRONT, p.cg_to_rear_axle_m, p.cg_to_front_axle_m) / length
        track = np.where(FRONT, p.track_m, p.rear_track_m)
        self._per_ax = np.where(FRONT, -1.0, 1.0) * p.mass_kg * p.cg_height_m / length / 2
        self._per_ay = np.where(LEFT, -1.0, 1.0) * p.mass_kg * p.cg_height_m * axle_share / track
        self._min_load = MIN_LOAD_SHARE * fz0

    def estimated_loads(self, ax_mps2: float, ay_mps2: float) -> np.ndarray:
        """Each wheel's load from the static loads and the accelerometer (the module doc), N."""
        return _loads(self.fz0, self._per_ax, self._per_ay, self._min_load, float(ax_mps2),
                      float(ay_mps2))

    def estimated_loads_over(self, ax_mps2: np.ndarray, ay_mps2: np.ndarray) -> np.ndarray:
        """``estimated_loads`` over a log: (ticks, 4), N."""
        ax, ay = (np.asarray(a, dtype=np.float64)[:, None] for a in (ax_mps2, ay_mps2))
        return np.maximum(self.fz0 + self._per_ax * ax + self._per_ay * ay, self._min_load)

    def load_coefficients(self) -> tuple:
        """(fz0, per_ax, per_ay, min_load): load = max(fz0 + per_ax ax + per_ay ay, min_load),
        per wheel, for a compiled caller of ``_loads``."""
        return self.fz0, self._per_ax, self._per_ay, self._min_load

    def grip_nm(self, mu: float, ax_mps2: float, ay_mps2: float) -> np.ndarray:
        """The torque each wheel's tyre can hold, R mu Fz, at the friction estimate and the
        loads estimated from the accelerometer, N m."""
        return self.params.wheel_radius_m * mu * self.estimated_loads(ax_mps2, ay_mps2)

    def at(self, mu: float, ax_mps2: float, ay_mps2: float) -> tuple[np.ndarray, np.ndarray]:
        """What a controller asks each tick: (traction, braking) targets per wheel at the
        friction estimate and the loads estimated from the accelerometer."""
        return _at(self.traction, self.braking, self.fz0, self._per_ax, self._per_ay,
                   self._min_load, float(mu), float(ax_mps2), float(ay_mps2))

    def table(self, mu, load_n) -> tuple[np.ndarray, np.ndarray]:
        """The targets over a log: friction and load per wheel and tick, (4, ticks) each;
        (traction, braking), (4, ticks) each."""
        share = np.asarray(load_n, dtype=np.float64) / self.fz0[:, None]
        return _table(self.traction, self.braking, np.asarray(mu, dtype=np.float64), share)


_MU0, _DMU, _NMU = float(MU_GRID[0]), float(MU_GRID[1] - MU_GRID[0]), len(MU_GRID)
_L0, _DL, _NL = float(LOAD_GRID[0]), float(LOAD_GRID[1] - LOAD_GRID[0]), len(LOAD_GRID)


@njit
def _bilinear(table, w, mu, share):
    """table[w] at (mu, share), bilinear on the uniform grids, clamped to their ends."""
    x = (min(max(mu, _MU0), _MU0 + _DMU * (_NMU - 1)) - _MU0) / _DMU
    y = (min(max(share, _L0), _L0 + _DL * (_NL - 1)) - _L0) / _DL
    i, j = min(int(x), _NMU - 2), min(int(y), _NL - 2)
    u, v = x - i, y - j
    return ((1 - u) * (1 - v) * table[w, i, j] + u * (1 - v) * table[w, i + 1, j]
            + (1 - u) * v * table[w, i, j + 1] + u * v * table[w, i + 1, j + 1])


@njit
def _loads(fz0, per_ax, per_ay, min_load, ax, ay):
    return np.maximum(fz0 + per_ax * ax + per_ay * ay, min_load)


@njit
def _at(traction, braking, fz0, per_ax, per_ay, min_load, mu, ax, ay):
    out_t, out_b = np.empty(4), np.empty(4)
    load = _loads(fz0, per_ax, per_ay, min_load, ax, ay)
    for w in range(4):
        share = load[w] / fz0[w]
        out_t[w] = _bilinear(traction, w, mu, share)
        out_b[w] = _bilinear(braking, w, mu, share)
    return out_t, out_b


@njit
def _table(traction, braking, mu, share):
    out_t, out_b = np.empty(share.shape), np.empty(share.shape)
    for w in range(share.shape[0]):
        for k in range(share.shape[1]):
            out_t[w, k] = _bilinear(traction, w, mu[w, k], share[w, k])
            out_b[w, k] = _bilinear(braking, w, mu[w, k], share[w, k])
    return out_t, out_b
