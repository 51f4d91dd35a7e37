"""Checks shared by the slalom suites: a test module sets NAME, SPACING_M and
WEAVE_M and imports these (``from .slalom_checks import *``)."""

from __future__ import annotations

import numpy as np
import pytest

__all__ = ["grid_run", "default_run", "slalom", "test_course_geometry", "test_log_is_finite",
           "test_metrics_consistent", "test_whole_car_friction_circle",
           "test_passing_run_weaves_and_holds_speed"]

SPEEDS_MU = [(60.0, 1.0), (60.0, 0.8), (80.0, 1.0), (80.0, 0.8)]


@pytest.fixture(scope="module")
def slalom(request):
    """(name, spacing, weave) of the importing module's slalom."""
    m = request.module
    return m.NAME, m.SPACING_M, m.WEAVE_M


@pytest.fixture(scope="module", params=SPEEDS_MU, ids=lambda p: f"{p[0]:g}kmh-mu{p[1]:g}")
def grid_run(request, tools, slalom):
    speed, mu = request.param
    return tools.run(slalom[0], speed_kmh=speed, mu=mu)


@pytest.fixture(scope="module")
def default_run(tools, slalom):
    return tools.run(slalom[0], speed_kmh=60.0, mu=1.0)


def cone_window(run):
    """Ticks while the car is between one spacing before the first cone and one after the last."""
    c = run.scenario.cones
    x = run.log["x_m"]
    return (x >= c.start_x_m - c.spacing_m) & (x <= c.start_x_m + c.count * c.spacing_m)


def test_course_geometry(default_run, slalom):
    _, spacing_m, weave_m = slalom
    sc = default_run.scenario
    cones, knots = sc.course()
    c = sc.cones
    assert len(cones) == c.count == 8
    xs = np.array([p[0] for p in cones])
    assert np.allclose(np.diff(xs), spacing_m) and xs[0] == pytest.approx(c.start_x_m)
    assert all(p[1] == 0.0 for p in cones)
    # The path passes cone i at +weave (i even, first cone on the left) or -weave.
    weave = {k[0]: k[1] for k in knots}
    for i, x in enumerate(xs):
        assert weave[x] == pytest.approx(weave_m * (1 if i % 2 == 0 else -1))


def test_log_is_finite(grid_run, tools):
    tools.assert_log_finite(grid_run.episode)


def test_metrics_consistent(grid_run, tools):
    """cones_hit recounted from the log; passed == (no cone hit and the course completed)."""
    m = grid_run.metrics
    assert m["cones_hit"] == tools.count_cone_hits(grid_run)
    completed = grid_run.log["x_m"].max() >= tools.course_end_x(grid_run.scenario)
    assert m["passed"] == float(m["cones_hit"] == 0 and completed)
    assert np.isfinite(m["max_lateral_deviation_m"]) and m["max_lateral_deviation_m"] >= 0
    if m["passed"]:
        lane_half = grid_run.scenario.road.lane_width_m / 2
        assert m["max_lateral_deviation_m"] < lane_half


def test_whole_car_friction_circle(grid_run, tools):
    """m |a| never exceeds the sum of mu Fz over the wheels (plus a few % for the one-step lag)."""
    assert tools.friction_utilisation(grid_run).max() <= 1.05


def test_passing_run_weaves_and_holds_speed(grid_run, tools):
    """On a passed run: y alternates sign at each cone, speed within 5 %, ay within mu g."""
    m, log, sc = grid_run.metrics, grid_run.log, grid_run.scenario
    if not m["passed"]:
        pytest.skip(f"{sc.speed_kmh:g} km/h, mu {sc.road.mu:g}: the course is not passed "
                    f"({m['cones_hit']:g} cones hit) - an honest failure, checked for "
                    "consistency only")
    x = log["x_m"]
    assert np.all(np.diff(x) > 0), "x must increase through a passed course"
    cones = np.array(sc.course()[0])
    y_at_cones = np.interp(cones[:, 0], x, log["y_m"])
    expected_side = np.where(np.arange(len(cones)) % 2 == 0, 1.0, -1.0)
    assert np.all(np.sign(y_at_cones) == expected_side), y_at_cones
    clear = grid_run.params.body_half_width_m + tools.CONE_RADIUS_M
    assert np.all(np.abs(y_at_cones) > clear), y_at_cones
    window = cone_window(grid_run)
    v = log["vx_mps"][window]
    assert np.all(np.abs(v / sc.speed_mps - 1) < 0.05), (v.min(), v.max(), sc.speed_mps)
    g = tools.G
    assert m["peak_ay_mps2"] <= 1.05 * sc.road.mu * g
    # The weave needs real lateral acceleration in both directions.
    ay = log["ay_mps2"][window]
    assert ay.max() > 0.1 * g and ay.min() < -0.1 * g
    # Yaw rate alternates with the weave: as many sign changes as cones, roughly.
    r = log["yaw_rate_radps"][window]
    big = r[np.abs(r) > 0.3 * np.abs(r).max()]
    changes = np.count_nonzero(np.diff(np.sign(big)) != 0)
    assert changes >= len(cones) - 1
