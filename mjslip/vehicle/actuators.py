"""The drive and brake actuators between a torque command and the wheel.

Per wheel, the command's drive part (> 0) reaches the motor through a
first-order lag (``Timing.drive_lag_s``); its brake part (< 0) through the
hydraulics' dead time (``brake_delay_s``, rounded to whole control ticks)
and then a first-order lag (``brake_lag_s``). The wheel gets drive minus
brake. ``Timing(ideal=True)`` passes the command through unchanged. The
steering rack's own limits (rate and angle) are the MJCF actuator's.
"""

from __future__ import annotations

import numpy as np

from mjslip.vehicle.timing import Timing, lag_gain


class Actuators:
    """Torque dynamics of one car's four wheels, stepped once per control tick."""

    def __init__(self, timing: Timing, control_dt_s: float):
        t = timing.effective()
        self._drive_gain = lag_gain(t.drive_lag_s, control_dt_s)
        self._brake_gain = lag_gain(t.brake_lag_s, control_dt_s)
        self._queue = np.zeros((int(round(t.brake_delay_s / control_dt_s)) + 1, 4))
        self.drive_nm = np.zeros(4)
        self.brake_nm = np.zeros(4)
        self._ticks = 0

    def apply(self, torque_cmd_nm: np.ndarray) -> np.ndarray:
        """This tick's command in; the torque the wheels get this tick out (drive - brake)."""
        rows = len(self._queue)
        self._queue[self._ticks % rows] = np.maximum(-torque_cmd_nm, 0.0)
        delayed = self._queue[(self._ticks + 1) % rows]  # the command of rows - 1 ticks ago
        self.drive_nm += self._drive_gain * (np.maximum(torque_cmd_nm, 0.0) - self.drive_nm)
        self.brake_nm += self._brake_gain * (delayed - self.brake_nm)
        self._ticks += 1
        return self.drive_nm - self.brake_nm
