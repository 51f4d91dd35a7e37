"""sine-with-dwell: FMVSS 126 / ECE R13H, throttle released, amplitude in multiples of A.

Checked: A (the road-wheel angle giving 0.3 g in the 13.5 deg/s slowly
increasing steer) against the linear estimates; the steering programme
against the standard's definition (0.7 Hz, 500 ms dwell at the second
peak, COS); BOS and COS (S7.11.6) measured from steering-wheel traces
with closed-form answers and from the runs' logged command; the FMVSS
metrics on hand-computed synthetic logs; throttle released.

Grid and expected verdicts: the car has no ESC. At 80 km/h and 5 A (the
scenario's default) it spins (yaw-rate ratio ~0.7, |beta| ~0.3 rad) and
fails; at 80 km/h and 1.5 A (the standard's first amplitude), and at
60 km/h and 5 A, it passes.
"""

from __future__ import annotations


import numpy as np
import pytest

from mjslip.constants import GRAVITY_MPS2
from mjslip.runs import fmvss126
from support import Case, grid, single_track_model

NAME = "sine-with-dwell"
G = GRAVITY_MPS2

DEFAULT = Case(80.0, 1.0)
GRID = grid(NAME)
SMALL = next(c for c in GRID if c.label == "80kmh-1.5A")


@pytest.fixture(scope="module")
def small_run(tools):
    return tools.run_case(NAME, SMALL)


def test_expected_verdict(grid_run, tools):
    tools.assert_verdict(grid_run)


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
    a_mat, b_vec = single_track_model(params, speed_mps)
    v = speed_mps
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
    a_rad = default_run.plan.sine_with_dwell.a_rad
    steady = p.wheelbase_m * 0.3 * G / sc.speed_mps ** 2
    assert 1.0 <= a_rad / steady <= 1.45, (a_rad, steady)
    rate = np.radians(13.5) / p.steering_ratio
    bicycle = single_track_ramp_a(p, sc.speed_mps, rate)
    assert a_rad == pytest.approx(bicycle, rel=0.10), (a_rad, bicycle)


def test_a_falls_with_speed(tools):
    """The angle for 0.3 g falls with speed (roughly as 1/v^2 plus the lag term)."""
    a60 = tools.run(NAME, speed_kmh=60.0, mu=1.0).plan.sine_with_dwell.a_rad
    a80 = tools.run(NAME, speed_kmh=80.0, mu=1.0).plan.sine_with_dwell.a_rad
    assert a80 < a60 < a80 * (80 / 60) ** 2


def test_steady_state_at_a_exceeds_0_3g(tools, default_run):
    """Holding the steer at A gives at least 0.3 g at steady state (the ramp measures A with
    lag), but not much more."""
    sc = default_run.scenario
    a_rad = default_run.plan.sine_with_dwell.a_rad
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
    a_rad = grid_run.plan.sine_with_dwell.a_rad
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


# --- FMVSS timing (S7.11.6) ------------------------------------------------------------------

F_HZ, DWELL_S, RATIO = 0.7, 0.5, 16.0


def swa_trace(t0: float, amplitude_deg: float, t_end: float = 8.0):
    """A sine-with-dwell steering-wheel angle from the standard, at 100 Hz, starting at t0;
    with its closed-form BOS (5 deg) and COS (return to zero after the dwell)."""
    t = np.round(np.arange(0.0, t_end, 0.01), 10)
    swa = fmvss_angle(t - t0, amplitude_deg, F_HZ, DWELL_S)
    bos = t0 + np.arcsin(5.0 / abs(amplitude_deg)) / (2 * np.pi * F_HZ)
    return t, swa, bos, t0 + 1 / F_HZ + DWELL_S


@pytest.mark.parametrize("t0", [1.0, 1.2345, 2.0071])
@pytest.mark.parametrize("amplitude_deg", [5.5, 30.0, 110.0, -110.0, 270.0])
def test_timing_recovers_the_closed_form(t0, amplitude_deg):
    t, swa, bos, cos = swa_trace(t0, amplitude_deg)
    got_bos, got_cos = fmvss126.steer_timing(t, swa)
    assert got_bos == pytest.approx(bos, abs=1e-3)
    assert got_cos == pytest.approx(cos, abs=1e-3)


def test_timing_ignores_an_offset_and_noise_below_5_deg():
    """A wheel held off centre with noise (up to 4.5 deg, crossing zero) before the steer
    moves neither BOS nor COS."""
    t, swa, bos, cos = swa_trace(1.2345, 60.0)
    before = t < 1.2345
    noise = np.random.default_rng(7).uniform(-3.0, 3.0, before.sum())
    swa = np.where(before, 0.0, swa)
    swa[before] = 1.5 + noise
    assert np.abs(swa[before]).max() < 5.0 and (swa[before] < 0).any()
    got_bos, got_cos = fmvss126.steer_timing(t, swa)
    assert got_bos == pytest.approx(bos, abs=1e-3)
    assert got_cos == pytest.approx(cos, abs=1e-3)


def synthetic_log(t: np.ndarray, swa_deg: np.ndarray) -> dict[str, np.ndarray]:
    """A log with the trace as its command (SWA / RATIO) and the car at rest, heading 0."""
    zero = np.zeros_like(t)
    return {"t_s": t, "steer_cmd_rad": np.radians(swa_deg) / RATIO, "yaw_rate_radps": zero,
            "x_m": zero, "y_m": zero, "yaw_rad": zero}


def sine_protocol(amplitude_a: float) -> fmvss126.SineWithDwell:
    return fmvss126.SineWithDwell(a_rad=0.05, amplitude_rad=0.05 * amplitude_a,
                                  amplitude_a=amplitude_a, bos_s=1.0,
                                  cos_s=1.0 + 1 / F_HZ + DWELL_S, steering_ratio=RATIO)


@pytest.mark.parametrize("swa", [lambda t: fmvss_angle(t - 1.0, 4.9, F_HZ, DWELL_S),
                                 lambda t: np.zeros_like(t)], ids=["4.9deg", "zero"])
def test_a_trace_below_5_deg_has_no_timing(swa):
    """No BOS, so no COS and no metric: NaN, and the run does not pass."""
    t = np.round(np.arange(0.0, 8.0, 0.01), 10)
    assert all(np.isnan(fmvss126.steer_timing(t, swa(t))))
    m = fmvss126.metrics(synthetic_log(t, swa(t)), sine_protocol(1.5))
    for key in ("bos_s", "cos_s", "yaw_rate_ratio_1_00s", "yaw_rate_ratio_1_75s",
                "lateral_displacement_1_07s_m"):
        assert np.isnan(m[key]), key
    assert m["passed"] == 0.0


def test_a_step_has_bos_but_no_cos():
    """A steer that never changes sign never completes: COS NaN, the run does not pass."""
    t = np.round(np.arange(0.0, 8.0, 0.01), 10)
    swa = np.where(t >= 1.0, 40.0 * np.minimum(t - 1.0, 0.5) / 0.5, 0.0)
    bos, cos = fmvss126.steer_timing(t, swa)
    assert bos == pytest.approx(1.0 + 0.5 * 5 / 40, abs=1e-9) and np.isnan(cos)
    assert fmvss126.metrics(synthetic_log(t, swa), sine_protocol(1.5))["passed"] == 0.0


@pytest.mark.parametrize("across_rad", [0.0, 0.1, -0.2])
def test_displacement_on_a_straight_line_from_the_heading_at_bos(across_rad):
    """A straight line at 20 m/s, at across_rad from the heading at BOS, while the heading
    turns at 0.5 rad/s through +-pi (the logged yaw wraps just after BOS): the displacement
    is 20 x 1.07 x sin(across_rad), from the heading and position interpolated at BOS."""
    t, swa, bos, _ = swa_trace(1.2345, 60.0)
    heading = np.pi - 0.001 + 0.5 * (t - bos)
    log = synthetic_log(t, swa)
    log["yaw_rad"] = np.arctan2(np.sin(heading), np.cos(heading))
    course = np.pi - 0.001 + across_rad
    log["x_m"] = 5.0 + 20.0 * np.cos(course) * (t - bos)
    log["y_m"] = -3.0 + 20.0 * np.sin(course) * (t - bos)
    m = fmvss126.metrics(log, sine_protocol(5.0))
    assert m["bos_s"] == pytest.approx(bos, abs=1e-3)
    # The heading at the measured BOS is pi - 0.001 + 0.5 (BOS error): well under 1e-3 rad.
    expected = 20.0 * 1.07 * np.sin(across_rad + 0.5 * (bos - m["bos_s"]))
    assert m["lateral_displacement_1_07s_m"] == pytest.approx(expected, abs=1e-9)
    assert m["lateral_displacement_1_07s_m"] == pytest.approx(20 * 1.07 * np.sin(across_rad),
                                                               abs=2e-3)


def test_timing_of_the_runs_against_the_programme(grid_run):
    """Measured from the logged command: BOS is later than the programme's start by the
    closed-form asin(5 deg / amplitude) / (2 pi f); COS is the programme's completion."""
    sc, m, p = grid_run.scenario, grid_run.metrics, grid_run.params
    st, sine = sc.steer, grid_run.plan.sine_with_dwell
    amplitude_deg = np.degrees(sine.amplitude_rad * p.steering_ratio)
    offset = np.arcsin(5.0 / amplitude_deg) / (2 * np.pi * st.frequency_hz)
    assert 0 < offset < 0.05
    assert m["bos_s"] - st.start_s == pytest.approx(offset, abs=1e-4)
    assert m["cos_s"] == pytest.approx(st.completion_s(), abs=1e-4)
    assert sine.steering_ratio == p.steering_ratio
    assert m["a_rad"] == sine.a_rad
    assert m["a_swa_deg"] == pytest.approx(np.degrees(sine.a_rad * p.steering_ratio), rel=1e-12)


def test_timing_reads_the_drivers_command_not_the_steer_assist():
    """BOS and COS come from ``steer_cmd_rad``, the steering robot's command: a stability
    law's counter-steer (here a constant 0.02 rad assist, 18 deg at the steering wheel) moves
    the road wheels, not the timing. Timed from command plus assist they would differ."""
    from mjslip import controllers
    from mjslip.protocols.scenario import load
    from mjslip.runs import run as run_mod
    from mjslip.runs.plan import make_plan
    from support import WithAssist

    plan = make_plan(load(NAME, sets=["steer.amplitude_a=1.5", "duration_s=3.5"]))
    plain = run_mod.simulate(plan).as_dict()
    assisted = run_mod.simulate(plan, controller=WithAssist(controllers.make("driver", plan),
                                                            0.02)).as_dict()
    assert np.all(assisted["steer_assist_rad"] == 0.02)
    assert np.abs(assisted["steer_rad"] - plain["steer_rad"]).max() > 0.015  # it does steer
    sine, ratio = plan.sine_with_dwell, plan.params.steering_ratio
    plain_timing, timing = (tuple(fmvss126.metrics(log, sine)[k] for k in ("bos_s", "cos_s"))
                            for log in (plain, assisted))
    assert timing == plain_timing and np.isfinite(timing).all()
    road_wheels = np.degrees((assisted["steer_cmd_rad"] + assisted["steer_assist_rad"]) * ratio)
    assert fmvss126.steer_timing(assisted["t_s"], road_wheels) != timing


def test_summary_stores_a_and_the_timing_recomputes_from_the_log(default_run):
    """summary.json holds A (road wheel and steering wheel) and the steering ratio; BOS and
    COS follow from the log's command and that ratio alone."""
    from mjslip.runs import run as run_mod
    summary = run_mod.summary(default_run.plan, default_run.episode)
    sine = summary["protocol"]["sine_with_dwell"]
    assert sine["a_rad"] == default_run.plan.sine_with_dwell.a_rad > 0
    assert sine["a_swa_deg"] == pytest.approx(np.degrees(sine["a_rad"] * sine["steering_ratio"]))
    assert summary["metrics"]["a_swa_deg"] == sine["a_swa_deg"]
    ratio = summary["vehicle"]["steering_ratio"]
    assert ratio == sine["steering_ratio"]
    log = default_run.log
    bos, cos = fmvss126.steer_timing(log["t_s"], np.degrees(log["steer_cmd_rad"] * ratio))
    assert (bos, cos) == (summary["metrics"]["bos_s"], summary["metrics"]["cos_s"])


# --- FMVSS metrics ---------------------------------------------------------------------------

def synthetic_sine_run(amplitude_a: float):
    """A hand-made log: the sine with dwell from 1 s (0.7 Hz, 0.5 s dwell, A 0.05 rad, steering
    ratio 16; BOS and COS from the closed form); the yaw rate's dwell lobe peaks at -0.4 rad/s
    at t = 2 s and decays as exp(-(t - 2) / 1 s); the centre of mass moves along x at 20 m/s
    with y = 0.5 (t - BOS)^2, heading 0 at BOS."""
    sine = sine_protocol(amplitude_a)
    t, swa, bos, cos = swa_trace(1.0, np.degrees(sine.amplitude_rad * RATIO))
    r = np.where(t < 2.0, -0.4 * np.exp(-((t - 2.0) / 0.2) ** 2), -0.4 * np.exp(-(t - 2.0)))
    r = np.where(t < bos, 0.0, r)
    log = synthetic_log(t, swa)
    log.update({"yaw_rate_radps": r, "x_m": 20.0 * t,
                "y_m": np.where(t > bos, 0.5 * (t - bos) ** 2, 0.0)})
    return log, sine, cos


@pytest.mark.parametrize("amplitude_a, passed", [(5.0, 0.0), (1.5, 1.0)])
def test_metrics_on_a_hand_computed_log(amplitude_a, passed):
    """Peak -0.4 rad/s; ratios exp(-(COS + 1.00 - 2)) and exp(-(COS + 1.75 - 2)) (0.145 and
    0.069: both within 0.35 and 0.20); displacement 0.5 x 1.07^2 = 0.572 m (to the
    interpolation of y between ticks), below the 1.83 m that 5 A requires: 5 A fails,
    1.5 A (no displacement required) passes."""
    log, sine, cos = synthetic_sine_run(amplitude_a)
    m = fmvss126.metrics(log, sine)
    assert m["cos_s"] == pytest.approx(cos, abs=1e-3)
    assert m["yaw_rate_peak_radps"] == pytest.approx(-0.4, abs=1e-12)
    assert m["yaw_rate_ratio_1_00s"] == pytest.approx(np.exp(-(cos + 1.0 - 2.0)), rel=1e-3)
    assert m["yaw_rate_ratio_1_75s"] == pytest.approx(np.exp(-(cos + 1.75 - 2.0)), rel=1e-3)
    assert m["lateral_displacement_1_07s_m"] == pytest.approx(0.5 * 1.07 ** 2, abs=1e-4)
    assert m["passed"] == passed
    assert m["steer_amplitude_rad"] == sine.amplitude_rad
    assert m["a_rad"] == 0.05
    assert m["a_swa_deg"] == pytest.approx(np.degrees(0.05 * RATIO), rel=1e-12)


def test_metrics_fail_on_a_slow_yaw_decay():
    """The same log with the yaw rate decaying 4x slower: ratio exp(-0.48) = 0.62 > 0.35."""
    log, sine, cos = synthetic_sine_run(1.5)
    t = log["t_s"]
    log["yaw_rate_radps"] = np.where(t < 2.0, log["yaw_rate_radps"], -0.4 * np.exp(-(t - 2.0) / 4))
    m = fmvss126.metrics(log, sine)
    assert m["yaw_rate_ratio_1_00s"] == pytest.approx(np.exp(-(cos + 1.0 - 2.0) / 4), rel=1e-3)
    assert m["passed"] == 0.0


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
    assert m["peak_ay_mps2"] < 0.75 * G


def test_log_is_finite_and_friction_limited(grid_run, tools):
    tools.assert_log_finite(grid_run.episode)
    assert tools.friction_utilisation(grid_run).max() <= 1.05
