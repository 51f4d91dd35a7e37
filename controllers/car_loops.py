"""The car's control loops shared by ``narma-l2`` and ``pid``: what each loop controls, its
reference, and how its output is combined with the reference driver's commands.

Slip loops (the TCS and ABS role), one per wheel, four at a time:

- a wheel whose driver torque drives (> 0) is in ``traction`` and its slip ratio is held
  at or below ``TRACTION_TARGET`` = +0.1; a wheel whose driver torque brakes (< 0) is in
  ``braking`` and held at or above ``BRAKING_TARGET`` = -0.1 (the same targets for every
  scored controller: near the peak of the tyre's force curve on every surface here);
- the loop only takes torque away: the wheel gets min(driver, law) in traction and
  max(driver, law) in braking, so a driver who asks for less than the limit gets it;
- below ``MIN_SPEED_MPS`` (3 m/s) the slip ratio is not defined well enough to control and
  the driver's torque passes, as production ABS cuts out at walking pace.

Yaw loop (path and stability control): the driver's steering is read as a yaw-rate request
through the linear single-track model at the current speed, r_ref = v delta / (l + K v^2)
(K the understeer gradient), limited to what the road can give, |r_ref| <= 0.85 mu g / v
with mu the friction sensor's estimate (the usual stability-control reference: Rajamani,
Vehicle Dynamics and Control, 2nd ed., section 8.4). The loop's law steers to that yaw rate.

The feedback is the running estimator's ``slip_ratio_hat_*`` and the gyro's yaw rate; the
controllers ask for ``narx-slip`` when the run names no estimator (``default_estimator``).
"""

from __future__ import annotations

import numpy as np

from mjslip.constants import GRAVITY_MPS2, WHEELS
from mjslip.errors import UserError
from mjslip.vehicle.params import FRONT

TRACTION_TARGET = 0.1
BRAKING_TARGET = -0.1
MIN_SPEED_MPS = 3.0
YAW_FRICTION_SHARE = 0.85
SLIP_COLUMNS = tuple(f"slip_ratio_hat_{w}" for w in WHEELS)
DEFAULT_ESTIMATOR = "narx-slip"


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
                        "ratios to feed back; use one with slip_ratio_hat_* (narx-slip, "
                        "default, oracle)")


def slip_estimates(estimates, controller: str) -> np.ndarray:
    """The four estimated slip ratios (UserError when the run's estimator gives none)."""
    if SLIP_COLUMNS[0] not in estimates:
        raise UserError(f"controller {controller}: the estimator gives no slip ratios (use "
                        "one with slip_ratio_hat_*, e.g. narx-slip or oracle)")
    return np.array([estimates[c] for c in SLIP_COLUMNS])


def combine(driver_nm: np.ndarray, law_nm: np.ndarray, traction: np.ndarray,
            braking: np.ndarray) -> np.ndarray:
    """The applied torques: the law may only take torque away from the driver's."""
    out = driver_nm.copy()
    out[traction] = np.minimum(driver_nm[traction], law_nm[traction])
    out[braking] = np.maximum(driver_nm[braking], law_nm[braking])
    return out
