"""The Gymnasium environments: the checker, sensors-only observations, seeding, the steering
rate, the tasks' rewards, episode ends, and the errors for unknown names."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import mjslip.env.gym  # noqa: E402, F401  (registers mjslip/SCENARIO-v0)
from gymnasium.utils.env_checker import check_env  # noqa: E402
from mjslip.constants import GRAVITY_MPS2  # noqa: E402
from mjslip.env import tasks  # noqa: E402
from mjslip.errors import UserError  # noqa: E402
from mjslip.protocols.scenario import registered  # noqa: E402
from mjslip.vehicle.sensors import SENSOR_COLUMNS  # noqa: E402

# What the checker says of every mjslip environment, by design: sensor readings have no
# declared range, and actions are in physical units (rad/s, N m), not normalised.
EXPECTED_WARNINGS = ("observation space minimum value is -infinity",
                     "observation space maximum value is infinity",
                     "recommend using a symmetric and normalized space")


def make(scenario="straight", **kwargs):
    return gymnasium.make(f"mjslip/{scenario}-v0", **kwargs)


def rollout(env, policy, seed=None):
    obs, info = env.reset(seed=seed)
    steps = [(obs, 0.0, info)]
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        steps.append((obs, reward, info))
        if terminated or truncated:
            return steps, terminated, truncated


def test_every_scenario_is_registered():
    ids = {k for k in gymnasium.registry if k.startswith("mjslip/")}
    assert ids == {f"mjslip/{name}-v0" for name in registered()}
    spec = gymnasium.spec("mjslip/slalom-18m-v0")
    assert spec.kwargs == {"scenario": "slalom-18m"}


@pytest.mark.parametrize("scenario", sorted(registered()))
def test_every_scenario_resets_and_steps_within_its_spaces(scenario):
    """Sensors only, finite, in their spaces, the same by seed; a zero steering rate holds
    the start steer (a curve's steady-state angle on a scenario that starts cornering)."""
    env = make(scenario, duration_s=0.05)
    first, info = env.reset(seed=5)
    obs, reward, terminated, truncated, info = env.step(np.zeros(5))
    again, _ = env.reset(seed=5)
    for o in (first, obs):
        assert set(o) == set(SENSOR_COLUMNS) and o in env.observation_space
        assert all(np.isfinite(v) for v in o.values())
    assert all(first[k] == again[k] for k in first)
    assert 0.0 <= reward <= 1.0 and not terminated and not truncated
    start_steer = env.unwrapped.dm_env.task.plan.start_cornering[2]
    assert info["steer_target_rad"] == start_steer


@pytest.mark.parametrize("scenario,kwargs", [
    ("straight", {}),
    ("slalom-18m", {"estimator": "kinematic", "observe_truth": True, "task": "hold-slip"}),
])
def test_the_environment_checker_passes(scenario, kwargs):
    env = make(scenario, duration_s=0.2, **kwargs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    unexpected = {str(w.message) for w in caught
                  if not any(e in str(w.message) for e in EXPECTED_WARNINGS)}
    assert not unexpected


def test_the_default_observation_is_the_sensors_and_the_truth_is_in_info():
    env = make(duration_s=0.1)
    assert set(env.observation_space) == set(SENSOR_COLUMNS)
    assert all(space.shape == () and space.dtype == np.float64
               for space in env.observation_space.values())
    steps, _, _ = rollout(env, lambda obs: np.zeros(5))
    log = env.unwrapped.dm_env.task.episode().as_dict()  # mjslip run's log of the episode
    for k, (obs, _, info) in enumerate(steps):
        assert set(obs) == set(SENSOR_COLUMNS)
        assert not any(key.startswith("truth/") for key in obs)
        for name in SENSOR_COLUMNS:
            assert float(obs[name]) == log[name][k]
        assert float(info["truth/beta_rad"]) == log["beta_rad"][k]
        np.testing.assert_array_equal(info["truth/slip_ratio"],
                                      [log[f"slip_ratio_{w}"][k] for w in ("fl", "fr", "rl", "rr")])


def test_observe_truth_puts_the_truth_in_the_observation():
    env = make(duration_s=0.1, observe_truth=True)
    obs, info = env.reset(seed=0)
    truth = {key for key in info if key.startswith("truth/")}
    assert truth and set(obs) == set(SENSOR_COLUMNS) | truth
    obs, *_, info = env.step(np.zeros(5))
    for key in truth:
        np.testing.assert_array_equal(obs[key], info[key])
        assert obs[key] in env.observation_space[key]


def test_seeds_give_the_sensor_noise_and_nothing_else():
    """Same seed, same observations; another seed, other sensor readings of the same motion."""
    def readings(env, seed=None):
        steps, _, _ = rollout(env, lambda obs: np.zeros(5), seed)
        return (np.array([[float(obs[c]) for c in SENSOR_COLUMNS] for obs, _, _ in steps]),
                np.array([float(info["truth/vx_mps"]) for _, _, info in steps]))

    a, truth_a = readings(make(duration_s=0.2, seed=3))
    b, truth_b = readings(make(duration_s=0.2, seed=3))
    np.testing.assert_array_equal(a, b)
    c, truth_c = readings(make(duration_s=0.2, seed=3), seed=4)
    assert np.all(np.any(a != c, axis=0))  # every channel's noise
    np.testing.assert_array_equal(truth_a, truth_c)  # open-loop: the noise changes no motion
    # reset(seed=s) is make's seed=s: the noise of `mjslip run --seed s`.
    d, _ = readings(make(duration_s=0.2, seed=0), seed=3)
    np.testing.assert_array_equal(a, d)


def test_coasting_on_the_straight_loses_speed_to_drag_and_rolling_resistance():
    """Zero steering rate and zero torque: the car keeps its line and slows at about
    (0.5 rho CdA v^2 + c_rr m g) / m, the resistances the car's parameters name."""
    env = make(duration_s=2.0, sim__noise="none")
    steps, terminated, truncated = rollout(env, lambda obs: np.zeros(5))
    assert truncated and not terminated and len(steps) == 201
    v = np.array([float(info["truth/vx_mps"]) for _, _, info in steps])
    assert np.all(np.diff(v[1:]) < 0.0)
    p = env.unwrapped.dm_env.physics.car.params
    resist = (0.5 * p.air_density_kgpm3 * p.drag_area_m2 * np.mean(v ** 2) / p.mass_kg
              + p.tyre.rolling_resistance * GRAVITY_MPS2)
    decel = (v[0] - v[-1]) / 2.0
    assert resist < decel < 1.15 * resist
    for _, _, info in steps:
        assert info["steer_target_rad"] == 0.0
        assert abs(float(info["truth/steer_rad"])) < 1e-9
        assert abs(float(info["truth/y_m"])) < 1e-6


def test_the_steering_rate_integrates_into_the_angle_target():
    env = make(duration_s=1.0, sim__noise="none")
    u = env.unwrapped
    dt, limit = u.control_dt_s, u.steer_max_rad
    rate = 0.5
    env.reset()
    for n in range(1, 21):
        *_, info = env.step(np.array([rate, 0, 0, 0, 0]))
        assert info["steer_target_rad"] == pytest.approx(rate * n * dt, rel=1e-12)
    for _ in range(10):  # the road wheels follow the target at the actuator's rate
        *_, info = env.step(np.zeros(5))
    assert float(info["truth/steer_rad"]) == pytest.approx(rate * 20 * dt, abs=0.01)
    # Beyond the rate limit the rate is clipped; beyond the angle limit the target is.
    env.reset()
    rate_max = float(u.action_space.high[0])
    *_, info = env.step(np.array([10 * rate_max, 0, 0, 0, 0]))
    assert info["steer_target_rad"] == pytest.approx(rate_max * dt)
    for _ in range(int(limit / (rate_max * dt)) + 5):
        *_, info = env.step(np.array([-rate_max, 0, 0, 0, 0]))
    assert info["steer_target_rad"] == -limit


@pytest.mark.parametrize("task", sorted(tasks.TASKS))
def test_rewards_lie_in_the_unit_interval_on_random_actions(task):
    env = make("slalom-18m", duration_s=0.5, task=task)
    env.action_space.seed(1)
    steps, _, _ = rollout(env, lambda obs: env.action_space.sample(), seed=1)
    rewards = np.array([r for _, r, _ in steps[1:]])
    assert np.all((0.0 <= rewards) & (rewards <= 1.0))
    for _, reward, info in steps[1:]:
        terms = info["reward_terms"]
        assert all(0.0 <= t <= 1.0 for t in terms.values())
        assert reward == pytest.approx(np.prod(list(terms.values())))


def test_the_task_rewards_follow_their_formulas():
    """At the start on the path at the entry speed: follow is met, stop has not begun, and
    hold-slip scores a free-rolling wheel as the gaussian of its formula."""
    zero = np.zeros(5)
    env = make(duration_s=0.1, sim__noise="none", task="follow")
    env.reset()
    assert env.step(zero)[1] == pytest.approx(1.0)
    env = make(duration_s=0.1, sim__noise="none", task="stop")
    env.reset()
    assert env.step(zero)[1] == pytest.approx(0.0, abs=0.01)
    env = make(duration_s=0.1, sim__noise="none", task="hold-slip")
    env.reset()
    _, reward, *_, info = env.step(zero)
    # tolerance's gaussian: exp(-d^2 ln(1/0.1)), d the distance beyond the bound in margins.
    d = np.maximum(np.abs(info["truth/slip_ratio"] - 0.1) - 0.02, 0.0) / 0.1
    assert reward == pytest.approx(np.mean(np.exp(np.log(0.1) * d ** 2)))
    assert reward < 0.3


def test_leaving_the_road_terminates_and_the_time_limit_truncates():
    env = make(duration_s=8.0, road__width_m=3.0, road__margin_m=2.0, sim__noise="none")
    steps, terminated, truncated = rollout(env, lambda obs: np.array([1.5, 0, 0, 0, 0]))
    assert terminated and not truncated and len(steps) < 800
    assert "left the road" in steps[-1][2]["termination_reason"]
    with pytest.raises(UserError, match="call reset"):
        env.step(np.zeros(5))
    steps, terminated, truncated = rollout(make(duration_s=0.2), lambda obs: np.zeros(5))
    assert truncated and not terminated and len(steps) == 21


def test_unknown_names_are_refused_in_one_line():
    with pytest.raises(gymnasium.error.NameNotFound, match="no-such"):
        gymnasium.make("mjslip/no-such-v0")
    with pytest.raises(UserError, match=r"task 'folow': no such task \(did you mean "
                                        r"'follow'\?\); known: follow, stop, hold-slip"):
        make(task="folow")
    with pytest.raises(UserError, match="action: expected shape"):
        env = make(duration_s=0.1)
        env.reset()
        env.step(np.zeros(3))
