"""The dm_control parts of ``mjslip.env``: the Physics, the Task, the Environment.

Imported by ``mjslip.env.build`` once the GL backend is chosen (see
``mjslip.env``, which documents observations, actions, rewards and
termination).
"""

from __future__ import annotations

import collections

import mujoco as mujoco_lib
import numpy as np
from dm_control import mujoco
from dm_control.mujoco import wrapper
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from mjslip import controllers
from mjslip.constants import WHEELS
from mjslip.env.reward import RewardConfig, Snapshot
from mjslip.env.tasks import get as get_task
from mjslip.errors import SimulationDiverged, UserError
from mjslip.protocols.traffic import boxes_overlap
from mjslip.runs.plan import RunPlan
from mjslip.runs.run import make_estimator
from mjslip.sim.layout import BODY_COLUMNS, TRUTH_COLUMNS, WHEEL_QUANTITIES
from mjslip.sim.loop import Episode, Ticker, start_motion
from mjslip.vehicle.car import CarPhysics
from mjslip.vehicle.sensors import SENSOR_COLUMNS, noise_model
from mjslip.vehicle.world import World

ACTION_NAMES = ("steer_rad",) + tuple(f"torque_{w}_nm" for w in WHEELS)

_N_BODY = len(BODY_COLUMNS)
_BODY_KEYS = tuple("truth/" + c for c in BODY_COLUMNS)


def _wheel_key(quantity: str) -> str:
    """The log name without the wheel (truth/slip_ratio), or with "wheel" for it where that
    would be a body column's name (truth/vx_wheel_mps, not the body's truth/vx_mps)."""
    name = quantity.replace("_{w}", "")
    return "truth/" + (quantity.replace("{w}", "wheel") if name in BODY_COLUMNS else name)


_WHEEL_KEYS = tuple(_wheel_key(q) for q in WHEEL_QUANTITIES)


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
    # at t = 0, the snapshot convention of mjslip.vehicle.car); dm_control's reset
    # and its mj_forward after it would overwrite that snapshot. A used MjData
    # keeps leftovers that ``CarPhysics.reset`` does not clear before its
    # mj_forward (warm-start accelerations change later episodes in the last
    # digits), so every episode starts from a copy of a never-stepped MjData
    # with the brakes released, as a run does.
    def reset(self, keyframe_id=None):
        self.car.command(np.zeros(2), np.zeros(4), 1.0)
        mujoco_lib.mj_copyData(self.car.data, self.car.model, self._pristine)

    def after_reset(self):
        pass

    def step(self, nstep: int = 1) -> None:
        """nstep physics steps of mjslip (tyre forces every step, compiled)."""
        self.car.step(nstep)

    # --- named state (the snapshot of mjslip.vehicle.car) -------------------------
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
    """A run plan as a dm_control task: the agent steers and applies wheel torques.

    ``reward``: a ``RewardConfig`` or a task of ``mjslip.env.tasks`` (``terms``, ``total``);
    ``observe_truth``: the ``truth/...`` keys in the observation too.
    """

    def __init__(self, plan: RunPlan, reward=RewardConfig(), observe_truth: bool = False):
        super().__init__(random=plan.seed)
        self.plan = plan
        self.scenario = plan.scenario
        self.seed = plan.seed
        self.reward = reward
        self.observe_truth = observe_truth
        self.noise = noise_model(plan.scenario.sim.noise)
        self.control_dt_s = plan.control_dt_s
        self.ticks = int(round(plan.duration_s / self.control_dt_s)) + 1
        self.path = plan.reference_path
        self.traffic = plan.traffic
        self.episodes = 0
        self.ticker: Ticker | None = None
        self.estimator = None
        self.k = 0
        self.readings = np.zeros(len(SENSOR_COLUMNS))
        self.estimates: np.ndarray | None = None
        self.last_action = np.zeros(5)
        self.reward_terms: dict[str, float] = {}
        self.reward_log: list[dict[str, float]] = []
        self.termination_reason: str | None = None
        self._s_hint: float | None = None
        self._pose: list[int] = []

    # --- specs ----------------------------------------------------------------
    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        p = physics.car.params
        high = np.array([p.steer_max_rad] + [p.wheel_torque_max_nm] * 4)
        return specs.BoundedArray((5,), np.float64, -high, high, name="action")

    def _estimate_keys(self, physics: Physics) -> tuple[str, ...]:
        if self.estimator is None and self.plan.estimator is not None:
            self.estimator = make_estimator(self.plan)
        return tuple(f"estimate/{n}" for n in (self.estimator.outputs if self.estimator else ()))

    def observation_spec(self, physics: Physics) -> collections.OrderedDict:
        spec = collections.OrderedDict(
            (name, specs.Array((), np.float64, name)) for name in SENSOR_COLUMNS)
        spec.update((key, specs.Array((), np.float64, key))
                    for key in self._estimate_keys(physics))
        if self.observe_truth:
            spec.update(truth_spec())
        return spec

    def reseed(self, seed: int) -> None:
        """The next episode's noise is that of ``mjslip run --seed seed`` (then (seed, n))."""
        self.seed = seed
        self.episodes = 0

    # --- episode --------------------------------------------------------------
    def initialize_episode(self, physics: Physics) -> None:
        plan = self.plan
        physics.car.reset(plan.entry_speed_mps, *plan.start_pose,
                          *start_motion(physics.car, plan.start_cornering))
        seed = self.seed if self.episodes == 0 else np.random.SeedSequence((self.seed,
                                                                            self.episodes))
        self.episodes += 1
        self._estimate_keys(physics)
        substeps = int(round(self.control_dt_s / physics.car.timestep_s))
        # One spare row: dm_control's step limit is a float comparison.
        self.ticker = Ticker(physics.car, self.control_dt_s, substeps, self.noise,
                             np.random.default_rng(seed), self.ticks + 1, self.estimator,
                             timing=plan.scenario.sim.timing,
                             speed_reference=plan.scenario.sim.speed_reference)
        self.ticker.table[:] = np.nan
        layout = self.ticker.layout
        self._pose = layout.indices(("x_m", "y_m", "yaw_rad"))
        self.k = 0
        self._observe()
        self.reward_log = []
        self.termination_reason = None
        self._s_hint = None

    def before_step(self, action, physics: Physics) -> None:
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (5,):
            raise UserError(f"action: expected shape (5,) {ACTION_NAMES}, got {action.shape}")
        steer, torque = self.ticker.finish(self.k, float(action[0]),
                                           np.ascontiguousarray(action[1:]))
        self.last_action = np.concatenate([[steer], torque])
        self.ticker.actuate(steer, torque)

    def after_step(self, physics: Physics) -> None:
        try:
            self.ticker.check()
        except SimulationDiverged as exc:
            self.termination_reason = str(exc)
        self.k += 1
        self._observe()
        if self.termination_reason is None and len(self.traffic):
            row = self.ticker.table[self.k]
            ego = row[self._pose][None, :]  # x, y, yaw
            p = physics.car.params
            poses = self.traffic.poses(row[self.ticker.layout.index("t_s")])
            for vehicle, pose in zip(self.traffic.vehicles, poses):
                if boxes_overlap(ego, (p.body_half_length_m, p.body_half_width_m), pose,
                                 (vehicle.length_m / 2, vehicle.width_m / 2))[0]:
                    self.termination_reason = f"t={row[0]:.3f} s: collision with traffic"
                    break

    def _observe(self) -> None:
        """Steps 1-3 of the tick for row k: truth, readings, estimates."""
        self.readings = self.ticker.observe(self.k)
        self.estimates = self.ticker.estimate(self.k)

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        obs = collections.OrderedDict(
            (name, np.array(v)) for name, v in zip(SENSOR_COLUMNS, self.readings))
        if self.estimator is not None:
            obs.update((f"estimate/{n}", np.array(v))
                       for n, v in zip(self.estimator.outputs, self.estimates))
        if self.observe_truth:
            obs.update(self.truth())
        return obs

    def truth(self) -> collections.OrderedDict:
        """The ground truth of the current tick under its ``truth/...`` keys (new arrays)."""
        row = self.ticker.table[self.k]
        out = collections.OrderedDict(
            (key, np.array(v)) for key, v in zip(_BODY_KEYS, row[:_N_BODY]))
        wheel = row[_N_BODY:_N_BODY + 4 * len(WHEEL_QUANTITIES)].reshape(-1, 4)
        out.update((key, wheel[i].copy()) for i, key in enumerate(_WHEEL_KEYS))
        return out

    def get_reward(self, physics: Physics) -> float:
        terms = self.reward.terms(self.snapshot())
        self.reward_terms = terms
        self.reward_log.append(terms)
        return self.reward.total(terms)

    def snapshot(self) -> Snapshot:
        """The current tick's truth and the car's offset and heading error from the path."""
        row = self.ticker.table[self.k]
        x, y, yaw = row[self._pose]
        lateral = heading_error = np.nan
        if np.isfinite([x, y, yaw]).all():
            self._s_hint, lateral = self.path.project(x, y, self._s_hint)
            heading_error = (yaw - float(self.path.at(self._s_hint)[2]) + np.pi) % (2 * np.pi)
            heading_error -= np.pi
        return Snapshot(row[:len(TRUTH_COLUMNS)], lateral, float(heading_error),
                        self.plan.entry_speed_mps)

    def get_termination(self, physics: Physics):
        return 0.0 if self.termination_reason is not None else None

    def episode(self) -> Episode:
        """The log of the episode so far, as ``mjslip run`` writes it (one row per tick)."""
        return Episode(self.ticker.layout.columns, self.ticker.table[:self.k + 1].copy(), 0.0)


def truth_spec() -> collections.OrderedDict:
    """The ``truth/...`` keys' specs: body quantities (), per-wheel quantities (4,)."""
    spec = collections.OrderedDict((key, specs.Array((), np.float64, key)) for key in _BODY_KEYS)
    spec.update((key, specs.Array((4,), np.float64, key)) for key in _WHEEL_KEYS)
    return spec


def build_environment(plan: RunPlan, reward=RewardConfig(),
                      observe_truth: bool = False) -> control.Environment:
    """The environment of a run plan (see ``mjslip.env.build``)."""
    physics = Physics.from_world(plan.world)
    task = VehicleTask(plan, get_task(reward), observe_truth)
    return control.Environment(physics, task, time_limit=plan.duration_s,
                               control_timestep=plan.control_dt_s)


def controller_policy(env: control.Environment, controller: str | None = None,
                      seed: int | None = None):
    """See ``mjslip.env.controller_policy``."""
    task: VehicleTask = env.task
    name = controller or task.plan.controller
    entry = controllers.REGISTRY.get(name)
    state = {}

    def policy(time_step) -> np.ndarray:
        if time_step.first() or "controller" not in state:
            state["controller"] = entry(task.plan, task.seed if seed is None else seed)
            state["controller"].reset()
        obs = time_step.observation
        readings = {name: float(obs[name]) for name in SENSOR_COLUMNS}
        if entry.oracle:
            row = task.ticker.table[task.k]
            readings.update(zip(TRUTH_COLUMNS, row[:len(TRUTH_COLUMNS)].tolist()))
        estimates = ({n: float(v) for n, v in zip(task.estimator.outputs, task.estimates)}
                     if task.estimator is not None else {})
        command = state["controller"].act(task.k * task.control_dt_s, readings, estimates)
        # The action is steer and four torques: a brake command or a steer assist has no place.
        if (len(command) > 2 and command[2] is not None) or (len(command) > 3 and command[3]):
            raise UserError(f"controller {name}: returned a brake command or a steer assist, "
                            "which the environment's action (steer, four torques) cannot "
                            "carry; run it with `mjslip run`")
        return np.concatenate([[float(command[0])], np.asarray(command[1], dtype=np.float64)])

    return policy
