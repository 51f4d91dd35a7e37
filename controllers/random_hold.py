"""``random-hold``: random-hold excitation of the whole car (Hagan, Demuth and De Jesus 2002:
random levels between the plant's input limits, each held for a random time), the training
data of the learned estimators (``narx-slip``'s ``random-excitation`` sweeps). The NARMA-L2
slip loops are identified on ``random-slip`` instead, on their actuators' torques.

An episode has three phases after one second of straight running at the scenario's speed:

1. steering: the road-wheel angle jumps between random levels held 0.1-0.8 s,
   within +-``steer_for_ay(0.8 mu g)`` (a steady-state lateral acceleration of 0.8 mu g by the
   linear single-track model, at most 0.1 rad), while the speed hold keeps the speed;
2. wheel torques, the heading held by a driver's steering (a PD law on the
   INS heading and the gyro; unequal brakes on a low-friction surface would spin the car
   otherwise): blocks of 0.5 s alternate braking (every
   wheel its own random brake torque) and traction (every driven wheel its own random drive
   torque), levels between 0.3 and 1.3 mu Fz R (Fz the static wheel load: around the torque
   a tyre's peak force can hold, where slip control works; above it the wheel runs to lock
   or spin, and a locked wheel stays locked until its brake torque drops below what the
   sliding tyre gives back, so lower levels must come too; far below it the slip ratio
   barely moves), held 0.02-0.15 s each. Tried: 0-1.5 held 0.02-0.4 s (most of the braking
   data a locked wheel) and 0-1.3 held 0.02-0.1 s (a traction loop identified on it held
   the slip ratio twice as badly as on 0.4-1.4);
3. from below 3 m/s until back at 90 % of the entry speed, the speed hold alone.

The excitation is seeded by the run's seed and scaled by the surface's nominal friction
(``road.mu``: the test engineer knows the surface). It reads sensors only. The logged
``torque_cmd_*`` and ``steer_cmd_rad`` columns are the plant inputs, the estimator's
``slip_ratio_hat_*`` and the gyro's yaw rate the plant outputs.
"""

from __future__ import annotations

import numpy as np

from mjslip.constants import GRAVITY_MPS2
from mjslip.controllers import register
from mjslip.controllers.car_loops import understeer_gradient
from mjslip.controllers.narma_l2 import random_hold_inputs
from mjslip.controllers.open_loop import SpeedHold, wheel_torques

SETTLE_S = 1.0
BLOCK_S = 0.5
MIN_SPEED_MPS = 3.0


def torque_phase_from_s(duration_s: float) -> float:
    """When the wheel-torque phase starts: halfway through the time after the settling."""
    return SETTLE_S + 0.5 * (duration_s - SETTLE_S)


def steer_for_ay(params, understeer: float, ay_mps2: float, v_mps: float) -> float:
    """Road-wheel angle of a steady-state lateral acceleration ay at v by the linear
    single-track model: delta = (l + K v^2) ay / v^2, K the understeer gradient (rad s^2/m,
``car_loops.understeer_gradient``)."""
    v2 = max(v_mps, 1.0) ** 2
    return float((params.wheelbase_m + understeer * v2) * ay_mps2 / v2)


def hold_heading(heading: float, yaw_rad: float, yaw_rate_radps: float) -> float:
    """A driver's steering (rad) that holds a heading: PD on the INS heading and the gyro."""
    error = np.arctan2(np.sin(heading - yaw_rad), np.cos(heading - yaw_rad))
    return float(np.clip(0.5 * error - 0.1 * yaw_rate_radps, -0.1, 0.1))


@register
class RandomHold:
    name = "random-hold"
    description = ("random-hold excitation (the learned estimators' training data): random-hold "
                   "steering, then random-hold brake and drive torques per wheel, around the "
                   "scenario's speed")
    oracle = False

    def __init__(self, plan, seed: int = 0):
        p = self.params = plan.params
        self.dt = plan.control_dt_s
        self.duration = plan.duration_s
        self.speed = SpeedHold(p, plan.entry_speed_mps)
        mu = plan.scenario.road.mu
        rng = np.random.default_rng([seed, 11])
        n = int(round(self.duration / self.dt)) + 2
        self.steer_unit = random_hold_inputs(n, (-1.0, 1.0), self._steps(0.1, 0.8), rng)
        self.ay = 0.8 * mu * GRAVITY_MPS2
        self.k = understeer_gradient(p)
        peak = mu * p.static_load_n * p.wheel_radius_m
        levels = np.stack([random_hold_inputs(n, (0.3, 1.3), self._steps(0.02, 0.15), rng)
                           for _ in range(4)], axis=1)
        self.torque = np.minimum(levels * peak, p.wheel_torque_max_nm)
        self.torque_from_s = torque_phase_from_s(self.duration)
        self.entry_mps = plan.entry_speed_mps

    def _steps(self, lo_s: float, hi_s: float) -> tuple[int, int]:
        return max(1, int(round(lo_s / self.dt))), max(1, int(round(hi_s / self.dt)))

    def reset(self) -> None:
        self.speed.reset()
        self.heading = None
        self.recovering = False

    def _hold_heading(self, readings) -> float:
        if self.heading is None:
            self.heading = readings["ins_yaw_rad"]
        return hold_heading(self.heading, readings["ins_yaw_rad"], readings["imu_yaw_rate_radps"])

    def act(self, t_s, readings, estimates):
        v = readings["sensor_vx_mps"]
        k = min(int(round(t_s / self.dt)), len(self.steer_unit) - 1)
        held = wheel_torques(self.speed.force_n(v, self.dt), self.params, v)
        if v < MIN_SPEED_MPS:
            self.recovering = True
        elif v > 0.9 * self.entry_mps:
            self.recovering = False
        if t_s < SETTLE_S or self.recovering:
            return (self._hold_heading(readings) if t_s >= self.torque_from_s else 0.0), held
        if t_s < self.torque_from_s:
            self.heading = None
            delta = min(steer_for_ay(self.params, self.k, self.ay, v), 0.1)
            return float(self.steer_unit[k] * delta), held
        steer = self._hold_heading(readings)
        braking = int((t_s - self.torque_from_s) / BLOCK_S) % 2 == 0
        if braking:
            return steer, -self.torque[k]
        return steer, np.where(self.params.driven, self.torque[k], 0.0)
