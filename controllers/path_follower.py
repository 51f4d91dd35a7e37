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
                 look_ahead_max_m: float = 40.0, coast_from_x_m: float = np.inf):
        """speed_mps: a number, or a function of time giving the reference speed."""
        self.params = params
        self.path = path
        self.speed_ref = speed_mps if callable(speed_mps) else (lambda t, v=speed_mps: v)
        self.ay_max = ay_max_g * GRAVITY_MPS2
        self.decel = decel_mps2
        self.look_ahead = (look_ahead_s, look_ahead_min_m, look_ahead_max_m)
        self.speed = SpeedHold(params, self.speed_ref(0.0))
        self.coast_from_x_m = coast_from_x_m
        self.s_m = None
        self.lateral_error_m = 0.0

    def target_speed_mps(self, t_s: float, s_m: float, v_mps: float) -> float:
        preview = v_mps * v_mps / (2 * self.decel) + 10.0
        kappa = self.path.curvature_ahead(s_m, preview)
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
        torque = wheel_torques(self.speed.force_n(v, dt_s), self.params)
        if sensors["gnss_x_m"] >= self.coast_from_x_m:  # throttle released
            torque = np.zeros(4)
        return steer, torque


class OvertakingDriver(PathFollower):
    """Follows its lane; changes to the next lane to pass slower traffic, then returns.

    The traffic's positions are known exactly (an ideal object list). A lane
    change starts when a vehicle ahead in the current lane is closer than
    ``gap_s`` seconds of the ego speed plus 15 m and the target lane is free
    from 15 m behind to that gap ahead; the driver returns to its own lane
    once that lane is free from 15 m behind to the gap ahead. Pure pursuit
    then steers onto the new lane's path.
    """

    def __init__(self, params, lane_paths, home_lane, traffic, speed_mps, gap_s=2.0, **kw):
        super().__init__(params, lane_paths[home_lane], speed_mps, **kw)
        self.lane_paths = lane_paths
        self.home_lane = self.lane = home_lane
        self.traffic = traffic
        self.gap_s = gap_s

    def _lane_free(self, lane: int, t_s: float, s_ego: float, ahead_m: float) -> bool:
        if not len(self.traffic):
            return True
        s = self.traffic.arc_length_m(t_s)[:, 0]
        lanes = np.array([v.lane for v in self.traffic.vehicles])
        rel = s - s_ego
        return not np.any((lanes == lane) & (rel > -15.0) & (rel < ahead_m))

    def act(self, t_s, sensors, dt_s):
        if self.s_m is not None:
            ahead = self.gap_s * max(sensors["sensor_vx_mps"], 1.0) + 15.0
            other = self.home_lane + 1 if self.home_lane + 1 < len(self.lane_paths) else self.home_lane - 1
            if self.lane == self.home_lane:
                blocked = not self._lane_free(self.lane, t_s, self.s_m + 15.0, ahead)
                if blocked and self._lane_free(other, t_s, self.s_m, ahead):
                    self.lane = other
            elif self._lane_free(self.home_lane, t_s, self.s_m, ahead):
                self.lane = self.home_lane
            self.path = self.lane_paths[self.lane]
        return super().act(t_s, sensors, dt_s)
