"""The reference path through a cone course: the least peak lateral acceleration that keeps
the car's whole footprint clear of every cone, found by convex optimisation.

Formulation. The path of the centre of mass is y(x) over stations x_k spaced ``STATION_M``
apart, from ``RUN_IN_M`` before the first cone to ``RUN_OUT_M`` after the last; straight at
both ends (y' = y'' = 0), so it joins the straight run-up and run-out. The course is driven
at its entry speed v, so the lateral acceleration is v^2 y'' (second differences, an upper
bound of the curvature y'' / (1 + y'^2)^1.5) and the lateral jerk v^3 y'''. Two stages:

1. min  v^2 max|y''| + ``LAG_S`` v^3 max|y'''|  (a linear programme). A car's lateral
   acceleration lags its steering by about 0.15 s, so a path whose curvature switches
   faster than that cannot be followed; with ``LAG_S`` = 0.15 s the objective is the peak
   lateral acceleration a lagging car would need. (The pure peak, LAG_S = 0, switches the
   curvature from +t to -t between two stations and was tracked to 0.4 m.)
2. among the paths within ``SLACK`` of both peaks, the least sum of y'''^2 (the smoothest
   steering), a QP.

Both are solved by Clarabel, a maintained interior-point solver for convex QPs (OSQP's ADMM
did not converge on the first stage's LP in 20 000 iterations). Its reduced-accuracy status
(AlmostSolved, met by the second stage on ISO 3888 at 50-60 km/h) is taken when the point
meets every constraint to ``FEASIBLE_TOL``; otherwise the second stage falls back to the
first stage's path.

Constraints. The body is a rectangle of half length L and half width W, yawed by
psi = chi - beta (chi = atan y' the path's heading, beta the sideslip). A cone at
(x_c, y_c) passed with the cone on the car's left (side +1) is clear of the body's side
when, at every station with |x_c - x_k| <= L + r + margin + 0.3 m (d = x_c - x_k),

    y_c - y_k - d tan(psi_k) >= (W + r + margin) sec(psi_k),

mirrored for side -1; r is the cone radius and ``margin`` the allowance for the driver's
tracking error. With tan(psi) = y' - beta (1 + y'^2) this is linear in y once the secant
and beta are fixed: the first pass takes beta = 0 and sec = 1; the second takes both from
the first pass's path, beta from the car's single-track model driven along it
(``mjslip.vehicle.single_track``: at 60 km/h on ISO 3888-2 the default car's body yaws 3-4
deg off its path, which swings its corners by 0.15 m). More passes do not converge where
the course is near the car's limit (more curvature, more sideslip, more curvature), so
there are two. The body also stays on the road (``road_y_m``, inset by W + margin).

A course is *feasible* at a speed when its least peak lateral acceleration is at most the
road's mu g (no car holds more in steady state); otherwise the path is still the least
demanding one and the verdict says how much it asks. A course the footprint cannot pass
at all (a gate narrower than the body) has no path: the verdict says so. Results are cached
per course, speed and car.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import clarabel
from scipy import sparse
from scipy.interpolate import CubicSpline

from mjslip.constants import GRAVITY_MPS2
from mjslip.protocols.path import STEP_M, Path
from mjslip.vehicle.single_track import PlannedMotion, sideslip_along

FEASIBLE_TOL = 1e-9
"""Largest constraint violation (m, or its derivative units) of a reduced-accuracy solution
that is still taken."""
STATION_M = 0.5
RUN_IN_M = 25.0
RUN_OUT_M = 25.0
RUN_UP_M = 60.0
"""Straight before the optimised part (where the car starts), m."""
SLACK = 0.02
"""Stage 2 may spend this fraction of the least peak curvature on smoothness."""
BESIDE_EXTRA_M = 0.3
"""Stations this much beyond L + r still constrain a cone (the yawed body's along-shift)."""
PASSES = 2
LAG_S = 0.15
"""The car's lateral-acceleration lag behind its path, s: the weight of the peak jerk."""


@dataclasses.dataclass(frozen=True)
class CoursePath:
    path: Path | None
    """The optimised reference path; None when no path clears the cones."""
    peak_curvature_1pm: float
    peak_ay_g: float
    """v^2 max |y''| / g at the entry speed; NaN without a path."""
    peak_jerk_g_per_s: float
    """v^3 max |dy''/dx|: the peak lateral jerk at the entry speed, g/s."""
    feasible: bool
    verdict: str


def solve(cones, sides, cone_radius_m: float, margin_m: float, speed_mps: float, params,
          mu: float, road_y_m: tuple[float, float], lag_s: float = LAG_S) -> CoursePath:
    """The course path (module doc) for the car ``params`` (a ``VehicleParams``). ``sides``:
    +1 where a cone is passed on the car's left, -1 on its right; ``road_y_m``: the road's
    edges (y), which the body stays within."""
    key = (tuple(map(tuple, cones)), tuple(sides), float(cone_radius_m), float(margin_m),
           round(float(speed_mps), 6), _car_key(params), float(mu),
           tuple(map(float, road_y_m)), float(lag_s))
    if key not in _CACHE:
        if len(_CACHE) >= CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = _solve(np.asarray(cones, dtype=float), np.asarray(sides, dtype=float),
                             cone_radius_m + margin_m, margin_m, float(speed_mps), params,
                             float(mu), road_y_m, lag_s)
    return _CACHE[key]


_CACHE: dict = {}
CACHE_SIZE = 256


def _car_key(params) -> tuple:
    return (params.tyre_model, repr(params.tyre),
            tuple(sorted((k, str(v)) for k, v in params.summary().items())))


def _solve(pts, side, clearance, margin, speed, params, mu, road, lag) -> CoursePath:
    half_width = params.body_half_width_m
    x = np.arange(pts[:, 0].min() - RUN_IN_M, pts[:, 0].max() + RUN_OUT_M + STATION_M / 2,
                  STATION_M)
    slope, beta, y = np.zeros(len(x)), np.zeros(len(x)), None
    for n_pass in range(1, PASSES + 1):
        rows = _cone_rows(x, pts, side, clearance, params.body_half_length_m, half_width,
                          slope, beta)
        found = _optimise(len(x), _with_road(rows, road, half_width + margin), speed, lag)
        if found is None:
            break
        y, slope = found, np.gradient(found, STATION_M)
        path = _as_path(x, y)
        if n_pass == PASSES or speed * speed * _peak_curvature(y) > mu * GRAVITY_MPS2:
            break  # the last pass; or past the road's limit, where the sideslip means nothing
        inside = (path.x >= x[0]) & (path.x <= x[-1])
        beta = np.interp(x, path.x[inside], sideslip_along(
            path.x[inside], path.y[inside], speed, PlannedMotion(params, mu, 0.01)))
    if y is None:
        return CoursePath(None, np.nan, np.nan, np.nan, False,
                          f"not feasible: no path keeps the body ({2 * half_width:.2f} m wide, "
                          f"{margin:g} m margin) clear of every cone")
    peak = _peak_curvature(y)
    peak_g = speed * speed * peak / GRAVITY_MPS2
    jerk_g = speed ** 3 * float(np.abs(np.diff(y, 3)).max()) / STATION_M ** 3 / GRAVITY_MPS2
    at = f"{speed * 3.6:.0f} km/h"
    feasible = peak_g <= mu
    keeping = f"the least demanding path {margin:g} m clear of every cone asks {peak_g:.2f} g at {at}"
    verdict = (f"feasible: {keeping}, the road gives {mu:g} g" if feasible else
               f"not feasible: {keeping}, more than the road's {mu:g} g")
    return CoursePath(path, peak, peak_g, jerk_g, feasible, verdict)


def _peak_curvature(y: np.ndarray) -> float:
    """max |y''| on the stations, 1/m."""
    return float(np.abs(np.diff(y, 2)).max() / STATION_M ** 2)


def _operators(n: int):
    """Second and third differences (per m^2, m^3)."""
    h = STATION_M
    d2 = sparse.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(n - 2, n)) / h ** 2
    d3 = sparse.diags([-1.0, 3.0, -3.0, 1.0], [0, 1, 2, 3], shape=(n - 3, n)) / h ** 3
    return d2.tocsr(), d3.tocsr()


def _cone_rows(x, pts, sides, clearance, half_length, half_width, slope, beta):
    """Rows A y >= b of the cone constraints (module doc)."""
    h, n = STATION_M, len(x)
    reach = half_length + clearance + BESIDE_EXTRA_M
    rows, cols, vals, rhs = [], [], [], []
    r = 0
    for (xc, yc), side in zip(pts, sides):
        for k in np.flatnonzero(np.abs(x - xc) <= reach):
            if k == 0 or k == n - 1:
                continue
            d = xc - x[k]
            # -side (y_k + d y'_k) >= (W + c) sec(psi_k) - side (y_c + d beta_k (1 + y'_k^2))
            for j, c in ((k, 1.0), (k + 1, d / (2 * h)), (k - 1, -d / (2 * h))):
                rows.append(r)
                cols.append(j)
                vals.append(-side * c)
            rhs.append((half_width + clearance) * np.sqrt(1 + slope[k] ** 2)
                       - side * (yc + d * beta[k] * (1 + slope[k] ** 2)))
            r += 1
    return sparse.csr_matrix((vals, (rows, cols)), shape=(r, n)), np.asarray(rhs)


def _with_road(rows, road, inset_m: float):
    """Add road_lo + inset <= y_k <= road_hi - inset to the rows A y >= b."""
    a, b = rows
    n = a.shape[1]
    eye = sparse.eye(n, format="csr")
    return (sparse.vstack([a, eye, -eye]).tocsr(),
            np.concatenate([b, np.full(n, road[0] + inset_m), np.full(n, inset_m - road[1])]))


def _optimise(n: int, cone_rows, speed: float, lag_s: float):
    """The two stages (module doc) on n stations; y, or None if no path clears the cones."""
    cones_a, cones_b = cone_rows
    d2, d3 = _operators(n)
    flat = sparse.csr_matrix(([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0],
                              ([0, 0, 1, 1, 2, 2, 3, 3], [0, 1, 1, 2, n - 1, n - 2, n - 2, n - 3])),
                             shape=(4, n))
    # Stage 1: variables (y, t, j); min v^2 t + lag v^3 j with |D2 y| <= t, |D3 y| <= j.
    t_col = sparse.csr_matrix(np.ones((n - 2, 1)))
    j_col = sparse.csr_matrix(np.ones((n - 3, 1)))
    no_t, no_j = sparse.csr_matrix((n - 3, 1)), sparse.csr_matrix((n - 2, 1))
    no_tj = sparse.csr_matrix((cones_a.shape[0], 2))
    first = _run(sparse.csc_matrix((n + 2, n + 2)),
                 np.r_[np.zeros(n), speed ** 2, lag_s * speed ** 3],
                 sparse.hstack([flat, sparse.csr_matrix((4, 2))]),
                 sparse.vstack([sparse.hstack([d2, -t_col, no_j]),
                                sparse.hstack([-d2, -t_col, no_j]),
                                sparse.hstack([d3, no_t, -j_col]),
                                sparse.hstack([-d3, no_t, -j_col]),
                                sparse.hstack([-cones_a, no_tj])]),
                 np.concatenate([np.zeros(2 * (n - 2) + 2 * (n - 3)), -cones_b]))
    if first is None:
        return None
    t_max, j_max = (1 + SLACK) * first[n], (1 + SLACK) * first[n + 1]
    # Stage 2: variables y; min h |D3 y|^2 within (1 + SLACK) of stage 1's peaks.
    second = _run(2.0 * STATION_M * (d3.T @ d3), np.zeros(n), flat,
                  sparse.vstack([d2, -d2, d3, -d3, -cones_a]),
                  np.concatenate([np.full(2 * (n - 2), t_max), np.full(2 * (n - 3), j_max),
                                  -cones_b]))
    return first[:n] if second is None else second


def _run(p, q, equal, below, below_rhs):
    """Clarabel (interior point) on min x'Px/2 + q'x, equal x = 0, below x <= below_rhs."""
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    a = sparse.vstack([equal, below]).tocsc()
    b = np.concatenate([np.zeros(equal.shape[0]), below_rhs])
    cones = [clarabel.ZeroConeT(equal.shape[0]), clarabel.NonnegativeConeT(below.shape[0])]
    solution = clarabel.DefaultSolver(sparse.triu(p).tocsc(), q, a, b, cones, settings).solve()
    status = str(solution.status)
    x = np.asarray(solution.x)
    # "AlmostSolved" (reduced accuracy, met on ISO 3888 near the car's limit) is taken when
    # the point meets every constraint: what the path needs is feasibility, not the last
    # digit of the objective.
    if status == "AlmostSolved" and np.isfinite(x).all() and (
            np.abs(equal @ x).max(initial=0.0) <= FEASIBLE_TOL
            and (below @ x - below_rhs).max(initial=0.0) <= FEASIBLE_TOL):
        return x
    if status != "Solved":
        return None
    return x


def _as_path(x, y) -> Path:
    """Run-up straight, the optimised stations (a C2 spline), run-out straight."""
    fine = np.arange(x[0] - RUN_UP_M, x[-1] + 200.0 + STEP_M / 4, STEP_M / 2)
    spline = CubicSpline(x, y, bc_type="clamped")
    yy = np.where(fine < x[0], y[0], np.where(fine > x[-1], y[-1],
                                                spline(np.clip(fine, x[0], x[-1]))))
    return Path.from_xy(fine, yy)
