"""``pid``: the classical baseline of the NARMA-L2 loops, through the same contract.

Per wheel, a PI law on the estimated slip ratio against ``car_loops``' target (traction on
the driven wheels, braking on all four), its output combined with the driver's torque as
``car_loops.combine`` says (it may only take torque away); anti-windup by back-calculation:
while the driver's torque, not the law's, is applied, the integrator is reset so that the
law's output equals the applied torque (bumpless take-over, no wind-up). Gains in N m per
unit of slip ratio, scaled by the wheel's share of the car's weight times its radius
(``Fz0 R``: the torque one unit of friction coefficient holds), so that one tuning serves
both vehicles:

    T = Fz0 R (kp e + ki integral(e) dt),  e = target - kappa_hat

Tuned by a grid over kp in {0.5, 1, 2, 4} and ki in {5, 10, 20, 40} 1/s on
``straight-accel-low-mu`` and ``straight-braking`` at mu 0.6 (not at the scored mu 0.3):
the pair with the lowest sum of RMS slip-ratio errors, kp = ``KP``, ki = ``KI``.
Yaw rate: the driver's steer plus a PI correction toward ``car_loops.YawReference``'s
request, delta = delta_driver + kp_r (r_ref - r) + ki_r integral(r_ref - r) dt, the integral
held while the steering is at its limit (anti-windup); kp_r = ``KP_YAW`` s, ki_r = ``KI_YAW``,
tuned by a grid over kp_r in {0, 0.05, 0.1, 0.2} and ki_r in {0, 0.5, 1} on
``double-lane-change`` at mu 0.8 and 56 km/h (the driver's limit there; not at the scored
mu 0.6): the pair with the lowest peak |beta| among those that hit no cone, which is the
zero pair (every non-zero gain hit 1-8 cones).
"""

from __future__ import annotations

import numpy as np

from mjslip.controllers import car_loops, register
from mjslip.controllers.driver import Driver

KP = 2.0
KI = 5.0
KP_YAW = 0.0
KI_YAW = 0.0


@register
class Pid:
    name = "pid"
    description = ("PI slip control per wheel (traction on the driven wheels, braking on all four, "
                   "anti-windup) on the estimator's slip ratios, over the scenario's driver (its "
                   "yaw-rate PI tuned to zero gain)")
    oracle = False
    default_estimator = car_loops.DEFAULT_ESTIMATOR

    def __init__(self, plan, seed: int = 0, kp: float | None = None, ki: float | None = None):
        car_loops.require_slip_estimates(plan, self.name)
        self.driver = Driver(plan, seed)
        p = self.params = plan.params
        self.dt = plan.control_dt_s
        self.scale = p.static_load_n * p.wheel_radius_m
        self.kp = KP if kp is None else kp
        self.ki = KI if ki is None else ki
        self.kp_yaw, self.ki_yaw = KP_YAW, KI_YAW
        self.yaw_reference = car_loops.YawReference(p)
        self.reset()

    def reset(self) -> None:
        self.driver.reset()
        self.integral = np.zeros(4)
        self.yaw_integral = 0.0

    def act(self, t_s, readings, estimates):
        steer, torque = self.driver.act(t_s, readings, estimates)
        steer = self._steer(steer, readings)
        limit = self.params.wheel_torque_max_nm
        torque = np.clip(torque, -limit, limit)
        slip = car_loops.slip_estimates(estimates, self.name)
        if readings["sensor_vx_mps"] <= car_loops.MIN_SPEED_MPS:
            self.integral[:] = 0.0
            return steer, torque
        traction = (torque > 0) & self.params.driven
        braking = torque < 0
        target = np.where(braking, car_loops.BRAKING_TARGET, car_loops.TRACTION_TARGET)
        error = target - slip
        self.integral += error * self.dt
        law = np.clip(self.scale * (self.kp * error + self.ki * self.integral), -limit, limit)
        applied = car_loops.combine(torque, law, traction, braking)
        # Back-calculation: where the law is not what is applied, it is set to be.
        self.integral = np.where(applied != law, (applied / self.scale - self.kp * error)
                                 / self.ki, self.integral)
        return steer, applied

    def _steer(self, driver_steer: float, readings) -> float:
        vx = readings["sensor_vx_mps"]
        if vx <= car_loops.MIN_SPEED_MPS or not (self.kp_yaw or self.ki_yaw):
            return driver_steer
        error = (self.yaw_reference(driver_steer, vx, readings["sensor_mu"])
                 - readings["imu_yaw_rate_radps"])
        steer = driver_steer + self.kp_yaw * error + self.ki_yaw * self.yaw_integral
        limit = self.params.steer_max_rad
        if abs(steer) < limit:  # integrate only while the steering is free (anti-windup)
            self.yaw_integral += error * self.dt
        return min(max(steer, -limit), limit)
