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

``Ticker`` holds these steps for one episode; ``Simulation.run`` drives it
with a controller, ``mjslip.env`` with a dm_control agent's actions, so
both are this one loop.

Speed: the observation, the log row, the actuators, the physics and a
first divergence test are compiled (numba) calls on views bound once per
run, so the Python per tick is little more than the controller's; the
full checks run only when that test flags something.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from mjslip.car import CarPhysics
from mjslip.errors import SimulationDiverged
from mjslip.native import njit
from mjslip.params import WHEELS
from mjslip.sensors import SENSOR_COLUMNS, NoiseModel, Sensors, noise_model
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


# The truth formulas compiled as they are, so the log rows are built without
# Python per quantity.
_slip_ratio = njit(truth.slip_ratio)
_slip_angle_rad = njit(truth.slip_angle_rad)
_sideslip_rad = njit(truth.sideslip_rad)
_horizontal_frame = njit(truth.horizontal_frame)

_N_BODY, _N_SENSOR = len(BODY_COLUMNS), len(SENSOR_COLUMNS)
_N_QUANTITIES, _N_WHEELS = len(WHEEL_QUANTITIES), len(WHEELS)
_SENSOR_AT = _N_BODY + len(WHEEL_COLUMNS)  # first sensor column of a log row


@njit
def _observe_into(table, k, t_s, exact, rot, cm_vel, acc, gyro, steer_angles, pos, spin,
                  radius, fx, fy, fz, mu, vx_w, vy_w, torque):
    """Ground truth into table[k, :_SENSOR_AT]; exact sensor values into ``exact``.

    Writes the columns in BODY_COLUMNS, then WHEEL_COLUMNS, then SENSOR_COLUMNS order.
    """
    row = table[k]
    velocity = _horizontal_frame(rot, cm_vel)
    accel = _horizontal_frame(rot, acc)
    omega = _horizontal_frame(rot, gyro)
    steer = (steer_angles[0] + steer_angles[1]) / 2.0
    row[0] = t_s
    row[1] = pos[0]
    row[2] = pos[1]
    row[3] = np.arctan2(rot[1, 0], rot[0, 0])
    row[4] = velocity[0]
    row[5] = velocity[1]
    row[6] = _sideslip_rad(velocity[0], velocity[1]).item()
    row[7] = omega[2]
    row[8] = accel[0] + 0.0  # (gravity is along z)
    row[9] = accel[1] + 0.0
    row[10] = np.arctan2(rot[2, 1], rot[2, 2])
    row[11] = -np.arcsin(np.minimum(np.maximum(rot[2, 0], -1.0), 1.0))
    row[12] = steer
    wheel = row[_N_BODY:_SENSOR_AT].reshape(_N_QUANTITIES, _N_WHEELS)
    wheel[0] = _slip_ratio(spin, radius, vx_w)
    wheel[1] = _slip_angle_rad(vx_w, vy_w)
    wheel[2] = fx
    wheel[3] = fy
    wheel[4] = fz
    wheel[5] = mu
    wheel[6] = spin
    wheel[7] = torque
    wheel[8] = vx_w
    wheel[9] = vy_w
    total_fz = fz.sum()
    exact[0] = acc[0]
    exact[1] = acc[1]
    exact[2] = gyro[2]
    exact[3] = cm_vel[0]
    exact[4] = steer
    exact[5] = np.dot(fz, mu) / total_fz if total_fz > 0 else 0.0
    exact[6:10] = spin
    exact[10] = pos[0]
    exact[11] = pos[1]
    exact[12] = row[3]


def _observe_args(car: CarPhysics) -> tuple:
    """The car's live arrays that ``_observe_into`` reads (views: bind once)."""
    return (car.rotation(), car.cm_velocity_body(), car.accelerometer(), car.gyro(),
            car.steer_angles_rad(), car.position_m(), car.wheel_spin_radps(), car.radius_m,
            car.fx_n, car.fy_n, car.fz_n, car.mu, car.vx_wheel_mps, car.vy_wheel_mps,
            car.wheel_torque_nm())


@njit
def _finish_row(table, k, readings, beta_hat, steer_cmd, torque_cmd, steer_max, torque_max):
    """Clip the commands and log them with the readings; return (steer, torques) clipped."""
    steer = np.minimum(np.maximum(steer_cmd, -steer_max), steer_max)  # = np.clip
    torque = np.minimum(np.maximum(torque_cmd, -torque_max), torque_max)
    row = table[k]
    row[_SENSOR_AT:_SENSOR_AT + _N_SENSOR] = readings
    at = _SENSOR_AT + _N_SENSOR
    row[at] = beta_hat
    row[at + 1] = steer
    row[at + 2:at + 6] = torque
    return steer, torque


@njit
def _suspect(qpos, qvel, warning_counts, airborne_steps, timestep, spin):
    """True if any divergence check might fail (``check`` decides)."""
    if not (np.isfinite(qpos).all() and np.isfinite(qvel).all()):
        return True
    if (warning_counts > 0).any():
        return True
    if (airborne_steps * timestep > AIRBORNE_LIMIT_S).any():
        return True
    return (np.abs(spin) > 1000.0).any()


class Ticker:
    """The ticks of one episode in the order of the module doc, for any driver of the loop.

    ``Simulation.run`` calls it with a controller; ``mjslip.env`` calls the
    same methods from a dm_control task, so both run one loop. Per tick k:
    ``observe(k)`` (steps 1-2: truth into ``table[k]``, returns the noisy
    readings), ``finish(k, ...)`` (clip and log the commands, step 5),
    ``advance(steer, torque)`` (steps 4 and 6: actuators, physics, checks;
    raises ``SimulationDiverged``). The car must already be reset.
    """

    def __init__(self, car: CarPhysics, control_dt_s: float, substeps: int, noise: NoiseModel,
                 rng: np.random.Generator, ticks: int, table: np.ndarray | None = None):
        self.car = car
        self.control_dt_s = control_dt_s
        self.substeps = substeps
        # The generator is this run's own, so the noise can be drawn in blocks.
        self.sensors = Sensors(noise, rng, prefetch_ticks=min(ticks, 1024))
        self.table = np.empty((ticks, len(COLUMNS))) if table is None else table
        self.exact = np.empty(_N_SENSOR)
        # Everything the tick reads, bound once: the per-tick Python is the
        # controller's; the rest is a few compiled calls.
        self._observe_args = _observe_args(car)
        d = car.data
        self._data = d
        self._check_args = (d.qpos, d.qvel, d.warning.number, car.airborne_steps,
                            car.timestep_s, car.wheel_spin_radps())
        p = car.params
        self._limits = (p.steer_max_rad, p.wheel_torque_max_nm)
        self._geometry = (p.wheelbase_m, p.track_m)

    def observe(self, k: int) -> np.ndarray:
        """Truth of the current snapshot into table[k]; returns the noisy sensor readings."""
        _observe_into(self.table, k, self.car.snapshot_time_s, self.exact, *self._observe_args)
        return self.sensors.read(self.exact)

    def finish(self, k: int, readings: np.ndarray, beta_hat: float, steer_cmd: float,
               torque_cmd: np.ndarray) -> tuple[float, np.ndarray]:
        """Clip the commands to the car's limits and log row k; returns them clipped."""
        return _finish_row(self.table, k, readings, beta_hat, steer_cmd, torque_cmd,
                           *self._limits)

    def advance(self, steer_rad: float, torque_nm: np.ndarray) -> None:
        """Actuators, one control period of physics steps, then the divergence checks."""
        self.actuate(steer_rad, torque_nm)
        self.car.step(self.substeps)
        self.check()

    def actuate(self, steer_rad: float, torque_nm: np.ndarray) -> None:
        """Step 4: Ackermann road-wheel targets over one control period, torques, drag."""
        # numpy's geometry, not a compiled copy: its tan/arctan differ from
        # libm's in the last bit, and the steering feeds the dynamics.
        self.car.command(ackermann_rad(steer_rad, *self._geometry), torque_nm,
                         self.control_dt_s)

    def check(self) -> None:
        """The divergence checks after the physics (compiled pre-test, full test if flagged)."""
        if _suspect(*self._check_args):
            check(self.car)


class Simulation:
    """Runs one car in one world under a controller, tick by tick."""

    def __init__(self, car: CarPhysics, control_rate_hz: float, noise: str = "default",
                 seed: int = 0):
        self.car = car
        self.noise = noise_model(noise)
        self.seed = seed
        self.control_dt_s = 1.0 / control_rate_hz
        self.substeps = int(round(self.control_dt_s / car.timestep_s))

    def ticker(self, ticks: int) -> Ticker:
        """A ``Ticker`` for this simulation's car, noise and seed (the car already reset)."""
        return Ticker(self.car, self.control_dt_s, self.substeps, self.noise,
                      np.random.default_rng(self.seed), ticks)

    def run(self, controller, duration_s: float, speed_mps: float, estimator=None,
            start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
            on_tick=None) -> Episode:
        """Drive for duration_s from start_pose (x, y, yaw), rolling at speed_mps.

        ``on_tick(k, car, table)``, if given, is called once row k is complete
        (before the tick's physics), e.g. to draw a video frame; it must not
        change the simulation.
        """
        car = self.car
        ticks = int(round(duration_s / self.control_dt_s)) + 1
        car.reset(speed_mps, *start_pose)
        tick = self.ticker(ticks)
        table, control_dt = tick.table, self.control_dt_s
        observe, finish, advance = tick.observe, tick.finish, tick.advance
        start = time.perf_counter()
        for k in range(ticks):
            readings = observe(k)
            values = dict(zip(SENSOR_COLUMNS, readings))
            beta_hat = estimator.estimate(values) if estimator is not None else np.nan
            steer_cmd, torque_cmd = controller.act(k * control_dt, values, control_dt)
            steer_cmd, torque_cmd = finish(k, readings, float(beta_hat), float(steer_cmd),
                                           np.asarray(torque_cmd, dtype=np.float64))
            if on_tick is not None:
                on_tick(k, car, table)
            if k == ticks - 1:
                break
            advance(steer_cmd, torque_cmd)
        return Episode(COLUMNS, table, time.perf_counter() - start)

def check(car: CarPhysics) -> None:
    """The divergence checks: raise ``SimulationDiverged`` naming the time and quantity."""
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
