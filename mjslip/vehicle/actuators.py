"""The drive and brake actuators between a torque command and the wheel.

Per wheel, the command's drive part (> 0) reaches the motor through a first-order lag
(``Timing.drive_lag_s``). The brake has two paths (``mjslip.vehicle.brakes`` gives the
parameters and their sources):

- the driver's pedal: the command's brake part (< 0) through the booster's dead time
  (``brake_delay_s``, rounded to whole control ticks), a first-order lag
  (``brake_lag_s``) and at most the pedal's pressure-rise rate (none by default): the
  master cylinder's torque at that wheel;
- the modulator, per wheel, when a controller intervenes on it (``BrakeCommand``): the
  valves' state, after the valve delay: dump lowers the wheel's torque at the dump rate,
  hold keeps it, build raises it at the build rate but never above the master cylinder's
  (ABS can hold or lower the driver's pressure, not raise it), active build raises it by
  the pump at its active-build rate, above the master cylinder's, up to the pump's
  highest pressure (TCS, ESC). A build or dump may name where it stops (``stop_nm``), so
  that a law that asks for a torque gets it. A wheel without intervention has the master
  cylinder's torque; a wheel handed back returns to it at the build rate.

The valve state each tick (``modulator_state``: -1 dump, 0 hold, 1 build, 2 active build)
is that of the tick's last command; valves at rest (no intervention) are in build.
The wheel gets drive minus brake. ``Timing(ideal=True)`` passes the commands through
without dead time or lag (the modulator's rates and valve delay stay: they are the
hydraulic unit's, not the timing of the test). The steering rack's own limits (rate and
angle) are the MJCF actuator's.
"""

from __future__ import annotations

import numpy as np

from mjslip.vehicle.brakes import ACTIVE_BUILD, BUILD, DUMP, HOLD, BrakeCommand
from mjslip.vehicle.native import njit
from mjslip.vehicle.timing import Timing, lag_gain



@njit
def motor_torque(torque_nm, spin_radps, power_max_w, speed_max_radps):
    """The drive torque a wheel's motor gives for a command at a spin rate: the command's
    drive part within the power limit (power / spin rate), none past the top speed."""
    omega = abs(spin_radps)
    if omega >= speed_max_radps:
        return 0.0
    return min(max(torque_nm, 0.0), power_max_w / max(omega, 1e-6))


class Actuators:
    """Torque dynamics of one car's four wheels, stepped once per control tick."""

    def __init__(self, timing: Timing, control_dt_s: float, params):
        """params: the car's ``VehicleParams`` (its brake system)."""
        t = timing.effective()
        b, gain = params.brakes, params.brake_gain_nm_per_bar
        ticks, rest = divmod(b.modulator_valve_delay_s, control_dt_s)
        if control_dt_s - rest < 1e-12:  # a whole number of ticks, up to rounding
            ticks, rest = ticks + 1, 0.0
        # The first `rest` s of a tick still see the valve command before this tick's.
        rise = b.pedal_rise_rate_bar_per_s * gain * control_dt_s
        self._constants = np.stack([
            np.full(4, lag_gain(t.drive_lag_s, control_dt_s)),
            np.full(4, lag_gain(t.brake_lag_s, control_dt_s)),
            np.where(rise > 0, rise, np.inf),
            b.modulator_build_rate_bar_per_s * gain, b.modulator_dump_rate_bar_per_s * gain,
            b.modulator_active_build_rate_bar_per_s * gain,
            b.modulator_active_pressure_max_bar * gain,
            np.full(4, rest), np.full(4, control_dt_s - rest)])
        self._queue = np.zeros((int(round(t.brake_delay_s / control_dt_s)) + 1, 4))
        self._valves = np.full((2 * (int(ticks) + 2), 4), np.nan)  # (state, stop) per tick
        self._state = np.zeros((5, 4))  # drive, master, wheel brake, valve state, following
        self._state[3] = BUILD
        self._state[4] = 1.0
        self._ticks = 0
        self._none = BrakeCommand.none()

    @property
    def brake_nm(self) -> np.ndarray:
        """The master cylinder's torque at each wheel (the pedal path's output), N m."""
        return self._state[1]

    @property
    def wheel_brake_nm(self) -> np.ndarray:
        """The torque each wheel's brake applies (the master's, or the modulator's), N m."""
        return self._state[2]

    @property
    def state(self) -> np.ndarray:
        """Each wheel's valve state this tick (``DUMP`` .. ``ACTIVE_BUILD``)."""
        return self._state[3]

    def apply(self, torque_cmd_nm: np.ndarray, brake: BrakeCommand | None = None
              ) -> np.ndarray:
        """This tick's command in (the driver's request, and the modulator's intervention or
        None); the torque the wheels get this tick out (drive - brake)."""
        brake = self._none if brake is None else brake
        out = _apply(self._queue, self._valves, self._state, self._constants, self._ticks,
                     np.asarray(torque_cmd_nm, dtype=np.float64),
                     np.asarray(brake.state, dtype=np.float64),
                     np.asarray(brake.stop_nm, dtype=np.float64))
        self._ticks += 1
        return out

    def readings(self) -> np.ndarray:
        """The master cylinder's torque at each wheel, then each wheel's brake torque."""
        return self._state[1:3].ravel()

    def log_values(self) -> np.ndarray:
        """This tick's ``LOG_COLUMNS``: master cylinder's torques, wheels' brake torques,
        drive torques, valve states."""
        return self._state[[1, 2, 0, 3]].ravel()


@njit
def _apply(queue, valves, state, constants, ticks, torque_cmd, brake_state, brake_stop):
    """``Actuators.apply`` on its arrays (in place); the wheels' torques, drive - brake."""
    drive_gain, brake_gain, rise, build, dump, active_rate, active_max, late, rest = constants
    rows = queue.shape[0]
    for w in range(4):
        queue[ticks % rows, w] = max(-torque_cmd[w], 0.0)
    delayed = queue[(ticks + 1) % rows]  # the command of rows - 1 ticks ago
    drive, master, wheel, valve, following = state[0], state[1], state[2], state[3], state[4]
    vrows = valves.shape[0] // 2
    at, now, before = ticks % vrows, (ticks + 2) % vrows, (ticks + 1) % vrows
    valves[2 * at] = brake_state
    valves[2 * at + 1] = brake_stop
    out = np.empty(4)
    for w in range(4):
        drive[w] += drive_gain[w] * (max(torque_cmd[w], 0.0) - drive[w])
        previous = master[w]
        master[w] = min(previous + brake_gain[w] * (delayed[w] - previous), previous + rise[w])
        if late[w] > 0:
            _move(wheel, master, valves[2 * before], valves[2 * before + 1], late[w], following,
                  build, dump, active_rate, active_max, w)
        _move(wheel, master, valves[2 * now], valves[2 * now + 1], rest[w], following, build,
              dump, active_rate, active_max, w)
        valve[w] = BUILD if np.isnan(valves[2 * now, w]) else valves[2 * now, w]
        out[w] = drive[w] - wheel[w]
    return out


@njit
def _move(wheel, master, state, stop, span_s, following, build, dump, active_rate, active_max,
          w):
    """Wheel w's brake torque (in place) after span_s in its valve state (NaN: at rest);
    ``following``: 1 for a wheel at rest that has reached the master cylinder's (in place)."""
    m = master[w]
    if np.isnan(state[w]):
        # At rest: with the master cylinder's; handed back, up to it at the build rate.
        if following[w] > 0:
            wheel[w] = m
        else:
            wheel[w] = min(m, wheel[w] + build[w] * span_s)
            following[w] = 1.0 if wheel[w] >= m else 0.0
        return
    following[w] = 0.0
    active = state[w] == ACTIVE_BUILD
    top = active_max[w] if active else m
    if not np.isnan(stop[w]):
        top = min(top, stop[w])
    if state[w] == DUMP:
        floor = 0.0 if np.isnan(stop[w]) else min(stop[w], wheel[w])
        wheel[w] = max(wheel[w] - dump[w] * span_s, floor)
    elif state[w] != HOLD:
        rate = active_rate[w] if active else build[w]
        wheel[w] = min(wheel[w] + rate * span_s, max(top, wheel[w]))
    if not active:
        # The inlet valve's check valve: no more than a released pedal's pressure.
        wheel[w] = min(wheel[w], m)
