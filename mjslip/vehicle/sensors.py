"""Sensor signals with a seeded noise model and each channel's timing.

The signals are the five inputs of seed 001 (steering angle, longitudinal
velocity, lateral acceleration, yaw rate, friction coefficient) plus the
longitudinal acceleration, the four wheel speeds, and a GNSS/INS pose
(position of the centre of mass and heading, for path following). Each is the MuJoCo
sensor value (so the accelerometer sees gravity through roll and pitch, as
a real one does) plus a constant bias drawn once per episode and white
Gaussian noise drawn every control tick, from one ``numpy`` generator.

``default`` is close to an automotive MEMS IMU (consumer/ESC grade, e.g.
Bosch SMI-class: accelerometer noise ~0.05 m/s^2 RMS at 100 Hz, gyro ~0.1
deg/s RMS), a ground-speed reading with 0.05 m/s noise, a steering-angle
sensor of 0.1 deg steering-wheel resolution, and wheel-speed encoders at
0.5 % of 100 rad/s, and an RTK-grade GNSS/INS (0.02 m, 0.1 deg heading).
``none`` returns the exact values.

Timing (``Timing``, the scenario's ``[sim.timing]``): each channel reads
the state ``latency`` seconds ago (interpolated between ticks), the
GNSS/INS pose is refreshed at ``pose_rate_hz`` and held in between, and
``sensor_mu`` is a friction *estimate*: the load-weighted road mu under the
wheels through a first-order lag (``mu_time_constant_s``, an estimator's
convergence after a change of road) plus a per-episode bias (seed 001
assumed mu known exactly; ``timing.ideal = true`` gives that back, with
every channel on time).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjslip.errors import UserError
from mjslip.vehicle.timing import Timing, lag_gain


@dataclasses.dataclass(frozen=True)
class NoiseModel:
    accel_sigma_mps2: float
    accel_bias_sigma_mps2: float
    gyro_sigma_radps: float
    gyro_bias_sigma_radps: float
    speed_sigma_mps: float
    steer_sigma_rad: float
    wheel_speed_sigma_radps: float
    position_sigma_m: float
    heading_sigma_rad: float


NOISE_MODELS = {
    "default": NoiseModel(0.05, 0.05, 0.0017, 0.0017, 0.05, 0.0001, 0.5, 0.02, 0.002),
    "none": NoiseModel(0, 0, 0, 0, 0, 0, 0, 0, 0),
}

SENSOR_COLUMNS = ("imu_ax_mps2", "imu_ay_mps2", "imu_yaw_rate_radps", "sensor_vx_mps",
                  "sensor_steer_rad", "sensor_mu", "wheel_speed_fl_radps",
                  "wheel_speed_fr_radps", "wheel_speed_rl_radps", "wheel_speed_rr_radps",
                  "gnss_x_m", "gnss_y_m", "ins_yaw_rad")


_N = len(SENSOR_COLUMNS)
_IMU = [SENSOR_COLUMNS.index(c) for c in ("imu_ax_mps2", "imu_ay_mps2", "imu_yaw_rate_radps")]
_WHEEL = [SENSOR_COLUMNS.index(f"wheel_speed_{w}_radps") for w in ("fl", "fr", "rl", "rr")]
_POSE = [SENSOR_COLUMNS.index(c) for c in ("gnss_x_m", "gnss_y_m", "ins_yaw_rad")]
_YAW = SENSOR_COLUMNS.index("ins_yaw_rad")
_SPEED, _STEER, _MU = (SENSOR_COLUMNS.index(c) for c in ("sensor_vx_mps", "sensor_steer_rad",
                                                          "sensor_mu"))


def latencies_s(timing: Timing) -> np.ndarray:
    """Per sensor column (SENSOR_COLUMNS order), s."""
    out = np.zeros(_N)
    out[_IMU] = timing.imu_latency_s
    out[_WHEEL] = timing.wheel_speed_latency_s
    out[_POSE] = timing.pose_latency_s
    out[_SPEED] = timing.speed_latency_s
    out[_STEER] = timing.steer_latency_s
    return out


def noise_model(name: str) -> NoiseModel:
    if name not in NOISE_MODELS:
        raise UserError(f"noise={name!r}: unknown noise model; allowed: {', '.join(NOISE_MODELS)}")
    return NOISE_MODELS[name]


class Sensors:
    """Turns the exact values of each tick into noisy, timed readings, reproducibly by seed."""

    def __init__(self, noise: NoiseModel, rng: np.random.Generator, prefetch_ticks: int = 1,
                 timing: Timing = Timing(ideal=True), control_dt_s: float = 0.01):
        """prefetch_ticks: draw the white noise for that many reads in one call.

        The readings are the same (one generator stream either way), but the
        generator runs ahead of the reads: use it only on a generator that
        nothing else draws from. ``read`` is called once per control tick of
        ``control_dt_s``.
        """
        self.noise = noise
        self.rng = rng
        timing = timing.effective()
        delay_ticks = latencies_s(timing) / control_dt_s
        self._whole = np.floor(delay_ticks).astype(int)
        self._fraction = delay_ticks - self._whole
        self._history = np.zeros((int(self._whole.max()) + 2, _N))
        self._columns = np.arange(_N)
        self._pose_every = max(1, int(round(1.0 / (timing.pose_rate_hz * control_dt_s))))
        self._mu_gain = lag_gain(timing.mu_time_constant_s, control_dt_s)
        self._mu_bias_sigma = timing.mu_bias_sigma
        self._ticks = 0
        self._held = np.zeros(_N)
        self.sigma = np.array([noise.accel_sigma_mps2, noise.accel_sigma_mps2,
                               noise.gyro_sigma_radps, noise.speed_sigma_mps,
                               noise.steer_sigma_rad, 0.0] + [noise.wheel_speed_sigma_radps] * 4
                              + [noise.position_sigma_m] * 2 + [noise.heading_sigma_rad])
        self.bias = np.zeros(len(SENSOR_COLUMNS))
        self.bias[:2] = rng.normal(0.0, noise.accel_bias_sigma_mps2, 2)
        self.bias[2] = rng.normal(0.0, noise.gyro_bias_sigma_radps)
        if self._mu_bias_sigma > 0:
            self.bias[_MU] = rng.normal(0.0, self._mu_bias_sigma)
        self._prefetch = max(1, int(prefetch_ticks))
        self._white = np.empty((0, _N))
        self._next = 0

    def _timed(self, exact: np.ndarray) -> np.ndarray:
        """Each channel's value ``latency`` ago, the pose held between updates, mu lagged."""
        k, history = self._ticks, self._history
        rows = len(history)
        history[k % rows] = exact
        newer = np.maximum(k - self._whole, 0) % rows
        older = np.maximum(k - self._whole - 1, 0) % rows
        a, b = history[newer, self._columns], history[older, self._columns]
        delayed = a + self._fraction * (b - a)
        # Heading between two samples: the short way round.
        turn = np.arctan2(np.sin(b[_YAW] - a[_YAW]), np.cos(b[_YAW] - a[_YAW]))
        delayed[_YAW] = a[_YAW] + self._fraction[_YAW] * turn
        if k == 0:
            self._held[:] = delayed
        if k % self._pose_every == 0:
            self._held[_POSE] = delayed[_POSE]
        delayed[_POSE] = self._held[_POSE]
        self._held[_MU] += self._mu_gain * (delayed[_MU] - self._held[_MU])
        delayed[_MU] = self._held[_MU]
        self._ticks += 1
        return delayed

    def read(self, exact: np.ndarray) -> np.ndarray:
        """exact: this tick's values in SENSOR_COLUMNS order; returns the readings."""
        if self._next == len(self._white):
            self._white = self.rng.standard_normal((self._prefetch, _N))
            self._next = 0
        white = self._white[self._next]
        self._next += 1
        return self._timed(exact) + self.bias + self.sigma * white
