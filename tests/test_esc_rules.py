"""``esc-rules`` (and ``narma-esc`` and ``narma-l2``, on its thresholds): nothing below its
thresholds, and never the driver's steering."""

from __future__ import annotations

import numpy as np
import pytest

from mjslip.protocols.scenario import load
from mjslip.runs import run
from mjslip.runs.plan import make_plan
from mjslip.sim.layout import TRUTH_COLUMNS


@pytest.mark.slow  # two 6 s runs, one with the default estimator: 3 s
@pytest.mark.parametrize("name", ["esc-rules", "narma-esc", "narma-l2"])
def test_identical_to_the_driver_on_a_drive_below_its_thresholds(name):
    """A gentle slalom (36 m at 60 km/h, mu 1.0: about 0.2 g, well inside the linear
    single-track range, so the yaw rate follows the reference inside the deadbands): the
    stability controller (esc-rules over abs-rules; narma-esc, whose thresholds are
    esc-rules'; narma-l2 with its slip loops, whose traction law asks for more torque than
    the driver's cruise) neither brakes nor steers, so every ground-truth column and command is the
    driver's, bit for bit, and no valve leaves rest."""
    logs = {}
    for controller in ("driver", name):
        plan = make_plan(load("slalom-36m", speed_kmh=60.0, mu=1.0, sets=["duration_s=6"]), 0,
                         controller)
        logs[controller] = run.simulate(plan).as_dict()
    driver, esc = logs["driver"], logs[name]
    assert np.max(np.abs(driver["ay_mps2"])) > 1.5  # it does steer
    for column in TRUTH_COLUMNS + ("steer_cmd_rad",):
        np.testing.assert_array_equal(esc[column], driver[column], err_msg=column)
    for w in ("fl", "fr", "rl", "rr"):
        assert np.all(esc[f"modulator_state_{w}"] == 1.0)  # valves at rest throughout


def test_it_steers_as_the_driver_when_it_brakes_a_wheel():
    """Past its thresholds (the sine with dwell at 6.5 A, 80 km/h) it brakes single wheels by
    the pump, and the steering command is the driver's programme, tick by tick."""
    logs = {}
    for controller in ("driver", "esc-rules"):
        plan = make_plan(load("sine-with-dwell", sets=["steer.amplitude_a=6.5",
                                                       "duration_s=3.5"]), 0, controller)
        logs[controller] = run.simulate(plan).as_dict()
    esc = logs["esc-rules"]
    pumped = np.array([esc[f"modulator_state_{w}"] == 2.0 for w in ("fl", "fr", "rl", "rr")])
    assert pumped.any()
    np.testing.assert_array_equal(esc["steer_cmd_rad"], logs["driver"]["steer_cmd_rad"])
