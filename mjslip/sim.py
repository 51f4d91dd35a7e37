"""The simulation loop: the one place that knows the order of a control tick.

Tick k (control period T = 1 / control_rate_hz, n = physics steps per tick):

1. observe the car's consistent snapshot (see ``mjslip.car``): ground truth
   and exact sensor values; tick 0 observes the initial state at t = 0,
   tick k > 0 the state at k T - dt (the start of the last physics step);
2. sensors: add the seeded noise;
3. estimator (never sees ground truth), then controller: steering command
   and four wheel torques;
4. actuators: Ackermann road-wheel targets, torques, drag;
5. append the log row (ground truth, sensors, estimates, commands);
6. n physics steps (tyre forces every step), then the divergence checks.

A diverging run raises ``SimulationDiverged`` naming the time and the
quantity; nothing is written for it.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from mjslip.car import CarPhysics
from mjslip.errors import SimulationDiverged
from mjslip.params import WHEELS
from mjslip.sensors import SENSOR_COLUMNS, Sensors, noise_model
from mjslip.steering import ackermann_rad
from mjslip import truth

AIRBORNE_LIMIT_S = 0.5
"""A wheel without road contact for longer than this has left the road."""

BODY_COLUMNS = ("t_s", "x_m", "y_m", "yaw_rad", "vx_mps", "vy_mps", "beta_rad",
                "yaw_rate_radps", "ax_mps2", "ay_mps2", "roll_rad", "pitch_rad", "steer_rad")
WHEEL_QUANTITIES = ("slip_ratio_{w}", "slip_angle_{w}_rad", "fx_{w}_n", "fy_{w}_n", "fz_{w}_n",
                    "mu_{w}", "omega_{w}_radps", "torque_{w}_nm", "vx_{w}_mps", "vy_{w}_mps")
WHEEL_COLUMNS = tuple(q.format(w=w) for q in WHEEL_QUANTITIES for w in WHEELS)
COMMAND_COLUMNS = ("steer_cmd_rad",) + tuple(f"torque_cmd_{w}_nm" for w in WHEELS)
ESTIMATE_COLUMNS = ("beta_hat_rad",)
COLUMNS = BODY_COLUMNS + WHEEL_COLUMNS + SENSOR_COLUMNS + ESTIMATE_COLUMNS + COMMAND_COLUMNS


@dataclasses.dataclass
class Episode:
    """One run: the log table (rows = control ticks) and its timing."""

    columns: tuple[str, ...]
    table: np.ndarray  # (ticks, columns)
    wall_time_s: float

    def column(self, name: str) -> np.ndarray:
        return self.table[:, self.columns.index(name)]

    def as_dict(self) -> dict[str, np.ndarray]:
        return {name: self.table[:, i] for i, name in enumerate(self.columns)}

    @property
    def sim_time_s(self) -> float:
        t = self.column("t_s")
        return float(t[-1] - t[0]) if len(t) > 1 else 0.0


def observe(car: CarPhysics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ground truth (body, wheel) and exact sensor values of the current snapshot."""
    rot = car.rotation()
    velocity = truth.horizontal_frame(rot, car.cm_velocity_body())
    specific_force = car.accelerometer()
    accel = truth.horizontal_frame(rot, specific_force) + np.array([0.0, 0.0, -9.81])
    omega = truth.horizontal_frame(rot, car.gyro())
    steer = float(car.steer_angles_rad().mean())
    pos = car.position_m()
    body = np.array([
        car.snapshot_time_s, pos[0], pos[1], car.yaw_rad(), velocity[0], velocity[1],
        float(truth.sideslip_rad(velocity[0], velocity[1])), omega[2], accel[0], accel[1],
        float(np.arctan2(rot[2, 1], rot[2, 2])), float(-np.arcsin(np.clip(rot[2, 0], -1, 1))),
        steer])
    spin = car.wheel_spin_radps()
    vx_w, vy_w = car.vx_wheel_mps, car.vy_wheel_mps
    wheel = np.concatenate([
        truth.slip_ratio(spin, car.radius_m, vx_w), truth.slip_angle_rad(vx_w, vy_w),
        car.fx_n, car.fy_n, car.fz_n, car.mu, spin, car.wheel_torque_nm(), vx_w, vy_w])
    fz = car.fz_n
    mu_seen = float(fz @ car.mu / fz.sum()) if fz.sum() > 0 else 0.0
    sensors = np.concatenate([[specific_force[0], specific_force[1], car.gyro()[2],
                               car.cm_velocity_body()[0], steer, mu_seen], spin])
    return body, wheel, sensors


class Simulation:
    """Runs one car in one world under a controller, tick by tick."""

    def __init__(self, car: CarPhysics, control_rate_hz: float, noise: str = "default",
                 seed: int = 0):
        self.car = car
        self.noise = noise_model(noise)
        self.seed = seed
        self.control_dt_s = 1.0 / control_rate_hz
        self.substeps = int(round(self.control_dt_s / car.timestep_s))

    def run(self, controller, duration_s: float, speed_mps: float, estimator=None) -> Episode:
        car, params = self.car, self.car.params
        rng = np.random.default_rng(self.seed)
        sensors = Sensors(self.noise, rng)
        car.reset(speed_mps)
        ticks = int(round(duration_s / self.control_dt_s)) + 1
        table = np.empty((ticks, len(COLUMNS)))
        start = time.perf_counter()
        for k in range(ticks):
            body, wheel, exact = observe(car)
            readings = dict(zip(SENSOR_COLUMNS, sensors.read(exact)))
            beta_hat = estimator.estimate(readings) if estimator is not None else np.nan
            t_s = k * self.control_dt_s
            steer_cmd, torque_cmd = controller.act(t_s, readings, self.control_dt_s)
            steer_cmd = float(np.clip(steer_cmd, -params.steer_max_rad, params.steer_max_rad))
            torque_cmd = np.clip(torque_cmd, -params.wheel_torque_max_nm,
                                 params.wheel_torque_max_nm)
            table[k] = np.concatenate([body, wheel, list(readings.values()), [beta_hat],
                                       [steer_cmd], torque_cmd])
            if k == ticks - 1:
                break
            car.command(ackermann_rad(steer_cmd, params.wheelbase_m, params.track_m),
                        torque_cmd, self.control_dt_s)
            car.step(self.substeps)
            self._check(car)
        return Episode(COLUMNS, table, time.perf_counter() - start)

    def _check(self, car: CarPhysics) -> None:
        t = car.data.time
        d = car.data
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            bad = "qpos" if not np.isfinite(d.qpos).all() else "qvel"
            raise SimulationDiverged(f"t={t:.3f} s: {bad} is not finite")
        warnings = car.warnings()
        if warnings:
            raise SimulationDiverged(f"t={t:.3f} s: MuJoCo warning "
                                     + ", ".join(f"{k} (x{v})" for k, v in warnings.items()))
        airborne_s = car.airborne_steps * car.timestep_s
        if airborne_s.max() > AIRBORNE_LIMIT_S:
            w = WHEELS[int(np.argmax(airborne_s))]
            pos = car.position_m()
            raise SimulationDiverged(
                f"t={t:.3f} s: wheel {w} left the road (no road contact for "
                f"{airborne_s.max():.2f} s, car at x={pos[0]:.1f} m, y={pos[1]:.1f} m)")
        speed = np.abs(car.wheel_spin_radps()).max()
        if speed > 1000.0:
            raise SimulationDiverged(f"t={t:.3f} s: wheel spin {speed:.0f} rad/s exceeds 1000")
