"""The virtual test rigs of ``mjslip check physics``, run as tests."""

import json
import subprocess

import pytest

from mjslip.lab import checks
from mjslip.vehicle.params import vehicle_params

from support import strict_json


@pytest.fixture(scope="module")
def params():
    return vehicle_params(checks._pad_world(1.0).model)


def _assert_all_pass(results):
    failed = [c for c in results if not c["pass"]]
    assert not failed, json.dumps(failed, indent=1)


def test_tyre_rig(params):
    results = checks.tyre_rig_checks(params)
    assert len(results) == 15  # 5 per mu: 2 slopes, 2 peaks, the peak's slip angle
    _assert_all_pass(results)


def test_steady_state_cornering_matches_single_track(params):
    _assert_all_pass(checks.cornering_checks(params))


def test_limit_lateral_acceleration(params):
    _assert_all_pass(checks.limit_checks(params))


def test_low_mu_traction_and_braking(params):
    _assert_all_pass(checks.low_mu_checks(params))


@pytest.mark.parametrize("speed_mps", [5.0, 20.0, 30.0])
def test_single_track_gains_against_the_closed_forms(params, speed_mps):
    """The linear solve equals the textbook closed forms r/delta = v / (L (1 + K v^2)),
    K = m (b Cr - a Cf) / (L^2 Cf Cr), beta/delta = (b - m a v^2 / (L Cr)) / (L (1 + K v^2)),
    with the axle stiffnesses at the loads of driving at v (a = b: nearly neutral)."""
    m, a, b, L = (params.mass_kg, params.cg_to_front_axle_m, params.cg_to_rear_axle_m,
                  params.wheelbase_m)
    cf, cr = checks.axle_cornering_stiffness(params, speed_mps)
    k = m * (b * cr - a * cf) / (L * L * cf * cr)
    v = speed_mps
    r_gain, beta_gain = checks.single_track_gains(params, v)
    assert r_gain == pytest.approx(v / (L * (1 + k * v * v)), rel=1e-9)
    assert beta_gain == pytest.approx((b - m * a * v * v / (L * cr)) / (L * (1 + k * v * v)),
                                      rel=1e-9)
    assert r_gain == pytest.approx(v / L, rel=0.03)  # near neutral (drag: -2.4 % at 30 m/s)


@pytest.mark.slow
def test_cli_check_physics_json():
    out = subprocess.run(["mjslip", "check", "physics", "--json"], capture_output=True,
                         text=True, timeout=600)
    report = strict_json(out.stdout)
    assert set(report) == {"vehicle", "pass", "checks"} and report["vehicle"] == "seed000"
    assert {"name", "measured", "expected", "rel_err", "pass"} <= set(report["checks"][0])
    assert out.returncode == (0 if report["pass"] else 1)
    assert report["pass"]
