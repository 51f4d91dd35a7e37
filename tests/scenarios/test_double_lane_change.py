"""double-lane-change: the ISO 3888-2 obstacle-avoidance course in cones, throttle released.

Checked: the course geometry against the standard's table as the
project's reference notes give it (ISO 3888-2: 61 m in sections 12 / 13.5 /
11 / 12.5 / 12 m, lane widths 1.1 w + 0.25, free, w + 1, free,
max(1.3 w + 0.25, 3); the middle lane's right edge 1 m left of the entry
lane's left edge, marked "check" there); the car in the right lane at the
middle of each section; cones_hit recounted from the log and on synthetic
logs; passed consistent; throttle released at the course.

Grid and expected verdicts (the optimised course path, ``mjslip.protocols.course_path``;
60/61 and 73 km/h are what ``mjslip limit`` finds): the default car passes at 50 and up to
60 km/h, the course's goal (there the smoothed path asks 0.91 g), and hits one cone at
61 km/h; at 80 km/h it spins. The bmw320i passes at 70 km/h (the goal) and up to 73 km/h.
The entry speed is the scenario's (no curvature speed limit: ay_max_g = 100).
"""

from __future__ import annotations

import types

import numpy as np
import pytest

from mjslip.runs import metrics as metrics_mod
from support import grid, lane_sections

NAME = "double-lane-change"
GRID = grid(NAME)

# ISO 3888-2, as the reference notes give it.
SECTION_LENGTHS_M = (12.0, 13.5, 11.0, 12.5, 12.0)
COURSE_LENGTH_M = 61.0
MIDDLE_LANE_GAP_M = 1.0


def sections(scenario):
    """[(x_start, x_end, centre_y or None, width)] of ISO 3888-2 for this scenario's w."""
    w, x0 = scenario.cones.vehicle_width_m, scenario.cones.start_x_m
    entry, middle, exit_ = 1.1 * w + 0.25, w + 1.0, max(1.3 * w + 0.25, 3.0)
    offset = entry / 2 + MIDDLE_LANE_GAP_M + middle / 2
    lanes = [(0.0, entry), (None, 0), (offset, middle), (None, 0), (0.0, exit_)]
    return lane_sections(x0, SECTION_LENGTHS_M, lanes)


def test_course_geometry_follows_iso_3888_2(default_run, tools):
    sc = default_run.scenario
    cones = default_run.plan.cones
    secs = sections(sc)
    assert secs[-1][1] - secs[0][0] == pytest.approx(COURSE_LENGTH_M)
    assert default_run.plan.course_end_x_m == pytest.approx(sc.cones.start_x_m + COURSE_LENGTH_M)
    for x_start, x_end, centre, width in secs:
        inside = (cones[:, 0] >= x_start - 1e-9) & (cones[:, 0] <= x_end + 1e-9)
        if centre is None:  # free sections hold no cones strictly inside
            strict = (cones[:, 0] > x_start + 1e-9) & (cones[:, 0] < x_end - 1e-9)
            assert not strict.any()
            continue
        ys = cones[inside, 1]
        left, right = ys[ys > centre], ys[ys < centre]
        assert len(left) == len(right) >= 2
        # Cone centres sit one radius outside the lane edge.
        assert left.min() - right.max() - 2 * tools.CONE_RADIUS_M == pytest.approx(width)
        assert (left.min() + right.max()) / 2 == pytest.approx(centre)
    # The offset lane's right edge lies 1 m left of the entry lane's left edge (check).
    entry, middle = secs[0], secs[2]
    assert (middle[2] - middle[3] / 2) - (entry[2] + entry[3] / 2) == pytest.approx(1.0)


def test_log_is_finite(grid_run, tools):
    tools.assert_log_finite(grid_run.episode)


def test_expected_verdict(grid_run, tools):
    tools.assert_verdict(grid_run)


def test_car_in_each_lane_at_section_middles(grid_run):
    """At the middle of each coned section the centre of mass is inside that lane (a point
    expected to lose control is out of its lanes, and its verdict must say it failed)."""
    if grid_run.case.expect["lost_control"]:
        assert not grid_run.metrics["passed"]
        return
    log = grid_run.log
    for x_start, x_end, centre, width in sections(grid_run.scenario):
        if centre is None:
            continue
        y = np.interp((x_start + x_end) / 2, log["x_m"], log["y_m"])
        assert abs(y - centre) < width / 2, (x_start, y, centre)


def test_metrics_consistent(grid_run, tools):
    m = grid_run.metrics
    assert m["cones_hit"] == tools.count_cone_hits(grid_run)
    end_x = grid_run.scenario.cones.start_x_m + COURSE_LENGTH_M
    completed = grid_run.log["x_m"].max() >= end_x
    assert completed
    assert m["passed"] == float(m["cones_hit"] == 0 and completed)
    assert 0 <= m["max_lateral_deviation_m"] < np.inf
    if m["peak_abs_beta_rad"] < 0.3:  # in control: it stays near its path
        assert m["max_lateral_deviation_m"] < 1.5


def test_throttle_released_at_the_course(grid_run):
    log, sc = grid_run.log, grid_run.scenario
    # GNSS x is noisy (a few cm): allow a tick either side of the line.
    past = log["x_m"] > sc.reference.coast_from_x_m + 0.5
    for w in ("fl", "fr", "rl", "rr"):
        assert np.all(log[f"torque_cmd_{w}_nm"][past] == 0.0)
    v = log["vx_mps"][past]
    assert v.max() <= v[0] + 0.05


def test_no_more_lateral_acceleration_than_friction(grid_run, tools):
    assert tools.friction_utilisation(grid_run).max() <= 1.05
    # While in control; a car that has spun can hit a bump stop, and the load
    # spike (with its tyre force) briefly exceeds mu m g. The bound is the tyre's own peak
    # side force over its load on this road (the tyre law's maximum over slip angle, at the
    # static load): mu for the seed car, 1.049 mu for the BMW's PAC2002 tyre (p_dy1).
    from mjslip.vehicle import tyres
    p = grid_run.params
    law, fz0 = tyres.get(p.tyre_model), float(p.static_load_n[0])
    mu = grid_run.scenario.road.mu
    tan_alpha = np.tan(np.radians(np.linspace(0.0, 30.0, 601)))
    _, fy = law.forces(np.zeros_like(tan_alpha), tan_alpha, fz0, mu, fz0, p.tyre)
    peak = float(np.max(np.abs(fy))) / fz0
    log = grid_run.log
    in_control = np.cumprod(np.abs(log["beta_rad"]) < 0.3).astype(bool)
    assert np.abs(log["ay_mps2"][in_control]).max() <= 1.05 * peak * tools.G


def test_course_entered_at_the_scenario_speed(default_run):
    log, sc = default_run.log, default_run.scenario
    v_entry = np.interp(sc.cones.start_x_m, log["x_m"], log["vx_mps"])
    assert v_entry == pytest.approx(sc.speed_mps, rel=0.05)


# --- cones_hit on synthetic logs ------------------------------------------------------------

def synthetic_log(x, y, yaw):
    x = np.asarray(x, dtype=float)
    return {"x_m": x, "y_m": np.broadcast_to(np.asarray(y, float), x.shape).copy(),
            "yaw_rad": np.broadcast_to(np.asarray(yaw, float), x.shape).copy()}


def with_points(run, points):
    """A stand-in plan with these cones and the run's car (metrics read only these)."""
    return types.SimpleNamespace(cones=np.asarray(points, dtype=float).reshape(-1, 2),
                                 params=run.params)


def test_cones_hit_synthetic_straight_pass(default_run):
    """A car driving straight through a cone hits it; passing 1 m clear of it does not."""
    p = default_run.params
    sc = with_points(default_run, [(50.0, 0.0)])
    x = np.arange(0.0, 100.0, 0.1)
    through = metrics_mod.cones_hit(synthetic_log(x, 0.0, 0.0), sc)
    assert through["cones_hit"] == 1.0
    # Driving through its centre: the disc is inside the body by a radius plus a half width.
    assert through["cone_margin_m"] == pytest.approx(-(p.body_half_width_m + 0.15))
    clear_y = p.body_half_width_m + 0.15 + 1.0
    for side in (1.0, -1.0):
        assert metrics_mod.cones_hit(synthetic_log(x, side * clear_y, 0.0), sc)["cones_hit"] == 0
    # Just touching (the disc 1 cm into the body's side) counts; 1 cm clear does not.
    inside = p.body_half_width_m + 0.15 - 0.01
    outside = p.body_half_width_m + 0.15 + 0.01
    assert metrics_mod.cones_hit(synthetic_log(x, inside, 0.0), sc)["cones_hit"] == 1
    assert metrics_mod.cones_hit(synthetic_log(x, outside, 0.0), sc)["cones_hit"] == 0


def test_cones_hit_synthetic_counts_each_cone_once(default_run):
    sc = with_points(default_run, [(20.0, 0.0), (40.0, 0.0), (60.0, 5.0)])
    x = np.arange(0.0, 100.0, 0.05)  # many ticks overlap each cone: each counts once
    assert metrics_mod.cones_hit(synthetic_log(x, 0.0, 0.0), sc)["cones_hit"] == 2


def test_cones_hit_synthetic_uses_the_heading(default_run):
    """A car driving along +y (yaw 90 deg) is 1.76 m wide in x and 4.5 m long in y."""
    p = default_run.params
    y = np.arange(-50.0, 50.0, 0.1)
    sideways = p.body_half_width_m + 0.15 + 0.3  # clear of its side, within its half length
    sc = with_points(default_run, [(sideways, 0.0)])
    log = {"x_m": np.zeros_like(y), "y_m": y, "yaw_rad": np.full_like(y, np.pi / 2)}
    assert metrics_mod.cones_hit(log, sc)["cones_hit"] == 0
    log_yaw0 = {"x_m": np.zeros(1), "y_m": np.zeros(1), "yaw_rad": np.zeros(1)}
    # Same cone against a car at rest with yaw 0: within its half length along x, a hit.
    assert metrics_mod.cones_hit(log_yaw0, sc)["cones_hit"] == 1


def test_cones_hit_synthetic_no_cones(default_run):
    sc = with_points(default_run, [])
    log = synthetic_log(np.arange(0.0, 10.0, 1.0), 0.0, 0.0)
    assert metrics_mod.cones_hit(log, sc)["cones_hit"] == 0.0
