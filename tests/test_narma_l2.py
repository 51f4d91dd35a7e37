"""The general NARMA-L2 controller (``mjslip.controllers.narma_l2``) on synthetic plants it
has never seen: identification, tracking, saturation, g away from zero, the timing
convention on plants with a known delay, files, and bad settings.

The plants are written here (nonlinear difference equations); the reference answers are
hand-derived from them (an integrator's exact inverse, a delay that makes d = 1
unrealisable).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from mjslip.controllers import narma_l2
from mjslip.controllers.narma_l2 import NarmaL2, random_hold_inputs
from mjslip.errors import UserError

U_LIMITS, Y_LIMITS = (-2.0, 2.0), (-3.0, 3.0)


def narendra(y1, y0, u):
    """y(k+1) from y(k), y(k-1), u(k): saturating feedback, input gain that depends on y."""
    return 0.6 * y1 / (1 + y1 * y1) + 0.2 * y0 + 0.5 * (1.0 + 0.3 * np.tanh(y1)) * u


def delayed(y1, u_prev):
    """y(k+1) from y(k) and u(k-1): one sample of input delay, so u(k) first acts on y(k+2)."""
    return 0.7 * np.sin(y1) + 0.4 * u_prev


def record(n, seed=0):
    rng = np.random.default_rng(seed)
    u = random_hold_inputs(n, U_LIMITS, (2, 20), rng)
    y, yd = np.zeros(n), np.zeros(n)
    for k in range(1, n - 1):
        y[k + 1] = narendra(y[k], y[k - 1], u[k])
        yd[k + 1] = delayed(yd[k], u[k - 1])
    return u, y, yd


@functools.lru_cache(maxsize=None)
def identified(d: int = 1) -> NarmaL2:
    u, y, yd = record(2500)
    return NarmaL2(n_y=2, n_u=1, hidden=6, d=d, u_limits=U_LIMITS, y_limits=Y_LIMITS).fit(
        u, y if d == 1 else yd)


def test_random_hold_inputs_hold_levels_within_limits():
    u = random_hold_inputs(1000, (-1.0, 3.0), (5, 10), np.random.default_rng(1))
    assert u.min() >= -1.0 and u.max() <= 3.0
    runs = np.diff(np.flatnonzero(np.diff(u) != 0))
    assert runs.min() >= 5 and runs.max() <= 10


def test_identifies_a_nonlinear_plant_it_has_never_seen():
    ctl = identified(1)
    assert ctl.record["test_r2"] > 0.9999
    # One step ahead on a fresh record.
    u, y, _ = record(400, seed=7)
    errors = [ctl.predict(y[k - 1:k + 1], u[k - 1:k], u[k]) - y[k + 1] for k in range(2, 398)]
    assert np.sqrt(np.mean(np.square(errors))) < 0.01


def test_tracks_a_reference_with_small_error_and_respects_the_limits():
    ctl = identified(1)
    r = np.where((np.arange(600) // 100) % 2 == 0, 0.8, -0.5)
    y, u = [0.0, 0.0], [0.0]
    for k in range(1, 599):
        uk = ctl.control(y[-2:], u[-1:], r[k + 1])
        assert U_LIMITS[0] <= uk <= U_LIMITS[1]
        y.append(narendra(y[-1], y[-2], uk))
        u.append(uk)
    y = np.array(y)
    settled = np.ones(len(y), bool)
    for step in range(0, 600, 100):  # three samples after each reference step
        settled[step:step + 4] = False
    assert np.sqrt(np.mean((y - r[:len(y)])[settled] ** 2)) < 0.01


def test_an_unreachable_reference_saturates_the_input():
    ctl = identified(1)
    assert ctl.control([0.0, 0.0], [0.0], 50.0) == U_LIMITS[1]
    assert ctl.control([0.0, 0.0], [0.0], -50.0) == U_LIMITS[0]


def test_g_stays_away_from_zero_everywhere():
    ctl = identified(1)
    rng = np.random.default_rng(3)
    gains = [ctl.f_g(rng.uniform(*Y_LIMITS, 2), rng.uniform(*U_LIMITS, 1))[1]
             for _ in range(500)]
    scale = (Y_LIMITS[1] - Y_LIMITS[0]) / (U_LIMITS[1] - U_LIMITS[0])
    assert min(gains) >= narma_l2.G_MIN * scale
    # The plant's own gain is 0.5 (1 + 0.3 tanh y): 0.35-0.65 over the data's range.
    assert 0.3 < np.median(gains) < 0.7


def test_timing_on_an_integrator():
    """y(k+1) = y(k) + u(k): predict(y_hist, u_hist, u) = y(k) + u, control = r - y(k)."""
    rng = np.random.default_rng(5)
    u = random_hold_inputs(2500, (-0.2, 0.2), (1, 5), rng)
    y = np.concatenate([[0.0], np.cumsum(u)[:-1]])
    y = y - 0.5 * y.max() - 0.5 * y.min()  # keep it inside the output limits
    lo, hi = y.min() - 0.5, y.max() + 0.5
    ctl = NarmaL2(n_y=1, n_u=1, hidden=4, d=1, u_limits=(-0.2, 0.2), y_limits=(lo, hi)).fit(u, y)
    assert ctl.predict([0.3], [0.05], 0.1) == pytest.approx(0.4, abs=2e-3)
    assert ctl.control([0.3], [0.05], 0.35) == pytest.approx(0.05, abs=2e-3)


def test_a_plant_with_an_input_delay_needs_d_2():
    """u(k) first moves y(k+2): d = 2 identifies and controls it, d = 1 is refused."""
    ctl = identified(2)
    assert ctl.record["test_r2"] > 0.999
    u, _, yd = record(2500)
    with pytest.raises(UserError, match="d=1 is shorter than the plant's delay"):
        NarmaL2(d=1, u_limits=U_LIMITS, y_limits=Y_LIMITS).fit(u, yd)
    r, y, uu = 0.6, [0.0, 0.0], [0.0, 0.0]
    for _ in range(60):
        uk = ctl.control(y[-2:], uu[-1:], r)
        y.append(delayed(y[-1], uu[-1]))
        uu.append(uk)
    assert abs(y[-1] - r) < 0.01


def test_save_load_round_trip_and_bad_files(tmp_path):
    ctl = identified(1)
    path = ctl.save(tmp_path / "narma")
    again = NarmaL2.load(path)
    for h in ([0.1, -0.2], [1.0, 0.5]):
        assert again.control(h, [0.3], 0.4) == ctl.control(h, [0.3], 0.4)
    weights = path / "weights.npz"
    weights.write_bytes(weights.read_bytes()[:-10])
    with pytest.raises(UserError, match="checksum"):
        NarmaL2.load(path)
    from mjslip.resources import data_dir
    with pytest.raises(UserError, match="not a NARMA-L2 model"):
        NarmaL2.load(data_dir("estimators") / "models" / "mlp")


@pytest.mark.parametrize("kwargs,match", [
    ({"n_y": 0}, "n_y=0"), ({"d": 0}, "d=0"), ({"hidden": 2.5}, "hidden=2.5"),
    ({"u_limits": (1.0, -1.0)}, "u_limits"), ({"y_limits": (0.0, np.nan)}, "y_limits")])
def test_bad_settings_are_one_clear_error(kwargs, match):
    with pytest.raises(UserError, match=match):
        NarmaL2(**kwargs)


def test_bad_data_is_one_clear_error():
    u, y, _ = record(500)
    ctl = NarmaL2(u_limits=U_LIMITS, y_limits=Y_LIMITS)
    with pytest.raises(UserError, match="one length"):
        ctl.fit(u, y[:-1])
    y_nan = y.copy()
    y_nan[100] = np.nan
    with pytest.raises(UserError, match="NaN"):
        ctl.fit(u, y_nan)
    with pytest.raises(UserError, match="not identified"):
        ctl.control([0.0, 0.0], [0.0], 0.1)


def test_the_written_out_jacobian_is_the_residuals_derivative():
    """The identification's Jacobian (f and g networks, g through a softplus) against central
    differences of the residual f + g u - y, at random weights and data."""
    model = NarmaL2(n_y=2, n_u=1, n_w=1, hidden=3, w_limits=((0.0, 1.0),))
    model.sign = -1.0
    rng = np.random.default_rng(5)
    n_params = sum(int(np.prod(s)) if s else 1 for _, s in model._shapes())
    p = rng.normal(0.0, 0.7, n_params)
    phi = rng.uniform(-1.0, 1.0, (40, model.n_inputs))
    u, y = rng.uniform(-1.0, 1.0, 40), rng.uniform(-1.0, 1.0, 40)
    r, jac = model._residual_jacobian(p, phi, u, y)
    f, g = model._f_g(p, phi)
    np.testing.assert_allclose(r, f + g * u - y, rtol=0, atol=1e-15)
    h = 1e-6
    numeric = np.empty_like(jac)
    for i in range(n_params):
        step = np.zeros(n_params)
        step[i] = h
        up, down = model._f_g(p + step, phi), model._f_g(p - step, phi)
        numeric[:, i] = ((up[0] + up[1] * u) - (down[0] + down[1] * u)) / (2 * h)
    np.testing.assert_allclose(jac, numeric, rtol=1e-6, atol=1e-8)


def test_the_controller_bench_steps_every_shipped_loop():
    """``mjslip bench``'s controller_step runs the shipped loops of the default car: the
    two slip loops and the stability loop, one time per tick."""
    from mjslip.lab import bench_learning
    out = bench_learning.controller_step()
    assert out["controller_step_loops"] == ["traction", "braking", "yaw-moment"]
    assert out["controller_step_us"] > 0.0
