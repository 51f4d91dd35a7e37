"""``wheel-kf-nn``: the wheel filter with a learned longitudinal tyre. Its tyre against the
car's own tyre law, its bound, its integration step against the equation it solves (its slip estimate on the
scored run: tests/test_baselines.py)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from mjslip import estimators
from mjslip.errors import UserError
from mjslip.estimators import wheel_kf_nn
from mjslip.protocols.scenario import load
from mjslip.runs.plan import make_plan
from mjslip.vehicle import tyres


def _context(vehicle="seed000"):
    plan = make_plan(load("straight-braking", vehicle=vehicle), 0, "driver")
    return estimators.EstimatorContext(plan.params, plan.control_dt_s)


@pytest.fixture(scope="module")
def shipped():
    return estimators.make("wheel-kf-nn", _context())


def test_the_learned_tyre_follows_the_cars_tyre_law_to_its_peak(shipped):
    """The shipped network against the default car's tyre law (pure longitudinal slip) in
    units of mu Fz: within 0.1 up to a slip ratio of 0.05 (past the peak on every surface),
    within 0.25 on the sliding branch out to 0.3, on mu 0.3, 0.6 and 1.0 and 0.8-1.2 of the
    static load."""
    p = shipped.context.params
    model, fz0 = tyres.get(p.tyre_model), float(p.static_load_n[0])
    near = np.array([-0.05, -0.03, -0.02, -0.01, -0.005, 0.005, 0.01, 0.02, 0.03, 0.05])
    far = np.array([-0.3, -0.2, -0.1, 0.1, 0.2, 0.3])
    for mu in (0.3, 0.6, 1.0):
        for share in (0.8, 1.0, 1.2):
            for kappa, tol in ((near, 0.1), (far, 0.25)):
                n = kappa.size
                fx, _ = model.forces(kappa, np.zeros(n), np.full(n, share * fz0),
                                     np.full(n, mu), np.full(n, fz0), p.tyre)
                law = fx / (mu * share * fz0)
                np.testing.assert_allclose(shipped.force_ratio(kappa, share, mu), law,
                                           atol=tol, err_msg=f"mu {mu}, load {share}")


def test_the_learned_tyre_never_exceeds_its_friction_bound(shipped):
    """|Fx| / (mu Fz) at most f (the largest of the training rows) on any input, however far
    outside the trained range, by construction."""
    rng = np.random.default_rng(0)
    kappa = rng.uniform(-50.0, 50.0, 20000)
    load_share = rng.uniform(-5.0, 10.0, kappa.size)
    mu = rng.uniform(-1.0, 3.0, kappa.size)
    ratio = shipped.force_ratio(kappa, load_share, mu)
    assert np.all(np.isfinite(ratio))
    assert np.abs(ratio).max() <= shipped.friction + 1e-12
    assert 1.0 <= shipped.friction < 1.6


@pytest.mark.parametrize("v_mps, torque_nm", [(0.6, -900.0), (3.0, 400.0), (5.5, 0.0),
                                               (30.0, -1400.0), (30.0, 1500.0)])
def test_the_wheel_step_solves_backward_euler(shipped, v_mps, torque_nm):
    """omega' = omega + k (T - b) - k R Fx(kappa(omega')) to 1e-8 rad/s, with omega' >= 0,
    from wheels far from their equilibrium (the stiff case: hundreds per second at low
    speed against 100 ticks a second)."""
    a1, a2, lo, hi = shipped._net
    p, dt = shipped.context.params, shipped.context.control_dt_s
    radius, k = p.wheel_radius_m, dt / p.spin_inertia_kgm2
    unit = shipped.friction * 0.3 * p.static_load_n[0] * radius
    for omega in (0.0, 0.5 * v_mps / radius, v_mps / radius, 1.5 * v_mps / radius):
        push = k * torque_nm
        new, _ = wheel_kf_nn._implicit(omega, push, k, unit, radius, v_mps, max(v_mps, 0.5),
                                       1.0, 0.3, a1, a2, lo, hi)
        ratio = wheel_kf_nn._tyre(a1, a2, lo, hi, (new * radius - v_mps) / max(v_mps, 0.5),
                                   1.0, 0.3)[0]
        residual = new - omega - push + k * unit * ratio
        assert new >= 0.0
        assert abs(residual) < 1e-8 or (new == 0.0 and residual > 0.0)


def test_the_wheel_step_converges_on_every_state_a_stop_visits(shipped):
    """The same equation on 5000 random states (0.5-35 m/s, -2000 to 2000 N m, mu 0.2-1.0,
    0.6-1.4 of the static load, the wheel anywhere from locked to 1.5 x free rolling), each
    to 1e-8 rad/s: the solve ends on a root, never on the iteration count (a Newton step
    that lands on the root must not be taken for a bracket end and bisected away)."""
    a1, a2, lo, hi = shipped._net
    p, dt = shipped.context.params, shipped.context.control_dt_s
    radius, k = p.wheel_radius_m, dt / p.spin_inertia_kgm2
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(5000):
        v, torque = rng.uniform(0.5, 35.0), rng.uniform(-2000.0, 2000.0)
        mu, share = rng.uniform(0.2, 1.0), rng.uniform(0.6, 1.4)
        omega = rng.uniform(0.0, 1.5) * v / radius
        unit = shipped.friction * mu * share * p.static_load_n[0] * radius
        push, ground = k * torque, max(v, 0.5)
        new, _ = wheel_kf_nn._implicit(omega, push, k, unit, radius, v, ground, share, mu,
                                       a1, a2, lo, hi)
        ratio = wheel_kf_nn._tyre(a1, a2, lo, hi, (new * radius - v) / ground, share, mu)[0]
        residual = new - omega - push + k * unit * ratio
        if not (new == 0.0 and residual > 0.0):
            worst = max(worst, abs(residual))
    assert worst < 1e-8


def test_each_shipped_car_gets_its_own_model_and_another_car_the_plain_filter(tmp_path):
    """A shipped name loads the model of the run's car (both presets have one, with their
    own tyre error: the bmw320i's tyre fits a static curve worse); a model directory of one
    car is refused on another in one clear line; on a car no model was trained for (a
    heavier default car) ``default`` runs ``wheel-kf``."""
    own = {v: estimators.make("wheel-kf-nn", _context(v)) for v in ("seed000", "bmw320i")}
    assert own["seed000"].tyre_sigma_nm < own["bmw320i"].tyre_sigma_nm
    estimators.save(own["seed000"], tmp_path / "m")
    with pytest.raises(UserError, match="trained for another car"):
        estimators.make(str(tmp_path / "m"), _context("bmw320i"))
    context = _context()
    heavier = estimators.EstimatorContext(
        dataclasses.replace(context.params, mass_kg=context.params.mass_kg + 100.0),
        context.control_dt_s)
    assert [part.name for part in estimators.make("default", heavier)._parts] == ["ekf",
                                                                                 "wheel-kf"]


@pytest.mark.parametrize("edit, message", [
    (lambda state: state.update(tyre_sigma_nm=-1.0), "tyre_sigma_nm -1.0 is not in"),
    (lambda state: state.pop("tyre_sigma_nm"), "tyre_sigma_nm"),
])
def test_a_model_with_a_bad_tyre_error_is_refused(tmp_path, edit, message):
    estimators.save(estimators.make("wheel-kf-nn", _context()), tmp_path / "m")
    path = tmp_path / "m" / "model.json"
    meta = json.loads(path.read_text())
    edit(meta["state"])
    path.write_text(json.dumps(meta))
    with pytest.raises(UserError, match=message):
        estimators.make(str(tmp_path / "m"), _context())


@pytest.mark.parametrize("vehicle", ["seed000", "bmw320i"])
def test_on_split_friction_the_low_side_wheels_find_their_road(vehicle):
    """``split-mu-braking`` (mu 1.0 left, 0.3 right) under abs-rules: the friction sensor
    reads one load-weighted value (0.65) for the car; the right wheels, which abs-rules holds
    at their peak, end the braking (the last tick above 5 m/s) with their friction state
    nearer their road's 0.3 than the sensor. (A wheel held below its peak says nothing of its
    friction: the high side's states stay near the sensor's.)"""
    from mjslip.runs import run

    plan = make_plan(load("split-mu-braking", vehicle=vehicle), 0, "abs-rules")
    log = run.simulate(plan).as_dict()
    est = estimators.make("wheel-kf-nn", estimators.EstimatorContext(plan.params,
                                                                     plan.control_dt_s))
    rows = estimators.inputs_of(log, est.inputs)
    last = int(np.flatnonzero(log["vx_mps"] > 5.0)[-1])
    est.reset()
    for x in rows[:last + 1]:
        est.step(x)
    sensed = log["sensor_mu"][last]
    for i, w in ((1, "fr"), (3, "rr")):
        road = log[f"mu_{w}"][last]
        assert road == 0.3
        assert abs(est._x[i, 2] - road) < 0.6 * abs(sensed - road), (w, est._x[i, 2], sensed)
