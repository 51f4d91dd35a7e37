"""``pid``: PI slip control per wheel, the classical baseline of the slip loops.

Per wheel, a PI law on the estimated slip ratio against ``car_loops``' target (the tyre's
peak at the estimated friction and load): in traction on the driven wheels it takes drive
torque away at the motor; in braking, on every wheel while the master cylinder has
pressure, it lowers the wheel's brake torque through the modulator (never above the
driver's). Gains in N m per unit of slip ratio, scaled by the wheel's static load times
its radius (``Fz0 R``: the torque one unit of friction coefficient holds), so that one
tuning serves both vehicles:

    T = Fz0 R (kp e + ki integral(e) dt),  e = target - kappa_hat

(T > 0 drive, < 0 brake). Anti-windup by back-calculation: wherever the law is not what the
wheel gets (the driver asks for less, or the law is past the master cylinder's torque or
zero brake), the integrator is set so that the law equals what is applied (bumpless
take-over, no wind-up). Below ``car_loops.MIN_SPEED_MPS`` the driver's torque passes.

Tuned by the grid ``TUNING_GRID`` (kp, and ki in 1/s) on ``straight-accel-low-mu`` and
``straight-braking`` at mu 0.6 (not at the scored mu 0.3), on the default car, with
``narma-l2``'s protocol (stops from 60, 80 and 100 km/h, seeds 0-2): the pair with the lowest
sum of the stops over v0^2 / (2 mu g) plus the traction run's RMS slip-ratio error, no wheel
locked over 0.5 s (``python3 -m mjslip.lab.slip_control.tune pid``), kp = ``KP``,
ki = ``KI``. The driver's steering passes unchanged.
"""

from __future__ import annotations

import numpy as np

from mjslip.controllers import car_loops, register
from mjslip.controllers.driver import Driver
from mjslip.vehicle.brakes import BRAKING_MASTER_NM

KP = 1.0
KI = 80.0


@register
class Pid:
    name = "pid"
    description = ("PI slip control per wheel at the tyre's peak (traction at the motor on the "
                   "driven wheels, braking through the modulator on all four, anti-windup) on "
                   "the estimator's slip ratios, over the scenario's driver")
    oracle = False
    default_estimator = car_loops.DEFAULT_ESTIMATOR
    TUNING_GRID = {"kp": (0.5, 1.0, 2.0, 4.0, 8.0),
                   "ki": (5.0, 10.0, 20.0, 40.0, 80.0, 160.0)}

    def __init__(self, plan, seed: int = 0, kp: float | None = None, ki: float | None = None):
        car_loops.require_slip_estimates(plan, self.name)
        self.driver = Driver(plan, seed)
        p = self.params = plan.params
        self.dt = plan.control_dt_s
        self.scale = p.static_load_n * p.wheel_radius_m
        self.kp = KP if kp is None else kp
        self.ki = KI if ki is None else ki
        self.targets = car_loops.SlipTargets(p)
        self.reset()

    def reset(self) -> None:
        self.driver.reset()
        self.integral = np.zeros(4)

    def act(self, t_s, readings, estimates):
        steer, torque = self.driver.act(t_s, readings, estimates)
        limit = self.params.wheel_torque_max_nm
        torque = np.clip(torque, -limit, limit)
        slip = car_loops.slip_estimates(estimates, self.name)
        if readings["sensor_vx_mps"] <= car_loops.MIN_SPEED_MPS:
            self.integral[:] = 0.0
            return steer, torque
        master, _ = car_loops.brake_readings(readings)
        braking = master > BRAKING_MASTER_NM
        traction = (torque > 0) & self.params.driven & ~braking
        traction_target, braking_target = self.targets(readings)
        error = np.where(braking, braking_target, traction_target) - slip
        self.integral += error * self.dt
        law = self.scale * (self.kp * error + self.ki * self.integral)
        drive = car_loops.limit_drive(torque, law, traction)
        brake_nm = np.clip(-law, 0.0, master)
        intervene = braking & (brake_nm < master)
        # What each wheel gets, as a signed law output: the law's where it is in control.
        applied = np.where(braking, -brake_nm, drive)
        in_control = np.where(braking, -law == applied, traction & (drive == law))
        self.integral = np.where(in_control, self.integral,
                                 (applied / self.scale - self.kp * error) / self.ki)
        return steer, drive, car_loops.brake_command(brake_nm, intervene, readings)
