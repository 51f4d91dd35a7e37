"""Open-loop steering programmes and a speed-holding driver.

``SteerProgramme`` gives the (mean road-wheel) steering angle as a function
of time. ``SpeedHold`` is a PI controller on the measured longitudinal speed
with a drag and rolling-resistance feedforward; it turns a force demand into
four wheel torques with the car's drive or brake split (no slip control, no
ABS: that is what the study controllers add). Asked to stay stopped, it
holds the brakes. Positive torque is drive, negative is brake (a friction
torque: it can lock a wheel, never turn it backwards). ``OpenLoopDriver``
combines the two.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjslip.params import FRONT, GRAVITY_MPS2, VehicleParams


def multisine(rms: float, bandwidth_hz: float, seed: int, n_tones: int = 24):
    """Band-limited random signal: tones over (0.05, bandwidth] Hz with seeded phases.

    Returns f(t) with the given RMS; smooth, deterministic by seed, and with
    no energy above the bandwidth (a standard system-identification input).
    """
    rng = np.random.default_rng(seed)
    freqs = np.linspace(0.05, bandwidth_hz, n_tones)
    phases = rng.uniform(0.0, 2 * np.pi, n_tones)
    gain = rms * np.sqrt(2.0 / n_tones)
    return lambda t: float(gain * np.sum(np.sin(2 * np.pi * freqs * t + phases)))


@dataclasses.dataclass(frozen=True)
class SteerProgramme:
    kind: str = "none"
    """none | constant | step | sine | ramp | sine-dwell | random."""
    amplitude_rad: float = 0.0
    """Road-wheel angle (ramp: rate in rad/s; random: RMS)."""
    start_s: float = 0.0
    """Time the step, sine, ramp or sine with dwell begins (BOS), s."""
    frequency_hz: float = 0.5
    """Sine and sine-with-dwell frequency, Hz."""
    dwell_s: float = 0.5
    """Sine with dwell: hold at the second peak, s."""
    bandwidth_hz: float = 2.0
    """Random: highest frequency, Hz."""
    seed: int = 0
    """Random: phases."""

    def __post_init__(self):
        if self.kind == "random":
            object.__setattr__(self, "_random",
                               multisine(self.amplitude_rad, self.bandwidth_hz, self.seed))

    def completion_s(self) -> float:
        """Sine with dwell: completion of steer (COS), s."""
        return self.start_s + 1.0 / self.frequency_hz + self.dwell_s

    def angle_rad(self, t_s: float) -> float:
        if self.kind == "none":
            return 0.0
        if self.kind == "constant":
            return self.amplitude_rad
        if t_s < self.start_s:
            return 0.0
        tau = t_s - self.start_s
        if self.kind == "step":
            return self.amplitude_rad
        if self.kind == "ramp":
            return self.amplitude_rad * tau
        if self.kind == "random":
            return self._random(tau)
        omega = 2 * np.pi * self.frequency_hz
        if self.kind == "sine":
            return self.amplitude_rad * np.sin(omega * tau)
        # Sine with dwell (FMVSS 126): 3/4 of a sine, hold the second peak, finish.
        peak = 0.75 / self.frequency_hz
        if tau < peak:
            return self.amplitude_rad * np.sin(omega * tau)
        if tau < peak + self.dwell_s:
            return -self.amplitude_rad
        if tau < 1.0 / self.frequency_hz + self.dwell_s:
            return self.amplitude_rad * np.sin(omega * (tau - self.dwell_s))
        return 0.0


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
        if self.target_mps < 0.1 and abs(vx_mps) < 0.3:
            # Stopped and asked to stay stopped: hold the brakes, as a driver does.
            self.integral = 0.0
            return -0.3 * p.mass_kg * GRAVITY_MPS2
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

    def __init__(self, params: VehicleParams, target_speed_mps, steer: SteerProgramme,
                 coast_from_x_m: float = np.inf, torque_excitation=None):
        """target_speed_mps: a number, or a function of time (s) giving it.

        Past ``coast_from_x_m`` (GNSS x) no torque is applied (throttle
        released); ``torque_excitation``, if given, is a function of time
        returning four wheel torques added to the speed hold's (N m).
        """
        self.params = params
        self.steer = steer
        self.coast_from_x_m = coast_from_x_m
        self.torque_excitation = torque_excitation
        self.speed_ref = (target_speed_mps if callable(target_speed_mps)
                          else (lambda t, v=target_speed_mps: v))
        self.speed = SpeedHold(params, self.speed_ref(0.0))

    def act(self, t_s: float, sensors: dict[str, float], dt_s: float):
        """Return (steer_rad, torque_nm[4]) for this control tick."""
        self.speed.target_mps = self.speed_ref(t_s)
        force = self.speed.force_n(sensors["sensor_vx_mps"], dt_s)
        torque = wheel_torques(force, self.params, sensors["sensor_vx_mps"])
        if sensors["gnss_x_m"] >= self.coast_from_x_m:
            torque = np.zeros(4)
        if self.torque_excitation is not None:
            torque = torque + self.torque_excitation(t_s)
        return self.steer.angle_rad(t_s), torque
