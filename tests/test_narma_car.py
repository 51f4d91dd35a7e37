"""NARMA-L2 braking on the modulator: its identification on random-slip stops, the law's
refusals, and a stop on low friction with no wheel locked; the stability law's counter-steer
passed through apart from the driver's steer."""

from __future__ import annotations

import numpy as np
import pytest

from mjslip.cli import main
from mjslip.controllers import narma_car
from mjslip.controllers.narma_l2 import NarmaL2, vehicle_dir
from mjslip.errors import UserError
from mjslip.lab.slip_control import identify
from mjslip.protocols.scenario import load
from mjslip.runs import metrics, run
from mjslip.runs.plan import make_plan
from support import Watched


def shipped_braking(vehicle="seed000") -> NarmaL2:
    return NarmaL2.load(vehicle_dir(vehicle) / "braking")


def test_a_braking_model_of_another_brake_path_or_structure_is_refused():
    params = make_plan(load("straight-braking")).params
    model = shipped_braking()
    narma_car.BrakeLaw(model, params, 0.01)  # the shipped one is accepted
    model.record["plant"] = "pedal"
    with pytest.raises(UserError, match="identified on another actuator path \\('pedal'\\)"):
        narma_car.BrakeLaw(model, params, 0.01)
    model = shipped_braking()
    model.n_u = 2
    with pytest.raises(UserError, match="the model has n_u=2, n_w=1; the law needs n_u=1"):
        narma_car.BrakeLaw(model, params, 0.01)


def test_the_plans_model_directory_is_the_one_the_controllers_load(tmp_path):
    """A plan's ``controller_models`` is where narma-l2 and narma-esc find a vehicle's loops:
    a directory holding only the shipped braking loop gives narma-l2 that loop alone (no
    traction, no stability law) and leaves narma-esc without its yaw-moment model; without
    one, the shipped directory's three loops are loaded."""
    import shutil
    from mjslip import controllers
    shutil.copytree(vehicle_dir("seed000") / "braking",
                    tmp_path / "narma-l2-seed000" / "braking")
    scenario = load("straight-braking")
    own = controllers.make("narma-l2", make_plan(scenario, controller="narma-l2",
                                                 controller_models=tmp_path))
    assert set(own.loops) == {"braking"} and own.traction is None and own.stability is None
    shipped = controllers.make("narma-l2", make_plan(scenario, controller="narma-l2"))
    assert set(shipped.loops) == {"traction", "braking"} and shipped.stability is not None
    with pytest.raises(UserError, match="no yaw-moment model"):
        controllers.make("narma-esc", make_plan(scenario, controller="narma-esc",
                                                controller_models=tmp_path))
    with pytest.raises(UserError, match="no identified loops for vehicle 'bmw320i'"):
        controllers.make("narma-l2", make_plan(load("straight-braking", vehicle="bmw320i"),
                                               controller="narma-l2",
                                               controller_models=tmp_path))
    with pytest.raises(UserError, match="controller models .*missing: not a directory"):
        make_plan(scenario, controller="narma-l2", controller_models=tmp_path / "missing")


def assert_physical_gain(model, params):
    """The d-tick response of the slip velocity to the brake torque: positive (more brake,
    more negative slip velocity, u negative), below d dt R^2 Fz0 / I (the torque alone; the
    tyre's force rises within the tick and takes part of it back, more so at low speed,
    where a unit of slip velocity is more slip), and growing with the speed."""
    g0 = (model.d * 0.01 * params.wheel_radius_m ** 2 * params.static_load_n.max()
          / params.spin_inertia_kgm2)
    gains = [float(model.f_g_batch(np.zeros((1, 2)), np.array([[-0.3]]), np.array([[v]]))[1][0])
             for v in (5.0, 10.0, 20.0, 30.0)]
    assert 0.0 < min(gains) and max(gains) < g0, (gains, g0)
    assert gains[-1] > gains[0], gains


def test_the_shipped_braking_models_are_identified_on_the_modulator_for_their_car():
    from mjslip.estimators import car_of
    for vehicle in ("seed000", "bmw320i"):
        record = shipped_braking(vehicle).record
        assert record["plant"] == "modulator"
        assert record["car"] == car_of(identify.params_of(vehicle))
        # The goal of 0.005 in slip-ratio units holds above 20 m/s, and at 10-20 m/s on a
        # one-tick model; the bmw320i's two-tick one (chosen by its closed loop) misses it
        # there, 0.0055 (docs/control.md).
        bands = record["identification"]["one_step_rms_by_speed_mps"]
        assert bands["20-40"] <= 0.005
        assert bands["10-20"] <= (0.005 if shipped_braking(vehicle).d == 1 else 0.006), bands
        assert_physical_gain(shipped_braking(vehicle), identify.params_of(vehicle))


def test_braking_identified_on_a_small_random_slip_sweep(tmp_path):
    sweep = tmp_path / "rs"
    assert main(["sweep", "straight-braking", "--speeds", "80", "--mu", "0.45,1.0",
                 "--controllers", "random-slip", "--set", "duration_s=30", "--out", str(sweep),
                 "--quiet"]) == 0
    ctl = identify.identify([str(sweep)], "braking", max_epochs=40)
    scores = ctl.record["identification"]
    assert ctl.record["plant"] == "modulator" and ctl.d == 1
    # Above 10 m/s the one-step error is within the goal; below, the estimate's own
    # tick-to-tick noise is larger than it (0.024 at 2-5 m/s).
    assert scores["one_step_rms_by_speed_mps"]["20-40"] <= 0.005
    assert scores["one_step_rms_by_speed_mps"]["10-20"] <= 0.006
    assert_physical_gain(ctl, identify.params_of("seed000"))


@pytest.mark.parametrize("vehicle", ["seed000", "bmw320i"])
def test_a_stop_from_60_kmh_on_mu_03_locks_no_wheel(vehicle):
    plan = make_plan(load("straight-braking", speed_kmh=60.0, mu=0.3, vehicle=vehicle), 0,
                     "narma-l2")
    log = run.simulate(plan).as_dict()
    m = metrics.compute(log, plan)
    assert log["vx_mps"][-1] < 0.1  # at rest
    assert m["max_wheel_locked_s"] <= 0.1
    # Within 15 % of v0^2 / (2 mu g) (docs/control.md's table: seed000 about +9 %, the
    # bmw320i, whose tyre's peak is above mu, a few % short of it).
    assert -0.15 < m["stopping_distance_over_ideal"] < 0.15


def test_the_brake_law_falls_as_it_rises_in_its_range_and_dumps_past_it():
    """Asked to let go (a target of no slip on a wheel at -0.04), the braking law lowers each
    wheel's torque by 0.05 R Fz_hat a tick, as it raises it; a wheel past the identified range
    (running to lock) is dumped by 0.2 R Fz_hat a tick. R Fz_hat by hand: the wheel radius
    times the static load (ax = ay = 0)."""
    plan = make_plan(load("straight-braking", speed_kmh=80.0, mu=0.6), 0, "narma-l2")
    law = narma_car.NarmaL2Car(plan).braking
    p = plan.params
    grip = p.wheel_radius_m * p.static_load_n
    readings = {"sensor_vx_mps": 20.0, "imu_ax_mps2": 0.0, "imu_ay_mps2": 0.0}
    applied = np.full(4, 600.0)
    torque = law.torque_nm(np.full(4, -0.04), np.zeros(4), readings, applied)
    np.testing.assert_allclose(torque, applied - 0.05 * grip, rtol=1e-12)
    law.reset()
    locking = np.array([-0.04, -0.04, -0.9, -0.04])  # 18 m/s of slip: past y_limits
    torque = law.torque_nm(locking, np.zeros(4), readings, applied)
    np.testing.assert_allclose(torque[2], applied[2] - 0.2 * grip[2], rtol=1e-12)
    np.testing.assert_allclose(torque[[0, 1, 3]], (applied - 0.05 * grip)[[0, 1, 3]],
                               rtol=1e-12)
    slower = narma_car.NarmaL2Car(plan, brake_fall_grip=0.02).braking
    torque = slower.torque_nm(np.full(4, -0.04), np.zeros(4), readings, applied)
    np.testing.assert_allclose(torque, applied - 0.02 * grip, rtol=1e-12)


def test_the_tuning_protocols_of_the_slip_controllers():
    from mjslip.lab.slip_control import tune
    # The baselines are tuned on narma-l2's stops and seeds, with their own lock limit.
    stops = ((60.0, 80.0, 100.0), (0, 1, 2))
    assert tune.protocol("pid") == tune.protocol("abs-rules") == tune.Protocol(*stops, 0.5)
    assert tune.protocol("narma-l2") == tune.Protocol(*stops, 0.1)
    grid = tune.candidates("narma-l2")
    assert {"brake_fall_grip": 0.05, "traction_fall_grip": 0.2} in grid and len(grid) == 8


@pytest.fixture(scope="module")
def stops_sweep(tmp_path_factory):
    """random-slip stops from 80 km/h on mu 0.45: a small braking identification sweep."""
    sweep = tmp_path_factory.mktemp("rs") / "rs"
    assert main(["sweep", "straight-braking", "--speeds", "80", "--mu", "0.45",
                 "--controllers", "random-slip", "--set", "duration_s=30", "--out", str(sweep),
                 "--quiet"]) == 0
    return sweep


def test_the_closed_loop_chooses_the_horizon_and_the_chosen_model_is_the_one_scored(
        stops_sweep, tmp_path, capsys):
    """Identified at d = 1 and 2, the braking loop keeps the d whose closed loop (one stop from
    60 km/h on mu 0.6, the tuning road) stopped shorter within the lock limit; the model
    written is the one scored: the same protocol on it gives the chosen row's figures."""
    from mjslip.lab.slip_control import tune
    how = tune.Protocol((60.0,), (0,), 0.1)
    ctl = identify.choose_horizon([str(stops_sweep)], "braking", tmp_path, max_epochs=20,
                                  protocol=how)
    rows = ctl.record["horizon_choice"]
    assert [r["d"] for r in rows] == [1, 2]
    assert all(-0.2 < r["stopping_distance_over_ideal"] < 0.5 for r in rows)
    within = [r for r in rows if r["objective"] is not None]
    best = (min(within, key=lambda r: r["objective"]) if within
            else min(rows, key=lambda r: r["max_wheel_locked_s"]))
    assert ctl.d == best["d"]
    out = tmp_path / "narma-l2-seed000"
    ctl.save(out / "braking")
    again = tune.score("narma-l2", {}, models=tmp_path, how=how, parts=("braking",))
    assert again["stopping_distance_over_ideal"] == best["stopping_distance_over_ideal"]
    assert again["max_wheel_locked_s"] == best["max_wheel_locked_s"]


def test_the_shipped_slip_loops_run_the_horizon_their_closed_loop_chose():
    for vehicle in ("seed000", "bmw320i"):
        for loop in ("traction", "braking"):
            model = NarmaL2.load(vehicle_dir(vehicle) / loop)
            rows = model.record["horizon_choice"]
            assert sorted(r["d"] for r in rows) == list(identify.HORIZONS)
            within = [r for r in rows if r["objective"] is not None]
            assert within, (vehicle, loop)  # some horizon keeps every wheel within 0.1 s
            assert model.d == min(within, key=lambda r: r["objective"])["d"], (vehicle, loop)


def test_identifying_one_loop_keeps_the_other_loops_record(stops_sweep, tmp_path):
    """docs/control.md identifies each loop from its own sweep, one command at a time, into one
    directory: its identification.json keeps the loop not identified now, word for word;
    a damaged one is refused in one line before anything is written over it."""
    import json
    sweep = stops_sweep
    out = tmp_path / "models"
    out.mkdir()
    traction = {"val_r": 0.5, "epochs": 3, "identification": {"one_step_rms": 0.01}}
    (out / "identification.json").write_text(json.dumps({"traction": traction}))
    identify.identify_all([str(sweep)], out, loops=("braking",), max_epochs=5)
    record = json.loads((out / "identification.json").read_text())
    assert list(record) == ["traction", "braking"]
    assert record["traction"] == traction
    assert record["braking"]["identification"]["one_step_rms"] > 0.0
    (out / "identification.json").write_text("{not json")
    with pytest.raises(UserError, match="identification.json: not valid JSON"):
        identify.identify_all([str(sweep)], out, loops=("braking",), max_epochs=5)


def test_the_stability_laws_counter_steer_passes_through_apart_from_the_drivers_steer():
    """narma-l2 built with a counter-steer gain, on the sine with dwell at 6.5 A: the log's
    ``steer_assist_rad`` is the stability law's assist (nonzero only in its oversteer mode)
    and ``steer_cmd_rad`` the driver's programme; built as a run builds it, no assist."""
    plan = make_plan(load("sine-with-dwell", sets=["steer.amplitude_a=6.5", "duration_s=3.5"]),
                     0, "narma-l2")
    car = Watched(narma_car.NarmaL2Car(plan, 0, counter_steer_rad_per_radps=0.1),
                  lambda c: c.stability.mode)
    log = run.simulate(plan, controller=car).as_dict()
    steered = log["steer_assist_rad"] != 0.0
    assert steered.sum() > 50 and {car.seen[k] for k in np.flatnonzero(steered)} == {"over"}
    default = run.simulate(plan).as_dict()
    np.testing.assert_array_equal(log["steer_cmd_rad"], default["steer_cmd_rad"])
    assert np.all(default["steer_assist_rad"] == 0.0)
