"""``random-yaw``: identification inputs of the yaw-moment loop (``narma_yaw``): random
single-wheel brake levels through the modulator over the scenario's driver.

The driver (``driver``: its steering and torques, unchanged) drives the manoeuvre; from
``SETTLE_S`` on, above ``MIN_SPEED_MPS``, one wheel at a time is braked by the modulator's
active build (the way stability control brakes: ``BrakeCommand.toward(..., active=True)``)
to a random level held for a random 50-300 ms (Hagan, Demuth and De Jesus 2002: random
levels between the input limits, each held a random time), on a random wheel:

- the level is a share of the wheel's estimated grip R mu_hat Fz_hat (``PeakSlip.grip_nm``
  at the friction sensor's estimate and the accelerometer's loads, taken when the hold
  begins and kept over it), uniform in 0-1, and none at all in ``NONE_SHARE`` of the holds
  (the unbraked car is most of what the law will see);
- a lower level on the same wheel, or another wheel, lets the last one's pressure go (the
  modulator dumps an active pressure to the master cylinder's at once, see
  ``BrakeCommand.toward``), so the input has the steps the law itself will make;
- the excitation pauses while the gyro's yaw rate is beyond ``YAW_LIMIT_RADPS`` (the plant
  left the range the law will work in: Hagan's "stop when the output leaves its limits").

The plant input is what the brakes give, each wheel's ``brake_torque_{w}_nm`` (the ECU's
pressure model, logged), the output the gyro's yaw rate (``mjslip.lab.yaw_moment``). The
sequence is seeded by the run's seed; it reads sensors only.
"""

from __future__ import annotations

import numpy as np

from mjslip.controllers import car_loops, register
from mjslip.controllers.driver import Driver
from mjslip.vehicle.brakes import BrakeCommand

SETTLE_S = 1.0
MIN_SPEED_MPS = 5.0
HOLD_S = (0.05, 0.3)
NONE_SHARE = 0.25
YAW_LIMIT_RADPS = 1.2


def hold_sequence(n: int, dt_s: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(wheel index, level as a share of grip; 0: no brake) per tick for n ticks, each pair
    held a random whole number of ticks in ``HOLD_S``. A hold's first tick is where the
    wheel or the level changes."""
    lo, hi = (max(1, int(round(s / dt_s))) for s in HOLD_S)
    wheel, level, k = np.zeros(n, np.int64), np.zeros(n), 0
    while k < n:
        hold = int(rng.integers(lo, hi + 1))
        wheel[k:k + hold] = rng.integers(0, 4)
        level[k:k + hold] = 0.0 if rng.random() < NONE_SHARE else rng.random()
        k += hold
    return wheel, level


@register
class RandomYaw:
    name = "random-yaw"
    description = ("identification inputs for the yaw-moment loop: random single-wheel brake "
                   "levels (0 to the wheel's grip, held 50-300 ms) by the modulator's active "
                   "build, over the scenario's driver")
    oracle = False

    def __init__(self, plan, seed: int = 0):
        from mjslip.vehicle.peak_slip import PeakSlip  # compiled: when a run needs it
        self.driver = Driver(plan, seed)
        self.dt = plan.control_dt_s
        n = int(round(plan.duration_s / self.dt)) + 2
        self.wheel, self.level = hold_sequence(n, self.dt, np.random.default_rng([seed, 13]))
        self.peak = PeakSlip(plan.params)
        self.reset()

    def reset(self) -> None:
        self.driver.reset()
        self.target = np.full(4, np.nan)
        self.held = -1

    def act(self, t_s, readings, estimates):
        steer, torque = self.driver.act(t_s, readings, estimates)
        k = min(int(round(t_s / self.dt)), len(self.wheel) - 1)
        if (t_s < SETTLE_S or readings["sensor_vx_mps"] <= MIN_SPEED_MPS
                or abs(readings["imu_yaw_rate_radps"]) > YAW_LIMIT_RADPS):
            self.target[:], self.held = np.nan, -1
            return steer, torque
        start = k if k == 0 else k - 1
        if self.held < 0 or self.wheel[k] != self.wheel[start] or self.level[k] != self.level[start]:
            w = self.wheel[k]
            grip = self.peak.grip_nm(readings["sensor_mu"], readings["imu_ax_mps2"],
                                     readings["imu_ay_mps2"])[w]
            self.target[:] = np.nan
            if self.level[k] > 0:
                self.target[w] = self.level[k] * grip
            self.held = k
        _, wheel_nm = car_loops.brake_readings(readings)
        return steer, torque, BrakeCommand.toward(self.target, wheel_nm, active=True)
