"""A speed-holding driver that steers by an open-loop programme.

``SpeedHold`` is a PI controller on the measured longitudinal speed with a
drag and rolling-resistance feedforward and the target's own acceleration
as feedforward (so a braking curve ahead of a bend is followed, not
chased), acting through a driver's pedals:
the foot stays on the accelerator or the brake until the demand clearly
asks for the other (hysteresis ``pedal_hysteresis_n``; in between it
coasts), and the force changes at most at ``pedal_rate_n_per_s`` (a foot's
speed on a pedal). ``wheel_torques`` turns the force into four wheel
torques with the car's drive or brake split (no slip control, no ABS: that
is what the study controllers add). Asked to stay stopped, it holds the
brakes. Positive torque is drive, negative is brake (a friction torque: it
can lock a wheel, never turn it backwards).
``OpenLoopDriver`` combines the speed hold with a steering signal
(``mjslip.protocols.steer.SteerSignal`` or any function of time).
"""

from __future__ import annotations

import numpy as np

from mjslip.constants import GRAVITY_MPS2
from mjslip.vehicle.params import FRONT, VehicleParams


def wheel_torques(force_n: float, params: VehicleParams, vx_mps: float = 0.0) -> np.ndarray:
    """Split a longitudinal force demand into wheel torques (fl, fr, rl, rr), N m.

    A force against the motion is braking (negative torque: friction brakes
    oppose the motion either way, so a car sliding backwards is stopped by
    its brakes, not by spinning its wheels forward); a force along a forward
    motion is drive; a backward force on a car moving backwards is nothing
    (no reverse gear).
    """
    moving_back = vx_mps < -0.3
    if force_n >= 0 and not moving_back:
        share, sign = params.drive_front_share, 1.0
    elif force_n < 0 and not moving_back or force_n > 0 and moving_back:
        share, sign = params.brake_front_share, -1.0
    else:
        return np.zeros(4)
    axle = np.where(FRONT, share, 1.0 - share)
    torque = sign * abs(force_n) * axle / 2 * params.wheel_radius_m
    return np.minimum(np.maximum(torque, -params.wheel_torque_max_nm), params.wheel_torque_max_nm)


class SpeedHold:
    """PI speed control on the measured vx, with resistance feedforward, through pedals."""

    def __init__(self, params: VehicleParams, target_mps: float, kp_per_s: float = 1.0,
                 ki_per_s2: float = 0.3, pedal_hysteresis_n: float = 0.03 * 1700 * GRAVITY_MPS2,
                 pedal_rate_n_per_s: float = 1.0 * 1700 * GRAVITY_MPS2):
        """Gains per unit mass; the pedal defaults are for the 1700 kg car (0.03 g of
        hysteresis, 1 g/s of pedal rate) and scale with the car's mass."""
        self.params = params
        self.target_mps = target_mps
        self.kp, self.ki = kp_per_s, ki_per_s2
        scale = params.mass_kg / 1700.0
        self.hysteresis_n = pedal_hysteresis_n * scale
        self.rate_n_per_s = pedal_rate_n_per_s * scale
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.force = 0.0
        self.braking = False
        self._last_target = None

    def force_n(self, vx_mps: float, dt_s: float) -> float:
        p = self.params
        if self.target_mps < 0.1 and abs(vx_mps) < 0.3:
            # Stopped and asked to stay stopped: hold the brakes, as a driver does.
            self.integral = 0.0
            demand = -0.3 * p.mass_kg * GRAVITY_MPS2
        else:
            error = self.target_mps - vx_mps
            resistance = (0.5 * p.air_density_kgpm3 * p.drag_area_m2 * vx_mps * abs(vx_mps)
                          + p.tyre.rolling_resistance * p.mass_kg * GRAVITY_MPS2
                          * np.tanh(vx_mps))
            target_accel = (0.0 if self._last_target is None
                            else (self.target_mps - self._last_target) / dt_s)
            demand = (p.mass_kg * (self.kp * error + self.ki * self.integral + target_accel)
                      + resistance)
            limit = 4 * p.wheel_torque_max_nm / p.wheel_radius_m
            if abs(demand) < limit:  # integrate only while unsaturated (anti-windup)
                self.integral += error * dt_s
            demand = min(max(float(demand), -limit), limit)  # np.clip costs 5 us a tick
        self._last_target = self.target_mps
        # The foot changes pedal only when the demand clearly asks for the other one.
        if self.braking and demand > self.hysteresis_n:
            self.braking = False
        elif not self.braking and demand < -self.hysteresis_n:
            self.braking = True
        wanted = min(demand, 0.0) if self.braking else max(demand, 0.0)
        step = self.rate_n_per_s * dt_s
        self.force += min(max(wanted - self.force, -step), step)
        return self.force


def floored(params: VehicleParams, t_s: float, pedals, torque_nm):
    """The wheel torques with a pedal floored: ``pedals`` = (full_drive_from_s,
    full_brake_from_s). From the first, the driven wheels get full drive torque (split as
    the drive split, the motor's power limit still applies; no traction control); from the
    second, every brake its full torque (no ABS), which wins."""
    full_drive_from_s, full_brake_from_s = pedals
    if t_s >= full_brake_from_s:
        return -params.wheel_torque_max_nm * np.ones(4)
    if t_s >= full_drive_from_s:
        share = np.where(FRONT, params.drive_front_share, 1.0 - params.drive_front_share)
        return params.wheel_torque_max_nm * share / share.max()
    return torque_nm


class OpenLoopDriver:
    """Holds a speed and steers by a programme; reads sensors only."""

    name = "open-loop"
    description = "PI speed hold with an open-loop steering programme"
    oracle = False

    def __init__(self, params: VehicleParams, control_dt_s: float, target_speed_mps, steer,
                 coast_from_x_m: float = np.inf, torque_excitation=None,
                 pedals: tuple[float, float] = (np.inf, np.inf)):
        """target_speed_mps: a number, or a function of time (s) giving it; steer: t -> rad.

        Past ``coast_from_x_m`` (GNSS x) no torque is applied (throttle
        released); ``torque_excitation``, if given, is a function of time
        returning four wheel torques added to the speed hold's (N m);
        ``pedals``: the times from which the accelerator and the brake are floored
        (see ``floored``).
        """
        self.pedals = pedals
        self.params = params
        self.control_dt_s = control_dt_s
        self.steer = steer
        self.coast_from_x_m = coast_from_x_m
        self.torque_excitation = torque_excitation
        self.speed_ref = (target_speed_mps if callable(target_speed_mps)
                          else (lambda t, v=target_speed_mps: v))
        self.speed = SpeedHold(params, self.speed_ref(0.0))

    def reset(self) -> None:
        self.speed.reset()

    def act(self, t_s: float, readings, estimates):
        """Return (steer_rad, torque_nm[4]) for this control tick."""
        vx = readings["sensor_vx_mps"]
        self.speed.target_mps = self.speed_ref(t_s)
        torque = wheel_torques(self.speed.force_n(vx, self.control_dt_s), self.params, vx)
        if readings["gnss_x_m"] >= self.coast_from_x_m:
            torque = np.zeros(4)
        if self.torque_excitation is not None:
            torque = torque + self.torque_excitation(t_s)
        return self.steer(t_s), floored(self.params, t_s, self.pedals, torque)
