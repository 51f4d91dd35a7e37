"""``narma-esc``'s yaw-moment model: identified from random single-wheel brakes it predicts
the yaw rate, its input acts with the sign and size of the brake's moment, and a model for
another car is refused; the law's counter-steer (off by default) steers against the turn in
oversteer only, on hand-made inputs and on the sine with dwell, and never below the
thresholds. (That the law does nothing below its thresholds is ``test_esc_rules``' identity
test, run for both stability controllers.)"""

from __future__ import annotations

import numpy as np
import pytest

from mjslip.controllers.esc_rules import DEADBAND_RADPS
from mjslip.controllers.narma_l2 import vehicle_dir
from mjslip.controllers.narma_yaw import (COUNTER_STEER_MAX_RAD, LOOP, NarmaEsc, YawMomentLaw,
                                          load_model)
from mjslip.errors import UserError
from mjslip.lab import yaw_moment
from mjslip.lab.slip_control.identify import params_of
from mjslip.protocols.scenario import load
from mjslip.runs import run
from mjslip.runs.plan import make_plan
from mjslip.sim.layout import TRUTH_COLUMNS
from support import Watched


@pytest.mark.slow  # a 9 s random-yaw run and a small fit: about 15 s after the compile
def test_identified_on_a_small_record_it_predicts_the_next_yaw_rate():
    """One random-yaw slalom (18 m at 60 km/h, seed 3): a 4-unit model, d = 1, predicts the
    next tick's yaw rate on its validation split to better than 0.005 rad/s (0.3 deg/s) RMS,
    and to less than half of what the yaw rate moves in a tick (what "no change" misses by;
    measured: 0.0022 against 0.0093)."""
    plan = make_plan(load("slalom-18m", speed_kmh=60.0, sets=["duration_s=9"]), 3, "random-yaw")
    log = run.simulate(plan).as_dict()
    assert np.max([log[f"brake_torque_{w}_nm"].max() for w in ("fl", "fr", "rl", "rr")]) > 300
    u, y, w = yaw_moment.records([log])
    model = yaw_moment.new_model(d=1, hidden=4, max_epochs=60).fit(u, y, w)
    rms = np.sqrt(model.record["val_mse_plant"])
    moves = np.sqrt(np.mean(np.concatenate([np.diff(r) ** 2 for r in y])))
    assert rms < 0.005 and rms < moves / 2, (rms, moves)


def test_shipped_model_brakes_the_car_toward_the_braked_side():
    """Physics, not the fit: in a steady left turn at 80 km/h, braking the right front wheel
    (u < 0) makes the model's next yaw rate lower (g > 0), by a third to three times what the
    brake force's moment alone gives in one tick: 100 N m / R x t / 2 on the yaw inertia for
    10 ms (0.05 deg/s on the default car; the tyre's lost lateral force adds to it)."""
    params = params_of("seed000")
    model = load_model(vehicle_dir("seed000") / LOOP, params)
    r = 0.2
    f, g = model.f_g([r, r], [0.0] * model.n_u, [22.2, 0.03, 1.0, 0.0])
    moment_only = 100.0 / params.wheel_radius_m * params.track_m / 2 / params.yaw_inertia_kgm2 * 0.01
    assert moment_only / 3 < g * 100.0 < 3 * moment_only


def test_a_model_for_another_car_is_refused():
    with pytest.raises(UserError, match="another car"):
        load_model(vehicle_dir("seed000") / LOOP, params_of("bmw320i"))


# --- counter-steer ---------------------------------------------------------------------------

def _law(gain: float) -> YawMomentLaw:
    params = params_of("seed000")
    return YawMomentLaw(params, 0.01, load_model(vehicle_dir("seed000") / LOOP, params), gain)


def _first_tick(law: YawMomentLaw, yaw_rate_radps: float, steer_rad: float = 0.0):
    """One tick from rest of the gate: 80 km/h, mu 1, no sideslip estimate, no brake."""
    readings = {"sensor_vx_mps": 22.2, "imu_yaw_rate_radps": yaw_rate_radps, "sensor_mu": 1.0,
                "imu_ax_mps2": 0.0, "imu_ay_mps2": 22.2 * yaw_rate_radps,
                "sensor_steer_rad": steer_rad}
    law.reset()
    return law.step(readings, {}, steer_rad, np.zeros(4), np.zeros(4))


@pytest.mark.parametrize("yaw_rate", [0.3, -0.3])
def test_counter_steer_in_oversteer_steers_against_the_turn(yaw_rate):
    """Straight wheels (reference 0) and a yaw rate of 0.3 rad/s: oversteer by 0.3 less the
    3 deg/s deadband; the assist is the gain times that, of the sign against the turn, at
    most COUNTER_STEER_MAX_RAD; none with the default gain."""
    excess = 0.3 - DEADBAND_RADPS
    assert _first_tick(_law(0.1), yaw_rate).steer_assist_rad == pytest.approx(
        -np.sign(yaw_rate) * 0.1 * excess, rel=1e-12)
    largest = -np.sign(yaw_rate) * COUNTER_STEER_MAX_RAD
    assert _first_tick(_law(1.0), yaw_rate).steer_assist_rad == largest
    assert _first_tick(_law(0.0), yaw_rate).steer_assist_rad == 0.0


def test_no_counter_steer_inside_the_deadband_or_in_understeer():
    law = _law(1.0)
    assert _first_tick(law, 0.5 * DEADBAND_RADPS).steer_assist_rad == 0.0
    # understeer: the reference settles toward v delta / l (0.37 rad/s) while the car yaws at
    # 0.05 rad/s; the law is in understeer, may brake only the inner rear wheel (where the
    # model says the car will not yaw up along the reference's lag by itself; here it says
    # it will), and does not steer
    readings = {"sensor_vx_mps": 22.2, "imu_yaw_rate_radps": 0.05, "sensor_mu": 1.0,
                "imu_ax_mps2": 0.0, "imu_ay_mps2": 1.1, "sensor_steer_rad": 0.05}
    law.reset()
    commands = [law.step(readings, {}, 0.05, np.zeros(4), np.zeros(4)) for _ in range(100)]
    assert law.mode == "under"
    assert not any(c.intervene[[0, 1, 3]].any() for c in commands)
    assert all(c.steer_assist_rad == 0.0 for c in commands)


def test_with_counter_steer_the_reference_reads_the_drivers_command():
    """The measured road-wheel angle would hold the law's own counter-steer (module doc)."""
    readings = {"sensor_steer_rad": 0.01}
    assert _law(0.1).reference_steer(0.02, readings) == 0.02
    assert _law(0.0).reference_steer(0.02, readings) == 0.01


def test_narma_esc_counter_steers_only_in_oversteer_on_the_sine_with_dwell():
    """The sine with dwell at 6.5 A, 80 km/h, narma-esc with 0.1 rad per rad/s of oversteer:
    the assist is nonzero on some ticks, all of them in the law's oversteer mode, against the
    turn (the yaw rate's sign, where the gate reads the turn from it: |r| > 1e-3 rad/s); the
    logged command is the driver's programme, tick by tick."""
    plan = make_plan(load("sine-with-dwell", sets=["steer.amplitude_a=6.5", "duration_s=3.5"]),
                     0, "narma-esc")
    esc = Watched(NarmaEsc(plan, 0, counter_steer_rad_per_radps=0.1), lambda c: c.law.mode)
    log = run.simulate(plan, controller=esc).as_dict()
    driver = run.simulate(make_plan(plan.scenario, 0, "driver")).as_dict()
    assist, r = log["steer_assist_rad"], log["imu_yaw_rate_radps"]
    steered = assist != 0.0
    assert steered.sum() > 50 and 0 < np.abs(assist).max() <= COUNTER_STEER_MAX_RAD
    assert {esc.seen[k] for k in np.flatnonzero(steered)} == {"over"}
    turned = steered & (np.abs(r) > 1e-3)
    assert np.all(np.sign(assist[turned]) == -np.sign(r[turned]))
    np.testing.assert_array_equal(log["steer_cmd_rad"], driver["steer_cmd_rad"])


def test_narma_esc_with_counter_steer_does_nothing_below_its_thresholds():
    """The gentle slalom of ``test_esc_rules``' identity test (36 m at 60 km/h, mu 1.0, about
    0.2 g), with the largest assist allowed for any excess: no assist, and every ground-truth
    column the driver's, bit for bit."""
    logs = {}
    for name in ("driver", "narma-esc"):
        plan = make_plan(load("slalom-36m", speed_kmh=60.0, mu=1.0, sets=["duration_s=6"]), 0,
                         name)
        controller = (NarmaEsc(plan, 0, counter_steer_rad_per_radps=1.0)
                      if name == "narma-esc" else None)
        logs[name] = run.simulate(plan, controller=controller).as_dict()
    assert np.max(np.abs(logs["driver"]["ay_mps2"])) > 1.5  # it does steer
    assert np.all(logs["narma-esc"]["steer_assist_rad"] == 0.0)
    for column in TRUTH_COLUMNS + ("steer_cmd_rad",):
        np.testing.assert_array_equal(logs["narma-esc"][column], logs["driver"][column],
                                      err_msg=column)
