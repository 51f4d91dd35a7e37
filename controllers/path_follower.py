"""Path-following driver: pure pursuit steering with PI speed control.

Steering (pure pursuit, Coulter 1992): the look-ahead point P lies a distance
L_d ahead along the path from the rear axle's projection; with eta the angle
between the car's heading and the line from the rear axle to P,

    delta = atan(2 L sin(eta) / L_d),     L_d = clip(t_la * v, L_min, L_max)

(L the wheelbase). Speed: the reference speed from the scenario, capped by a
curvature limit v <= sqrt(ay_max / |kappa|) previewed over the braking
distance ahead, tracked by ``SpeedHold``. It reads only sensors (pose from
the GNSS/INS reading, speed from the speed sensor) and never controls slip:
on low mu it may fail, and the metrics say so.
"""

from __future__ import annotations

import numpy as np

from mjslip.controllers.open_loop import SpeedHold, wheel_torques
from mjslip.params import GRAVITY_MPS2, VehicleParams
from mjslip.path import Path


class PathFollower:
    name = "driver"

    def __init__(self, params: VehicleParams, path: Path, speed_mps, ay_max_g: float = 0.6,
                 decel_mps2: float = 4.0, look_ahead_s: float = 0.8, look_ahead_min_m: float = 5.0,
                 look_ahead_max_m: float = 40.0):
        """speed_mps: a number, or a function of time giving the reference speed."""
        self.params = params
        self.path = path
        self.speed_ref = speed_mps if callable(speed_mps) else (lambda t, v=speed_mps: v)
        self.ay_max = ay_max_g * GRAVITY_MPS2
        self.decel = decel_mps2
        self.look_ahead = (look_ahead_s, look_ahead_min_m, look_ahead_max_m)
        self.speed = SpeedHold(params, self.speed_ref(0.0))
        self.s_m = None
        self.lateral_error_m = 0.0

    def target_speed_mps(self, t_s: float, s_m: float, v_mps: float) -> float:
        preview = v_mps * v_mps / (2 * self.decel) + 10.0
        ahead = (self.path.s >= s_m) & (self.path.s <= s_m + preview)
        kappa = np.abs(self.path.kappa[ahead]).max() if ahead.any() else 0.0
        limit = np.sqrt(self.ay_max / kappa) if kappa > 1e-6 else np.inf
        return float(min(self.speed_ref(t_s), limit))

    def steer_rad(self, x: float, y: float, yaw: float, v: float) -> float:
        p = self.params
        rear_x = x - p.cg_to_rear_axle_m * np.cos(yaw)
        rear_y = y - p.cg_to_rear_axle_m * np.sin(yaw)
        self.s_m, self.lateral_error_m = self.path.project(rear_x, rear_y, self.s_m)
        t_la, lo, hi = self.look_ahead
        distance = float(np.clip(t_la * abs(v), lo, hi))
        px, py, _ = self.path.at(self.s_m + distance)
        eta = np.arctan2(py - rear_y, px - rear_x) - yaw
        return float(np.arctan2(2 * p.wheelbase_m * np.sin(eta), distance))

    def act(self, t_s: float, sensors: dict[str, float], dt_s: float):
        v = sensors["sensor_vx_mps"]
        steer = self.steer_rad(sensors["gnss_x_m"], sensors["gnss_y_m"], sensors["ins_yaw_rad"], v)
        self.speed.target_mps = self.target_speed_mps(t_s, self.s_m, v)
        return steer, wheel_torques(self.speed.force_n(v, dt_s), self.params)
