"""The car's control loops shared by ``narma-l2`` and ``pid``: what each loop controls, its
reference, and how its output is combined with the reference driver's commands.

Slip loops (the TCS and ABS role), one per wheel, four at a time:

- a wheel whose driver torque drives (> 0) is in ``traction``, a wheel whose driver torque
  brakes (< 0) in ``braking``; each is held at the slip ratio of its tyre's force peak,
  ``SlipTargets`` (``mjslip.vehicle.peak_slip``: from the friction sensor's estimate
  and the wheel's load estimated from the accelerometer), the same map for every scored
  controller and for the score;
- traction control takes drive torque away at the motor (the wheel gets at most the
  driver's); braking control acts through the brake modulator (``brake_command``: it can
  hold or lower the master cylinder's torque, never raise it above);
- below ``MIN_SPEED_MPS`` (3 m/s) the slip ratio is not defined well enough to control and
  the driver's torque passes.

Yaw loop (path and stability control): the driver's steering is read as a yaw-rate request
through the linear single-track model at the current speed, r_ref = v delta / (l + K v^2)
(K the understeer gradient), limited to what the road can give, |r_ref| <= 0.85 mu g / v
with mu the friction sensor's estimate (the usual stability-control reference: Rajamani,
Vehicle Dynamics and Control, 2nd ed., section 8.4). The loop's law steers to that yaw rate.

The feedback is the running estimator's ``slip_ratio_hat_*`` and the gyro's yaw rate; the
controllers ask for ``default`` when the run names no estimator (``default_estimator``): its
slip ratios are ``wheel-kf-nn``'s (each wheel's rotational dynamics with the applied torques
and a learned tyre) on a car with a trained model, ``wheel-kf``'s (no learned part) on
another.
"""

from __future__ import annotations

import numpy as np

from mjslip.constants import GRAVITY_MPS2, WHEELS
from mjslip.errors import UserError
from mjslip.vehicle.brakes import MASTER_COLUMNS, WHEEL_BRAKE_READINGS, BrakeCommand
from mjslip.vehicle.params import FRONT


MIN_SPEED_MPS = 3.0
YAW_FRICTION_SHARE = 0.85
SLIP_COLUMNS = tuple(f"slip_ratio_hat_{w}" for w in WHEELS)
DEFAULT_ESTIMATOR = "default"


def understeer_gradient(params) -> float:
    """K = m (b C_r - a C_f) / (l C_f C_r), rad s^2/m, from the tyre law's axle stiffnesses."""
    a, b, m = params.cg_to_front_axle_m, params.cg_to_rear_axle_m, params.mass_kg
    c_alpha = params.tyre_stiffness()[1]
    cf, cr = c_alpha[FRONT].sum(), c_alpha[~FRONT].sum()
    return float(m * (b * cr - a * cf) / ((a + b) * cf * cr))


class YawReference:
    """r_ref(delta, v, mu) of the module doc."""

    def __init__(self, params):
        self.wheelbase = params.wheelbase_m
        self.k = understeer_gradient(params)

    def __call__(self, steer_rad: float, v_mps: float, mu: float) -> float:
        v = max(v_mps, 1.0)
        r = v * steer_rad / (self.wheelbase + self.k * v * v)
        cap = YAW_FRICTION_SHARE * max(mu, 0.05) * GRAVITY_MPS2 / v
        return min(max(r, -cap), cap)


def require_slip_estimates(plan, controller: str) -> None:
    """Refuse, before the run, an estimator that gives no slip ratios to feed back."""
    from mjslip import estimators  # the doors' layer: imported when a plan is built

    name = plan.estimator or DEFAULT_ESTIMATOR  # a plan built for another controller
    if SLIP_COLUMNS[0] not in estimators.resolve(name).outputs:
        raise UserError(f"controller {controller}: estimator {name!r} gives no slip "
                        "ratios to feed back; use one with slip_ratio_hat_* (default, "
                        "wheel-kf-nn, wheel-kf, narx-slip, oracle)")


def slip_estimates(estimates, controller: str) -> np.ndarray:
    """The four estimated slip ratios (UserError when the run's estimator gives none)."""
    if SLIP_COLUMNS[0] not in estimates:
        raise UserError(f"controller {controller}: the estimator gives no slip ratios (use "
                        "one with slip_ratio_hat_*, e.g. default, wheel-kf-nn, wheel-kf or oracle)")
    return np.array([estimates[c] for c in SLIP_COLUMNS])


class SlipTargets:
    """The target slip ratios of a tick, from the readings (estimates only)."""

    def __init__(self, params):
        from mjslip.vehicle.peak_slip import PeakSlip  # compiled: when a run needs it
        self.peak = PeakSlip(params)

    def __call__(self, readings) -> tuple[np.ndarray, np.ndarray]:
        """(traction, braking) target slip ratios per wheel; braking ones negative."""
        return self.peak.at(readings["sensor_mu"], readings["imu_ax_mps2"],
                            readings["imu_ay_mps2"])


def brake_readings(readings) -> tuple[np.ndarray, np.ndarray]:
    """(master cylinder's torque, wheel's brake torque) per wheel, N m (both >= 0)."""
    return (np.array([readings[c] for c in MASTER_COLUMNS]),
            np.array([readings[c] for c in WHEEL_BRAKE_READINGS]))


def brake_command(brake_nm: np.ndarray, intervene: np.ndarray, readings) -> BrakeCommand:
    """The modulator's command that moves each intervened wheel's brake torque toward
    ``brake_nm`` (N m, >= 0) from where it is; the other wheels keep the driver's."""
    _, wheel = brake_readings(readings)
    return BrakeCommand.toward(np.where(intervene, brake_nm, np.nan), wheel)


def limit_drive(driver_nm: np.ndarray, law_nm: np.ndarray, traction: np.ndarray) -> np.ndarray:
    """The applied torques: in traction the law may only take drive torque away, down to
    none (the motor does not brake: a brake request goes through the pedal path)."""
    out = driver_nm.copy()
    out[traction] = np.clip(law_nm[traction], 0.0, driver_nm[traction])
    return out
