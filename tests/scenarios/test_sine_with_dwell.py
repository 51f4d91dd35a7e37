"""sine-with-dwell: FMVSS 126 / ECE R13H, throttle released, amplitude in multiples of A.

Grid: 80 km/h on mu 1 at 5 A (the scenario's default) and at 1.5 A (the
standard's first amplitude), and 60 km/h on mu 1 at 5 A. Checked: A (the
road-wheel angle giving 0.3 g in the 13.5 deg/s slowly increasing steer)
against the linear estimates; the steering programme against the
standard's definition (0.7 Hz, 500 ms dwell at the second peak, COS);
the FMVSS metrics recomputed from the log as documented; throttle
released. The car has no ESC: at 80 km/h and 5 A it spins (yaw-rate ratio
~0.7, |beta| ~0.3 rad) and fails honestly; at 1.5 A it passes.
"""

from __future__ import annotations

import numpy as np
import pytest

from mjslip import run as run_mod

NAME = "sine-with-dwell"
G = 9.81

POINTS = {"80kmh-5A": (80.0, 1.0, ()), "80kmh-1.5A": (80.0, 1.0, ("steer.amplitude_a=1.5",)),
          "60kmh-5A": (60.0, 1.0, ())}


@pytest.fixture(scope="module", params=list(POINTS), ids=list(POINTS))
def grid_run(request, tools):
    speed, mu, sets = POINTS[request.param]
    return tools.run(NAME, speed_kmh=speed, mu=mu, sets=sets)


@pytest.fixture(scope="module")
def default_run(tools):
    return tools.run(NAME, *POINTS["80kmh-5A"][:2])


@pytest.fixture(scope="module")
def small_run(tools):
    speed, mu, sets = POINTS["80kmh-1.5A"]
    return tools.run(NAME, speed_kmh=speed, mu=mu, sets=sets)


def fmvss_angle(tau_s: np.ndarray, amplitude: float, f_hz: float, dwell_s: float) -> np.ndarray:
    """The FMVSS 126 sine with dwell, written from the standard (tau from BOS)."""
    w = 2 * np.pi * f_hz
    out = np.where(tau_s < 0.75 / f_hz, amplitude * np.sin(w * tau_s), 0.0)
    out = np.where((tau_s >= 0.75 / f_hz) & (tau_s < 0.75 / f_hz + dwell_s), -amplitude, out)
    tail = (tau_s >= 0.75 / f_hz + dwell_s) & (tau_s < 1.0 / f_hz + dwell_s)
    out = np.where(tail, amplitude * np.sin(w * (tau_s - dwell_s)), out)
    return np.where(tau_s < 0, 0.0, out)


def single_track_ramp_a(params, speed_mps: float, rate_radps: float) -> float:
    """A from a linear single-track (bicycle) model driven by the same slow ramp.

    States vy and r; axle cornering stiffnesses from the car; ay = vy' + v r.
    A is the steer at which ay (0.25 s mean, as the metric) reaches 0.3 g.
    """
    s = params.summary()
    m, iz = s["mass_kg"], s["yaw_inertia_kgm2"]
    a, b = s["cg_to_front_axle_m"], s["cg_to_rear_axle_m"]
    cf = s["cornering_stiffness_front_axle_n_per_rad"]
    cr = s["cornering_stiffness_rear_axle_n_per_rad"]
    v = speed_mps
    a_mat = np.array([[-(cf + cr) / (m * v), -(a * cf - b * cr) / (m * v) - v],
                      [-(a * cf - b * cr) / (iz * v), -(a * a * cf + b * b * cr) / (iz * v)]])
    b_vec = np.array([cf / m, a * cf / iz])
    dt, x = 1e-3, np.zeros(2)
    delta = rate_radps * np.arange(0.0, 6.0, dt)
    ay = np.empty_like(delta)
    for k, d in enumerate(delta):
        xdot = a_mat @ x + b_vec * d
        ay[k] = xdot[0] + v * x[1]
        x = x + dt * xdot
    n = int(0.25 / dt)
    ay = np.convolve(ay, np.ones(n) / n, mode="same")
    return float(delta[np.argmax(ay >= 0.3 * G)])


# --- A ---------------------------------------------------------------------------------------

def test_a_against_linear_estimates(default_run):
    """A >= the steady-state L 0.3 g / v^2 (ramp lag and understeer add), within ~45 %;
    and within 10 % of a linear single-track model driven by the same ramp."""
    sc, p = default_run.scenario, default_run.params
    a_rad = run_mod.sine_dwell_a_rad(sc)
    steady = p.wheelbase_m * 0.3 * G / sc.speed_mps ** 2
    assert 1.0 <= a_rad / steady <= 1.45, (a_rad, steady)
    rate = np.radians(13.5) / p.steering_ratio
    bicycle = single_track_ramp_a(p, sc.speed_mps, rate)
    assert a_rad == pytest.approx(bicycle, rel=0.10), (a_rad, bicycle)


def test_a_falls_with_speed(tools):
    """The angle for 0.3 g falls with speed (roughly as 1/v^2 plus the lag term)."""
    a60 = run_mod.sine_dwell_a_rad(tools.run(NAME, speed_kmh=60.0, mu=1.0).scenario)
    a80 = run_mod.sine_dwell_a_rad(tools.run(NAME, speed_kmh=80.0, mu=1.0).scenario)
    assert a80 < a60 < a80 * (80 / 60) ** 2


def test_steady_state_at_a_exceeds_0_3g(tools, default_run):
    """Holding the steer at A gives at least 0.3 g at steady state (the ramp measures A with
    lag), but not much more."""
    sc = default_run.scenario
    a_rad = run_mod.sine_dwell_a_rad(sc)
    hold = tools.run("straight", speed_kmh=sc.speed_kmh, mu=sc.road.mu,
                     sets=("steer.kind=step", f"steer.amplitude_rad={a_rad!r}",
                           "steer.start_s=0.5", "duration_s=6.0", "sim.noise=none"))
    log = hold.log
    late = log["t_s"] > 4.0
    ay_g = log["ay_mps2"][late].mean() / G
    assert 0.3 <= ay_g <= 0.42, ay_g


# --- steering programme ---------------------------------------------------------------------

def test_steering_follows_fmvss_126(grid_run):
    sc, log = grid_run.scenario, grid_run.log
    st = sc.steer
    assert st.frequency_hz == 0.7 and st.dwell_s == 0.5
    a_rad = run_mod.sine_dwell_a_rad(sc)
    amplitude = st.amplitude_a * a_rad
    t, cmd = log["t_s"], log["steer_cmd_rad"]
    expected = fmvss_angle(t - st.start_s, amplitude, 0.7, 0.5)
    assert np.max(np.abs(cmd - expected)) < 1e-9 * max(1.0, amplitude)
    assert grid_run.metrics["steer_amplitude_rad"] == pytest.approx(amplitude, rel=1e-12)
    assert cmd.max() == pytest.approx(amplitude, rel=1e-3)
    # Timing read back from the log: first zero crossing, dwell, completion of steer.
    dt = t[1] - t[0]
    bos = st.start_s
    after = (t > bos + 0.1) & (t < bos + 1.0)
    crossing = t[after][np.flatnonzero(np.diff(np.sign(cmd[after])) != 0)[0] + 1]
    assert crossing - bos == pytest.approx(1 / (2 * 0.7), abs=dt)
    dwell = t[np.abs(cmd + amplitude) < 1e-12]
    assert dwell[0] - bos == pytest.approx(0.75 / 0.7, abs=dt)
    assert dwell[-1] - dwell[0] == pytest.approx(0.5, abs=1.5 * dt)
    cos = bos + 1 / 0.7 + 0.5
    assert np.all(cmd[t >= cos] == 0.0) and np.all(cmd[t < bos] == 0.0)
    assert np.abs(cmd[(t > cos - 0.15) & (t < cos)]).max() > 0  # steering until COS


def test_road_wheels_track_the_command(grid_run):
    """The steering actuator follows the programme (lag well under its amplitude)."""
    log = grid_run.log
    amplitude = grid_run.metrics["steer_amplitude_rad"]
    assert np.max(np.abs(log["steer_rad"] - log["steer_cmd_rad"])) < 0.15 * amplitude
    assert np.abs(log["steer_rad"]).max() > 0.9 * amplitude


def test_throttle_released(grid_run):
    """No drive or brake torque once x passes coast_from_x_m (before the beginning of steer)."""
    log, sc = grid_run.log, grid_run.scenario
    bos = sc.steer.start_s
    assert np.interp(bos, log["t_s"], log["x_m"]) > sc.reference.coast_from_x_m
    after = log["t_s"] >= bos
    for w in ("fl", "fr", "rl", "rr"):
        assert np.all(log[f"torque_cmd_{w}_nm"][after] == 0.0)
        assert np.abs(log[f"torque_{w}_nm"][after]).max() < 1.0
    # Coasting: the speed never rises after the throttle is released.
    v = log["vx_mps"][after]
    assert v.max() <= v[0] + 0.05


# --- FMVSS metrics ---------------------------------------------------------------------------

def test_metrics_recomputed_from_log(grid_run):
    """Yaw-rate ratios at COS + 1.00 s and + 1.75 s over the peak of the dwell lobe, and the
    lateral displacement 1.07 s after BOS, recomputed as documented."""
    sc, log, m = grid_run.scenario, grid_run.log, grid_run.metrics
    t, r = log["t_s"], log["yaw_rate_radps"]
    bos = sc.steer.start_s
    cos = bos + 1 / sc.steer.frequency_hz + sc.steer.dwell_s
    window = (t >= bos) & (t <= cos)
    peak = r[window].min()  # positive amplitude: the dwell lobe is a right turn, r < 0
    assert m["yaw_rate_peak_radps"] == pytest.approx(peak, rel=1e-9)
    assert m["yaw_rate_ratio_1_00s"] == pytest.approx(np.interp(cos + 1.0, t, r) / peak, rel=1e-9)
    assert m["yaw_rate_ratio_1_75s"] == pytest.approx(np.interp(cos + 1.75, t, r) / peak,
                                                      rel=1e-9, abs=1e-12)
    x0, y0, psi0 = (np.interp(bos, t, log[k]) for k in ("x_m", "y_m", "yaw_rad"))
    x1, y1 = np.interp(bos + 1.07, t, log["x_m"]), np.interp(bos + 1.07, t, log["y_m"])
    lateral = -np.sin(psi0) * (x1 - x0) + np.cos(psi0) * (y1 - y0)
    assert m["lateral_displacement_1_07s_m"] == pytest.approx(lateral, abs=2e-3)
    needs_displacement = sc.steer.amplitude_a >= 5.0
    passed = (m["yaw_rate_ratio_1_00s"] <= 0.35 and m["yaw_rate_ratio_1_75s"] <= 0.20
              and (abs(m["lateral_displacement_1_07s_m"]) >= 1.83 or not needs_displacement))
    assert m["passed"] == float(passed)


def test_yaw_rate_lobes(grid_run):
    """First lobe (positive steer) turns left, r > 0; the dwell lobe's peak is negative and
    comes after the steer changes sign."""
    sc, log, m = grid_run.scenario, grid_run.log, grid_run.metrics
    t, r = log["t_s"], log["yaw_rate_radps"]
    bos, f = sc.steer.start_s, sc.steer.frequency_hz
    first = (t >= bos) & (t <= bos + 0.5 / f)
    assert r[first].max() > 0.05
    assert m["yaw_rate_peak_radps"] < -0.05
    cos = bos + 1 / f + sc.steer.dwell_s
    window = (t >= bos) & (t <= cos)
    t_peak = t[window][np.argmin(r[window])]
    assert t_peak > bos + 0.5 / f


def test_lateral_displacement_sign_and_magnitude(default_run, small_run):
    """Displaced to the left (the first lobe); FMVSS asks >= 1.83 m at 5 A; a 1.5 A run
    moves less."""
    big = default_run.metrics["lateral_displacement_1_07s_m"]
    small = small_run.metrics["lateral_displacement_1_07s_m"]
    assert big >= 1.83
    assert 0.3 < small < big


def test_small_amplitude_is_stable(small_run):
    """At 1.5 A the car stays in the linear range and the yaw rate dies out: it passes."""
    m = small_run.metrics
    assert m["passed"] == 1.0
    assert abs(m["yaw_rate_ratio_1_00s"]) < 0.1 and abs(m["yaw_rate_ratio_1_75s"]) < 0.1
    assert m["peak_abs_beta_rad"] < 0.1
    assert m["peak_ay_mps2"] < 0.75 * 9.81


def test_log_is_finite_and_friction_limited(grid_run, tools):
    tools.assert_log_finite(grid_run.episode)
    assert tools.friction_utilisation(grid_run).max() <= 1.05
