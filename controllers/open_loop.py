"""Open-loop steering programmes and a speed-holding driver.

``SteerProgramme`` gives the (mean road-wheel) steering angle as a function
of time: none, constant, step or sine. ``SpeedHold`` is a PI controller on
the measured longitudinal speed with a drag and rolling-resistance
feedforward; it turns a force demand into four wheel torques with the car's
drive or brake split (no slip control: that is what the study controllers
add). ``OpenLoopDriver`` combines the two.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjslip.params import FRONT, GRAVITY_MPS2, VehicleParams


@dataclasses.dataclass(frozen=True)
class SteerProgramme:
    kind: str = "none"
    """none | constant | step | sine | ramp."""
    amplitude_rad: float = 0.0
    """Road-wheel angle of the constant, step or sine; rate for ramp (rad/s)."""
    start_s: float = 0.0
    """Time the step, sine or ramp begins, s."""
    frequency_hz: float = 0.5
    """Sine frequency, Hz."""

    def angle_rad(self, t_s: float) -> float:
        if self.kind == "none":
            return 0.0
        if self.kind == "constant":
            return self.amplitude_rad
        if t_s < self.start_s:
            return 0.0
        if self.kind == "step":
            return self.amplitude_rad
        if self.kind == "ramp":
            return self.amplitude_rad * (t_s - self.start_s)
        return self.amplitude_rad * np.sin(2 * np.pi * self.frequency_hz * (t_s - self.start_s))


def wheel_torques(force_n: float, params: VehicleParams) -> np.ndarray:
    """Split a total longitudinal force demand into wheel torques (fl, fr, rl, rr), N m."""
    share = params.drive_front_share if force_n >= 0 else params.brake_front_share
    axle = np.where(FRONT, share, 1.0 - share)
    torque = force_n * axle / 2 * params.wheel_radius_m
    return np.clip(torque, -params.wheel_torque_max_nm, params.wheel_torque_max_nm)


class SpeedHold:
    """PI speed control on the measured vx, with resistance feedforward."""

    def __init__(self, params: VehicleParams, target_mps: float, kp_per_s: float = 1.0,
                 ki_per_s2: float = 0.3):
        self.params = params
        self.target_mps = target_mps
        self.kp, self.ki = kp_per_s, ki_per_s2
        self.integral = 0.0

    def force_n(self, vx_mps: float, dt_s: float) -> float:
        p = self.params
        error = self.target_mps - vx_mps
        resistance = (0.5 * p.air_density_kgpm3 * p.drag_area_m2 * vx_mps * abs(vx_mps)
                      + p.tyre.rolling_resistance * p.mass_kg * GRAVITY_MPS2 * np.tanh(vx_mps))
        demand = p.mass_kg * (self.kp * error + self.ki * self.integral) + resistance
        limit = 4 * p.wheel_torque_max_nm / p.wheel_radius_m
        if abs(demand) < limit:  # integrate only while unsaturated (anti-windup)
            self.integral += error * dt_s
        return float(np.clip(demand, -limit, limit))


class OpenLoopDriver:
    """Holds a speed and steers by a programme; reads sensors only."""

    name = "open-loop"

    def __init__(self, params: VehicleParams, target_speed_mps, steer: SteerProgramme):
        """target_speed_mps: a number, or a function of time (s) giving it."""
        self.params = params
        self.steer = steer
        self.speed_ref = (target_speed_mps if callable(target_speed_mps)
                          else (lambda t, v=target_speed_mps: v))
        self.speed = SpeedHold(params, self.speed_ref(0.0))

    def act(self, t_s: float, sensors: dict[str, float], dt_s: float):
        """Return (steer_rad, torque_nm[4]) for this control tick."""
        self.speed.target_mps = self.speed_ref(t_s)
        force = self.speed.force_n(sensors["sensor_vx_mps"], dt_s)
        return self.steer.angle_rad(t_s), wheel_torques(force, self.params)
