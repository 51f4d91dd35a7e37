"""A dm_control environment of any scenario, built the suite way.

``load(scenario, **overrides)`` returns a ``dm_control.rl.control.Environment``:

- ``Physics``: a ``dm_control.mujoco.Physics`` over the same ``MjData`` as a
  ``mjslip.car.CarPhysics`` (so dm_control's named indexing, rendering and
  viewer see the car), with named accessors for the car's state. Its
  ``step(n)`` is ``CarPhysics.step(n)``: the compiled tyre loop of
  ``mjslip run``, not MuJoCo's plain step.
- ``VehicleTask``: drives ``mjslip.sim.Ticker``, the tick of ``mjslip run``
  (observe, sensors with seeded noise, clip and log the commands,
  actuators, physics, divergence checks), so ground truth, sensors and the
  tyre model are exactly those of a run. ``initialize_episode`` resets the
  car at the scenario's start pose and speed.
- ``control.Environment`` owns the timing: control step 1 / control_rate_hz,
  physics_rate_hz / control_rate_hz substeps, time limit duration_s. An
  episode has duration_s * control_rate_hz steps and as many observations
  plus one, as a run has log rows.

Actions: ``[steer_rad, torque_fl_nm, torque_fr_nm, torque_rl_nm, torque_rr_nm]``
(the mean road-wheel steering angle target and the four wheel torques,
> 0 drive, < 0 brake), bounded by ``steer_max_rad`` and
``wheel_torque_max_nm``. Out-of-bounds actions are **clipped** to the
bounds (as ``mjslip run`` clips its controller's commands), not refused;
the clipped action is logged and kept in ``task.last_action``. The motor's
power and speed limits then apply as in a run.

Observations (an ``OrderedDict`` of float64 arrays): every sensor reading
under its ``mjslip.sensors.SENSOR_COLUMNS`` name (shape ()), and the
ground truth under ``truth/...``: the body quantities of
``mjslip.sim.BODY_COLUMNS`` (``truth/beta_rad``, ...; shape ()) and the
per-wheel quantities as (4,) arrays in wheel order fl, fr, rl, rr
(``truth/slip_ratio``, ``truth/slip_angle_rad``, ``truth/fz_n``, ...). A
policy that reads ``truth/`` keys is an oracle and must say so.

Reward (a dict of named terms, summed; ``task.reward_terms`` holds the last
one and ``task.reward_log`` every one of the episode), with the scales of
``RewardConfig``:

- ``tracking`` = exp(-(e / tracking_scale_m)^2), e the lateral offset of the
  centre of mass from the scenario's reference path (in [0, 1]);
- ``slip_penalty`` = -slip_weight * min(max |slip ratio| / slip_scale, 1);
- ``beta_penalty`` = -beta_weight * min(|beta| / beta_scale_rad, 1).

Termination (discount 0): the run diverged or left the road (the checks of
``mjslip run``: non-finite state, MuJoCo warning, a wheel off the road for
0.5 s, wheel spin beyond 1000 rad/s; ``task.termination_reason`` says which)
or the car's rectangle overlaps a traffic vehicle's. The time limit ends an
episode with discount 1.

Sensor noise: episode 0 of an environment uses ``seed`` exactly as
``mjslip run --seed`` does (so the scenario's driver as the policy gives the
run's log, ``task.episode()``); episode n > 0 uses the seed sequence
(seed, n).
"""

from __future__ import annotations

import collections
import dataclasses
import os

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    # Headless: dm_control picks its GL backend on import (EGL renders here).
    os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco as mujoco_lib  # noqa: E402
import numpy as np  # noqa: E402
from dm_control import mujoco  # noqa: E402
from dm_control.mujoco import wrapper  # noqa: E402
from dm_control.rl import control  # noqa: E402
from dm_control.suite import base  # noqa: E402
from dm_env import specs  # noqa: E402

from mjslip import scenario as scenario_mod
from mjslip.car import CarPhysics
from mjslip.errors import SimulationDiverged, UserError
from mjslip.params import WHEELS
from mjslip.scenario import Scenario
from mjslip.sensors import SENSOR_COLUMNS, noise_model
from mjslip.sim import BODY_COLUMNS, COLUMNS, WHEEL_QUANTITIES, Episode, Ticker
from mjslip.traffic import Traffic, boxes_overlap
from mjslip.world import World, build_world

ACTION_NAMES = ("steer_rad",) + tuple(f"torque_{w}_nm" for w in WHEELS)

_N_BODY = len(BODY_COLUMNS)
_SENSORS_AT = COLUMNS.index(SENSOR_COLUMNS[0])
_WHEEL_KEYS = tuple("truth/" + q.replace("_{w}", "") for q in WHEEL_QUANTITIES)
_BODY_KEYS = tuple("truth/" + c for c in BODY_COLUMNS)


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Scales of the reward terms (see the module doc)."""

    tracking_scale_m: float = 0.5
    """Lateral offset at which ``tracking`` has fallen to 1/e, m."""
    slip_weight: float = 0.25
    """Weight of the slip-ratio penalty."""
    slip_scale: float = 0.1
    """|slip ratio| at which the slip penalty saturates."""
    beta_weight: float = 0.25
    """Weight of the sideslip penalty."""
    beta_scale_rad: float = 0.1
    """|beta| at which the sideslip penalty saturates, rad."""


class Physics(mujoco.Physics):
    """dm_control's Physics over a CarPhysics' MjData, stepping with the tyre model."""

    car: CarPhysics

    @classmethod
    def from_world(cls, world: World) -> "Physics":
        car = CarPhysics(world)
        physics = cls(wrapper.MjData(car.data))
        physics.car = car
        physics._pristine = mujoco_lib.MjData(world.model)
        return physics

    # The car resets itself (``CarPhysics.reset`` leaves every derived array
    # at t = 0, the snapshot convention of mjslip.car); dm_control's reset
    # and its mj_forward after it would overwrite that snapshot. A used MjData
    # keeps leftovers that ``CarPhysics.reset`` does not clear before its
    # mj_forward (the brake torques live in the model's dof_frictionloss;
    # they change later episodes in the 8th digit), so every episode starts
    # from a copy of a never-stepped MjData with the brakes released, as a
    # run does.
    def reset(self, keyframe_id=None):
        self.car.command(np.zeros(2), np.zeros(4), 1.0)
        mujoco_lib.mj_copyData(self.car.data, self.car.model, self._pristine)

    def after_reset(self):
        pass

    def step(self, nstep: int = 1) -> None:
        """nstep physics steps of mjslip (tyre forces every step, compiled)."""
        self.car.step(nstep)

    # --- named state (the snapshot of mjslip.car) -------------------------
    def position_m(self) -> np.ndarray:
        return self.car.position_m().copy()

    def yaw_rad(self) -> float:
        return self.car.yaw_rad()

    def velocity_body_mps(self) -> np.ndarray:
        return self.car.cm_velocity_body().copy()

    def yaw_rate_radps(self) -> float:
        return float(self.car.gyro()[2])

    def wheel_spin_radps(self) -> np.ndarray:
        return self.car.wheel_spin_radps().copy()

    def steer_angles_rad(self) -> np.ndarray:
        """Road-wheel angles (fl, fr), rad."""
        return self.car.steer_angles_rad().copy()

    def wheel_torque_nm(self) -> np.ndarray:
        """Torque applied to each wheel over the last step (drive + brake), N m."""
        return self.car.wheel_torque_nm().copy()

    def tyre_forces_n(self) -> np.ndarray:
        """(3, 4) Fx, Fy, Fz per wheel, N."""
        return np.stack([self.car.fx_n, self.car.fy_n, self.car.fz_n])


class VehicleTask(base.Task):
    """A scenario as a dm_control task: the agent steers and applies wheel torques."""

    def __init__(self, scenario: Scenario, seed: int = 0, reward: RewardConfig = RewardConfig()):
        super().__init__(random=seed)
        self.scenario = scenario
        self.seed = seed
        self.reward_config = reward
        self.noise = noise_model(scenario.sim.noise)
        self.control_dt_s = 1.0 / scenario.sim.control_rate_hz
        self.ticks = int(round(scenario.duration_s / self.control_dt_s)) + 1
        self.path = scenario.reference_path()
        self.traffic = Traffic(scenario)
        self.episodes = 0
        self.ticker: Ticker | None = None
        self.k = 0
        self.readings = np.zeros(len(SENSOR_COLUMNS))
        self.last_action = np.zeros(5)
        self.reward_terms: dict[str, float] = {}
        self.reward_log: list[dict[str, float]] = []
        self.termination_reason: str | None = None
        self._s_hint: float | None = None

    # --- specs ----------------------------------------------------------------
    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        p = physics.car.params
        high = np.array([p.steer_max_rad] + [p.wheel_torque_max_nm] * 4)
        return specs.BoundedArray((5,), np.float64, -high, high, name="action")

    def observation_spec(self, physics: Physics) -> collections.OrderedDict:
        spec = collections.OrderedDict(
            (name, specs.Array((), np.float64, name)) for name in SENSOR_COLUMNS)
        spec.update((key, specs.Array((), np.float64, key)) for key in _BODY_KEYS)
        spec.update((key, specs.Array((4,), np.float64, key)) for key in _WHEEL_KEYS)
        return spec

    # --- episode --------------------------------------------------------------
    def initialize_episode(self, physics: Physics) -> None:
        sc = self.scenario
        physics.car.reset(sc.speed_mps, *sc.start_pose())
        seed = self.seed if self.episodes == 0 else np.random.SeedSequence((self.seed,
                                                                            self.episodes))
        self.episodes += 1
        # One spare row: dm_control's step limit is a float comparison.
        table = np.full((self.ticks + 1, len(COLUMNS)), np.nan)
        substeps = int(round(self.control_dt_s / physics.car.timestep_s))
        self.ticker = Ticker(physics.car, self.control_dt_s, substeps, self.noise,
                             np.random.default_rng(seed), self.ticks, table)
        self.k = 0
        self.readings = self.ticker.observe(0)
        self.reward_log = []
        self.termination_reason = None
        self._s_hint = None

    def before_step(self, action, physics: Physics) -> None:
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (5,):
            raise UserError(f"action: expected shape (5,) {ACTION_NAMES}, got {action.shape}")
        steer, torque = self.ticker.finish(self.k, self.readings, np.nan, float(action[0]),
                                           np.ascontiguousarray(action[1:]))
        self.last_action = np.concatenate([[steer], torque])
        self.ticker.actuate(steer, torque)

    def after_step(self, physics: Physics) -> None:
        try:
            self.ticker.check()
        except SimulationDiverged as exc:
            self.termination_reason = str(exc)
        self.k += 1
        self.readings = self.ticker.observe(self.k)
        # Logged again with the commands at the next step; here for the last row.
        self.ticker.table[self.k, _SENSORS_AT:_SENSORS_AT + len(SENSOR_COLUMNS)] = self.readings
        if self.termination_reason is None and len(self.traffic):
            row = self.ticker.table[self.k]
            ego = row[[1, 2, 3]][None, :]  # x, y, yaw
            p = physics.car.params
            poses = self.traffic.poses(row[0])
            for vehicle, pose in zip(self.traffic.vehicles, poses):
                if boxes_overlap(ego, (p.body_half_length_m, p.body_half_width_m), pose,
                                 (vehicle.length_m / 2, vehicle.width_m / 2))[0]:
                    self.termination_reason = f"t={row[0]:.3f} s: collision with traffic"
                    break

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        row = self.ticker.table[self.k]
        obs = collections.OrderedDict(
            (name, np.array(v)) for name, v in zip(SENSOR_COLUMNS, self.readings))
        obs.update((key, np.array(v)) for key, v in zip(_BODY_KEYS, row[:_N_BODY]))
        wheel = row[_N_BODY:_N_BODY + 4 * len(WHEEL_QUANTITIES)].reshape(-1, 4)
        obs.update((key, wheel[i].copy()) for i, key in enumerate(_WHEEL_KEYS))
        return obs

    def get_reward(self, physics: Physics) -> float:
        terms = self.reward_terms_now()
        self.reward_terms = terms
        self.reward_log.append(terms)
        return float(sum(terms.values()))

    def reward_terms_now(self) -> dict[str, float]:
        """The reward terms of the current snapshot (see the module doc)."""
        cfg, row = self.reward_config, self.ticker.table[self.k]
        x, y, beta = row[1], row[2], row[6]
        slip = row[_N_BODY:_N_BODY + 4]
        if not np.isfinite([x, y, beta]).all() or not np.isfinite(slip).all():
            return {"tracking": 0.0, "slip_penalty": -cfg.slip_weight,
                    "beta_penalty": -cfg.beta_weight}
        self._s_hint, lateral = self.path.project(x, y, self._s_hint)
        return {
            "tracking": float(np.exp(-(lateral / cfg.tracking_scale_m) ** 2)),
            "slip_penalty": -cfg.slip_weight * min(float(np.abs(slip).max()) / cfg.slip_scale,
                                                   1.0),
            "beta_penalty": -cfg.beta_weight * min(abs(float(beta)) / cfg.beta_scale_rad, 1.0),
        }

    def get_termination(self, physics: Physics):
        return 0.0 if self.termination_reason is not None else None

    def episode(self) -> Episode:
        """The log of the episode so far, as ``mjslip run`` writes it (one row per tick)."""
        return Episode(COLUMNS, self.ticker.table[:self.k + 1].copy(), 0.0)


def build(scenario: Scenario, seed: int = 0, reward: RewardConfig = RewardConfig(),
          world: World | None = None) -> control.Environment:
    """The environment of a loaded scenario (world: a prebuilt one, e.g. with a camera)."""
    sc = scenario
    if world is None:
        world = build_world(sc.surfaces(), sc.car, sc.sim.physics_rate_hz, where=sc.source,
                            cones=sc.course()[0])
    physics = Physics.from_world(world)
    task = VehicleTask(sc, seed, reward)
    return control.Environment(physics, task, time_limit=sc.duration_s,
                               control_timestep=1.0 / sc.sim.control_rate_hz)


def load(scenario: str | Scenario, speed_kmh: float | None = None, mu: float | None = None,
         sets: list[str] | tuple[str, ...] = (), seed: int = 0,
         reward: RewardConfig = RewardConfig(), **overrides) -> control.Environment:
    """A dm_control Environment of a scenario (name, TOML path or loaded Scenario).

    ``overrides`` are scenario fields by dotted key with ``__`` for the dots,
    e.g. ``duration_s=2.0``, ``road__mu=0.6``, ``sim__noise="none"``; they
    are applied as ``--set`` items after ``sets``.
    """
    items = list(sets) + [f"{k.replace('__', '.')}={_toml(v)}" for k, v in overrides.items()]
    if isinstance(scenario, Scenario):
        if speed_kmh is not None or mu is not None or items:
            scenario = scenario_mod.load(scenario.source, speed_kmh, mu, items)
    else:
        scenario = scenario_mod.load(scenario, speed_kmh, mu, items)
    return build(scenario, seed, reward)


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace('"', '\\"') + '"'
    return repr(value)


def driver_policy(env: control.Environment, controller: str = "driver", seed: int = 0):
    """The scenario's controller (``mjslip.run.make_controller``) as a policy time_step -> action.

    It reads only the sensor readings of the observation (not ``truth/``),
    as in ``mjslip run``; it is rebuilt at the first step of each episode.
    """
    from mjslip.run import make_controller

    task: VehicleTask = env.task
    car = env.physics.car
    state = {}

    def policy(time_step) -> np.ndarray:
        if time_step.first() or "controller" not in state:
            state["controller"] = make_controller(controller, car, task.scenario, seed)
        values = {name: float(time_step.observation[name]) for name in SENSOR_COLUMNS}
        steer, torque = state["controller"].act(task.k * task.control_dt_s, values,
                                                task.control_dt_s)
        return np.concatenate([[float(steer)], np.asarray(torque, dtype=np.float64)])

    return policy
