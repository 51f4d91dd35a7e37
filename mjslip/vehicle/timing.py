"""When each sensor channel is read and how the actuators follow their commands.

A record of plain numbers (the scenario's ``[sim.timing]``), kept apart from
the sensors and actuators that use it, so that a scenario is read and
checked without importing the compiled parts.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjslip.schema import field


@dataclasses.dataclass(frozen=True)
class Timing:
    """When each sensor channel is read and how the actuators follow their commands.

    Defaults are a production car's, chosen (no seed gives them): MEMS IMU
    and wheel-speed filtering of a few ms, a GNSS-aided INS pose at 100 Hz
    with 10 ms latency (a GNSS receiver alone: about 10 Hz and 100 ms), a
    friction estimate that converges in about half a second with a 0.05
    bias, an electric drive's 20 ms torque lag, and hydraulic brakes with
    50 ms of dead time and a 30 ms lag.
    """

    ideal: bool = field(False, "every channel on time every tick, mu known exactly, actuators "
                               "without lag (the rest of this table is then ignored)")
    imu_latency_s: float = field(0.005, "accelerometer and gyro latency, s", 0.0, 1.0, False)
    speed_latency_s: float = field(0.005, "ground-speed sensor latency, s", 0.0, 1.0, False)
    steer_latency_s: float = field(0.005, "steering-angle sensor latency, s", 0.0, 1.0, False)
    wheel_speed_latency_s: float = field(0.005, "wheel-speed sensors' latency, s", 0.0, 1.0,
                                         False)
    pose_rate_hz: float = field(100.0, "GNSS/INS pose output rate, Hz", 0.1, 10000.0)
    pose_latency_s: float = field(0.01, "GNSS/INS pose latency, s", 0.0, 2.0, False)
    mu_time_constant_s: float = field(0.5, "friction estimate's lag after a change of road "
                                           "mu, s", 0.0, 60.0, False)
    mu_bias_sigma: float = field(0.05, "friction estimate's per-episode bias (standard "
                                       "deviation)", 0.0, 1.0, False)
    drive_lag_s: float = field(0.02, "first-order lag of the drive torque, s", 0.0, 5.0, False)
    brake_delay_s: float = field(0.05, "hydraulic dead time of the brakes, s", 0.0, 5.0, False)
    brake_lag_s: float = field(0.03, "first-order lag of the brake torque after its dead "
                                     "time, s", 0.0, 5.0, False)

    def effective(self) -> "Timing":
        """Itself, or all zeros and every tick when ``ideal``."""
        if not self.ideal:
            return self
        return Timing(ideal=True, imu_latency_s=0.0, speed_latency_s=0.0, steer_latency_s=0.0,
                      wheel_speed_latency_s=0.0, pose_rate_hz=1e4, pose_latency_s=0.0,
                      mu_time_constant_s=0.0, mu_bias_sigma=0.0, drive_lag_s=0.0,
                      brake_delay_s=0.0, brake_lag_s=0.0)


def lag_gain(time_constant_s: float, dt_s: float) -> float:
    """The share of the gap a first-order lag closes in one step of dt (1 without lag)."""
    return 1.0 if time_constant_s <= 0 else float(-np.expm1(-dt_s / time_constant_s))
