"""The production-style slip baselines and the slip estimate they feed back, on the scored
straight-braking run (mu 0.3 from 100 km/h)."""

from __future__ import annotations

import numpy as np
import pytest

from mjslip import estimators
from mjslip.constants import WHEELS
from mjslip.protocols.scenario import load
from mjslip.runs import metrics, run
from mjslip.runs.plan import make_plan


@pytest.fixture(scope="module")
def braking():
    out = {}
    for controller in ("driver", "abs-rules", "pid"):
        plan = make_plan(load("straight-braking", mu=0.3), 0, controller)
        log = run.simulate(plan).as_dict()
        out[controller] = (plan, log, metrics.compute(log, plan))
    return out


def test_abs_rules_keeps_the_wheels_out_of_lock_on_mu_0_3(braking):
    """The driver alone locks every wheel for the whole stop; abs-rules hands back at walking
    pace: no wheel locked for more than 0.5 s above 1 m/s, and a shorter stop."""
    driver, rules = braking["driver"][2], braking["abs-rules"][2]
    assert driver["max_wheel_locked_s"] > 5.0
    assert rules["max_wheel_locked_s"] <= 0.5
    assert rules["stopping_distance_m"] < driver["stopping_distance_m"]


def test_the_default_slip_estimate_beats_the_kinematic_formula(braking):
    """On the pid's scored run, the default estimator's slip ratios (the filter on the wheels'
    dynamics) against (omega R - v_w) / v_w from the same wheel-speed, speed and yaw-rate
    sensors: lower RMS error, and |bias| within the goal's 0.003, above 5 m/s."""
    plan, log, _ = braking["pid"]
    p = plan.params
    truth = np.array([log[f"slip_ratio_{w}"] for w in WHEELS])
    estimate = np.array([log[f"slip_ratio_hat_{w}"] for w in WHEELS])
    half = np.array([p.track_m, p.track_m, p.rear_track_m, p.rear_track_m]) / 2
    v_wheel = (log["sensor_vx_mps"][None] + log["imu_yaw_rate_radps"][None]
               * (half * np.array([-1.0, 1.0, -1.0, 1.0]))[:, None])
    omega = np.array([log[f"wheel_speed_{w}_radps"] for w in WHEELS])
    kinematic = (omega * p.wheel_radius_m - v_wheel) / v_wheel
    fast = log["vx_mps"] > 5.0
    filtered, formula = (estimate - truth)[:, fast], (kinematic - truth)[:, fast]
    assert np.sqrt(np.mean(filtered ** 2)) < np.sqrt(np.mean(formula ** 2))
    assert abs(filtered.mean()) <= 0.003


def test_slip_baselines_feed_back_the_default_estimator(braking):
    for controller in ("abs-rules", "pid"):
        plan, log, _ = braking[controller]
        assert plan.estimator == "default"
        assert "slip_ratio_hat_fl" in log


def test_the_learned_tyre_lowers_the_slip_error_of_the_abs_stop(braking):
    """abs-rules' stop on mu 0.3 from 100 km/h (seed 0, default sensors): the running estimate
    (``default``: ``wheel-kf-nn`` on this car) against ``wheel-kf`` on the same readings,
    above 5 m/s: at least 20 % lower RMS error, |bias| within the goal's 0.003."""
    plan, log, _ = braking["abs-rules"]
    assert plan.estimator == "default"
    truth = np.array([log[f"slip_ratio_{w}"] for w in WHEELS])
    estimate = np.array([log[f"slip_ratio_hat_{w}"] for w in WHEELS])
    plain = estimators.make("wheel-kf", estimators.EstimatorContext(plan.params,
                                                                   plan.control_dt_s))
    without = plain.predict(estimators.inputs_of(log, plain.inputs)).T
    fast = log["vx_mps"] > 5.0
    rms = lambda e: float(np.sqrt(np.mean(e[:, fast] ** 2)))  # noqa: E731
    assert rms(estimate - truth) < 0.8 * rms(without - truth)
    assert abs((estimate - truth)[:, fast].mean()) <= 0.003


def test_the_slip_estimate_is_continuous_in_the_wheel_speeds(braking):
    """The same stop's readings with every wheel speed moved by 1e-9 rad/s: no estimate
    above 5 m/s moves by more than 1e-4 (measured 6e-5, linear in the change: the stiff
    wheel near 5 m/s amplifies it; a step solve that ends on its iteration count instead of
    a root jumped by 0.024 here, and would differ between CPUs whose last bits differ)."""
    plan, log, _ = braking["abs-rules"]
    est = estimators.make("wheel-kf-nn", estimators.EstimatorContext(plan.params,
                                                                     plan.control_dt_s))
    x = estimators.inputs_of(log, est.inputs)
    moved = x.copy()
    speeds = [est.inputs.index(f"wheel_speed_{w}_radps") for w in WHEELS]
    moved[:, speeds] += 1e-9
    fast = log["vx_mps"] > 5.0
    change = np.abs(est.predict(moved) - est.predict(x))[fast]
    assert change.max() < 1e-4
