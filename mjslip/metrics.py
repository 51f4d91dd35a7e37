"""Metrics of a run: dicts of named scalars computed from the log.

``basic`` runs for every scenario; ``EXTRA`` holds the metrics a scenario
may ask for by name in its ``metrics`` list.
"""

from __future__ import annotations

import numpy as np

from mjslip.courses import CONE_RADIUS_M
from mjslip.params import WHEELS, VehicleParams


def basic(log: dict[str, np.ndarray]) -> dict[str, float]:
    slip = np.array([log[f"slip_ratio_{w}"] for w in WHEELS])
    angle = np.array([log[f"slip_angle_{w}_rad"] for w in WHEELS])
    moving = np.hypot(log["vx_mps"], log["vy_mps"]) > 1.0
    return {
        "peak_ay_mps2": float(np.max(np.abs(log["ay_mps2"]))),
        "peak_abs_beta_rad": float(np.max(np.abs(log["beta_rad"]))),
        "peak_yaw_rate_radps": float(np.max(np.abs(log["yaw_rate_radps"]))),
        "max_abs_slip_ratio": float(np.max(np.abs(slip[:, moving]))) if moving.any() else 0.0,
        "max_abs_slip_angle_rad": float(np.max(np.abs(angle[:, moving]))) if moving.any() else 0.0,
        "mean_speed_mps": float(np.mean(log["vx_mps"])),
        "distance_m": float(np.sum(np.hypot(np.diff(log["x_m"]), np.diff(log["y_m"])))),
    }


def cones_hit(log, scenario, params: VehicleParams) -> dict[str, float]:
    """Cones whose disc ever overlaps the body's rectangle (footprint from the MJCF)."""
    cones = np.asarray(scenario.course()[0], dtype=float).reshape(-1, 2)
    if not len(cones):
        return {"cones_hit": 0.0}
    dx = cones[None, :, 0] - log["x_m"][:, None]
    dy = cones[None, :, 1] - log["y_m"][:, None]
    c, s = np.cos(log["yaw_rad"])[:, None], np.sin(log["yaw_rad"])[:, None]
    along, across = c * dx + s * dy, -s * dx + c * dy
    # Distance from the cone centre to the rectangle, then against the radius.
    gap_x = np.maximum(np.abs(along) - params.body_half_length_m, 0.0)
    gap_y = np.maximum(np.abs(across) - params.body_half_width_m, 0.0)
    hit = np.hypot(gap_x, gap_y) < CONE_RADIUS_M
    return {"cones_hit": float(np.count_nonzero(hit.any(axis=0)))}


def lateral_deviation(log, scenario, params) -> dict[str, float]:
    """Max |offset| of the centre of mass from the reference path, m."""
    path = scenario.reference_path()
    s_hint, worst = None, 0.0
    for x, y in zip(log["x_m"][::5], log["y_m"][::5]):
        s_hint, lateral = path.project(x, y, s_hint)
        worst = max(worst, abs(lateral))
    return {"max_lateral_deviation_m": float(worst)}


def course_passed(log, scenario, params) -> dict[str, float]:
    """1 if no cone was hit and the run reached the end of the course, else 0."""
    hits = cones_hit(log, scenario, params)["cones_hit"]
    knots = scenario.course()[1]
    end_x = knots[-2][0] if len(knots) >= 2 else -np.inf
    return {"passed": float(hits == 0 and log["x_m"].max() >= end_x)}


def sine_with_dwell(log, scenario, params) -> dict[str, float]:
    """FMVSS 126 S5.2: yaw-rate ratios and lateral displacement.

    BOS is the beginning of steer, COS its completion. The peak is the yaw
    rate's extremum of the second (dwell) lobe's sign between BOS and COS;
    the ratios are the yaw rate 1.00 s and 1.75 s after COS over that peak
    (limits 0.35 and 0.20); the lateral displacement of the centre of mass
    from the heading at BOS, 1.07 s after BOS (at least 1.83 m for runs at
    5 A or more).
    """
    from mjslip.run import steer_programme
    prog = steer_programme(scenario, 0)
    t, r = log["t_s"], log["yaw_rate_radps"]
    bos, cos = prog.start_s, prog.completion_s()
    lobe = -np.sign(prog.amplitude_rad) or -1.0
    window = (t >= bos) & (t <= cos)
    peak = float(lobe * np.max(lobe * r[window])) if window.any() else np.nan
    at = lambda when: float(np.interp(when, t, r))
    i0 = int(np.searchsorted(t, bos))
    yaw0 = log["yaw_rad"][i0]
    dx = np.interp(bos + 1.07, t, log["x_m"]) - log["x_m"][i0]
    dy = np.interp(bos + 1.07, t, log["y_m"]) - log["y_m"][i0]
    displacement = float(-np.sin(yaw0) * dx + np.cos(yaw0) * dy)
    ratio_100, ratio_175 = at(cos + 1.0) / peak, at(cos + 1.75) / peak
    needs_displacement = scenario.steer.amplitude_a >= 5.0
    passed = (ratio_100 <= 0.35 and ratio_175 <= 0.20
              and (abs(displacement) >= 1.83 or not needs_displacement))
    return {"yaw_rate_peak_radps": peak, "yaw_rate_ratio_1_00s": ratio_100,
            "yaw_rate_ratio_1_75s": ratio_175, "lateral_displacement_1_07s_m": displacement,
            "steer_amplitude_rad": float(prog.amplitude_rad), "passed": float(passed)}


def collisions(log, scenario, params) -> dict[str, float]:
    """Traffic vehicles whose rectangle ever overlaps the ego body's."""
    from mjslip.traffic import Traffic, boxes_overlap
    traffic = Traffic(scenario)
    if not len(traffic):
        return {"collisions": 0.0, "min_centre_distance_m": np.inf}
    ego = np.stack([log["x_m"], log["y_m"], log["yaw_rad"]], -1)
    poses = traffic.poses(log["t_s"])
    hits, gap = 0, np.inf
    for vehicle, pose in zip(traffic.vehicles, poses):
        overlap = boxes_overlap(ego, (params.body_half_length_m, params.body_half_width_m), pose,
                                (vehicle.length_m / 2, vehicle.width_m / 2))
        hits += bool(overlap.any())
        gap = min(gap, float(np.min(np.hypot(*(pose[:, :2] - ego[:, :2]).T))))
    return {"collisions": float(hits), "min_centre_distance_m": gap}


def understeer_gradient(log, scenario, params) -> dict[str, float]:
    """Slope of (steer - L / R) against ay over 0.05-0.4 g, rad/g (SAE J266 constant radius)."""
    ay = log["ay_mps2"] / 9.81
    radius = np.hypot(log["vx_mps"], log["vy_mps"]) / np.maximum(np.abs(log["yaw_rate_radps"]), 1e-6)
    excess = log["steer_rad"] - params.wheelbase_m / radius
    band = (np.abs(ay) > 0.05) & (np.abs(ay) < 0.4)
    if band.sum() < 10:
        return {"understeer_gradient_rad_per_g": np.nan}
    slope = np.polyfit(np.abs(ay[band]), np.sign(ay[band]) * excess[band], 1)[0]
    return {"understeer_gradient_rad_per_g": float(slope)}


EXTRA = {"cones_hit": cones_hit, "max_lateral_deviation_m": lateral_deviation,
         "passed": course_passed, "sine_with_dwell": sine_with_dwell, "collisions": collisions,
         "understeer_gradient": understeer_gradient}


def compute(log: dict[str, np.ndarray], scenario, params: VehicleParams) -> dict[str, float]:
    out = basic(log)
    for name in scenario.metrics:
        out.update(EXTRA[name](log, scenario, params))
    return out
