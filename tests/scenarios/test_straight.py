"""straight: a speed-holding driver with open-loop steering on a wide pad.

Default point (80 km/h, mu 1, a 0.02 rad 0.5 Hz sine from 1 s), plus the
other programmes through ``--set`` (step, ramp, none) at the same point.
Checked: the sine reaches the configured amplitude at the configured
frequency; the car's response has the ISO 8855 signs; the basic metrics
equal their recomputation from the log.
"""

from __future__ import annotations

import numpy as np
import pytest

NAME = "straight"


@pytest.fixture(scope="module")
def default_run(tools):
    return tools.run(NAME)


def test_log_is_finite(default_run, tools):
    tools.assert_log_finite(default_run.episode)


def test_sine_reaches_the_configured_amplitude(default_run):
    sc, log = default_run.scenario, default_run.log
    st = sc.steer
    assert st.kind == "sine" and st.amplitude_rad == 0.02 and st.frequency_hz == 0.5
    t, cmd = log["t_s"], log["steer_cmd_rad"]
    expected = np.where(t >= st.start_s, st.amplitude_rad
                        * np.sin(2 * np.pi * st.frequency_hz * (t - st.start_s)), 0.0)
    assert np.abs(cmd - expected).max() < 1e-12
    assert cmd.max() == pytest.approx(st.amplitude_rad, rel=1e-3)
    assert cmd.min() == pytest.approx(-st.amplitude_rad, rel=1e-3)
    # The road wheels reach it too (the rack follows a 0.5 Hz sine).
    assert log["steer_rad"].max() > 0.97 * st.amplitude_rad
    assert log["steer_rad"].min() < -0.97 * st.amplitude_rad


def test_sine_frequency(default_run):
    sc, log = default_run.scenario, default_run.log
    t, cmd = log["t_s"], log["steer_cmd_rad"]
    moving = t > sc.steer.start_s + 0.05
    crossings = t[moving][np.flatnonzero(np.diff(np.sign(cmd[moving])) != 0)]
    assert np.diff(crossings) == pytest.approx(np.full(len(crossings) - 1,
                                                       1 / (2 * sc.steer.frequency_hz)), abs=0.011)


def test_iso_8855_signs(default_run):
    """Positive steer turns left: positive yaw rate and ay in the first half period."""
    sc, log = default_run.scenario, default_run.log
    t = log["t_s"]
    first_half = (t > sc.steer.start_s + 0.3) & (t < sc.steer.start_s + 0.9)
    assert np.all(log["yaw_rate_radps"][first_half] > 0)
    assert np.all(log["ay_mps2"][first_half] > 0)
    assert log["y_m"][t <= sc.steer.start_s + 1.0][-1] > 0


def test_speed_held(default_run):
    v, sc = default_run.log["vx_mps"], default_run.scenario
    assert np.abs(v / sc.speed_mps - 1).max() < 0.01


def test_basic_metrics_recomputed(default_run, tools):
    log, m = default_run.log, default_run.metrics
    assert m["peak_ay_mps2"] == np.abs(log["ay_mps2"]).max()
    assert m["peak_abs_beta_rad"] == np.abs(log["beta_rad"]).max()
    assert m["peak_yaw_rate_radps"] == np.abs(log["yaw_rate_radps"]).max()
    slip = tools.wheel_array(log, "slip_ratio_{w}")
    assert m["max_abs_slip_ratio"] == np.abs(slip).max()
    assert m["mean_speed_mps"] == pytest.approx(log["vx_mps"].mean(), rel=1e-12)
    path = np.hypot(np.diff(log["x_m"]), np.diff(log["y_m"])).sum()
    assert m["distance_m"] == pytest.approx(path, rel=1e-12)
    assert m["distance_m"] == pytest.approx(default_run.scenario.speed_mps
                                            * default_run.scenario.duration_s, rel=0.01)


@pytest.mark.parametrize("kind", ["step", "constant"])
def test_step_and_constant_hold_the_amplitude(tools, kind):
    run = tools.run(NAME, sets=(f"steer.kind={kind}", "duration_s=4.0"))
    sc, log = run.scenario, run.log
    t, cmd = log["t_s"], log["steer_cmd_rad"]
    on = t >= (sc.steer.start_s if kind == "step" else 0.0)
    assert np.all(cmd[on] == sc.steer.amplitude_rad) and np.all(cmd[~on] == 0.0)
    # Steady turning left at the end.
    late = t > t[-1] - 0.5
    assert np.all(log["yaw_rate_radps"][late] > 0)


def test_ramp_is_a_rate(tools):
    run = tools.run(NAME, sets=("steer.kind=ramp", "steer.amplitude_rad=0.01", "duration_s=4.0"))
    sc, log = run.scenario, run.log
    t, cmd = log["t_s"], log["steer_cmd_rad"]
    on = t >= sc.steer.start_s
    assert np.allclose(cmd[on], 0.01 * (t[on] - sc.steer.start_s), atol=1e-12)


def test_no_steer_drives_straight(tools):
    run = tools.run(NAME, sets=("steer.kind=none", "duration_s=4.0"))
    log = run.log
    assert np.all(log["steer_cmd_rad"] == 0.0)
    assert np.abs(log["y_m"]).max() < 0.2
