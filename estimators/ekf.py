"""``ekf``: an extended Kalman filter on the single-track model with the car's own tyre law.

The model-based baseline a vehicle-dynamics engineer would write (e.g.
Kiencke and Nielsen, *Automotive Control Systems*, ch. 7). States
``x = [vy, r]`` (lateral velocity at the centre of mass, yaw rate; ISO
8855), inputs the road-wheel angle ``delta`` (``sensor_steer_rad``), the
speed ``vx`` (``sensor_vx_mps``), the longitudinal acceleration ``ax`` and
the friction estimate ``sensor_mu``; measurements the lateral acceleration
and the yaw rate of the IMU.

    vy' = (Fyf cos(delta) + Fxf sin(delta) + Fyr) / m - r vx
    r'  = (a (Fyf cos(delta) + Fxf sin(delta)) - b Fyr) / Iz
    ay  = (Fyf cos(delta) + Fxf sin(delta) + Fyr) / m      (what the accelerometer reads)

Each axle force is twice the force of the car's tyre law
(``mjslip.vehicle.tyres``: the same ``forces`` the simulated tyres obey in
steady state) at the axle's slip angle and half the axle load, the loads
static plus the longitudinal transfer ``m ax h / L``. The classic filter
(``ekf``) is lateral only: slip ratio 0, so Fxf = 0. ``ekf-combined``
also reads the four wheel speeds, low-passed (``WHEEL_FILTER_S``), and
gives each axle its slip ratio ``(omega R - vx_wheel) / vx_wheel``, so a
braking or driven axle loses lateral grip on the tyre law's friction
ellipse and a braking front axle pushes sideways through its steer angle.

In steady state the filter then knows the car exactly; what it misses is
what a single-track model misses: lateral load transfer, roll (gravity seen
by the tilted accelerometer), tyre transients and the friction estimate's
bias (``ekf-nn`` replaces the given tyre law by one learned from data).
Discretised by forward Euler at the
control rate; the Jacobians by central differences of the same model at
five points. The step is compiled (``_single_track``): a few microseconds.

Noise (diagonal, per tick): ``PROCESS_SIGMA`` on the derivatives (model
error), ``MEASUREMENT_SIGMA`` on ay (model error and roll dominate the
sensor's 0.05 m/s^2) and r. Chosen once by a grid (process 0.03-3 m/s^2
and 0.03-2 rad/s^2, measurement 0.1-10 m/s^2 and 0.002-0.1 rad/s, 81
points each for ``ekf`` and ``ekf-combined``) on the NN3 scenarios of a
seed-0 sweep at 60, 80 and 100 km/h on mu 0.6, 0.8 and 1.0 (the kind of
data the networks train on), never on the test courses: the optimum is
flat where the filter trusts its model and the yaw rate over the
accelerometer, and this one setting serves both (sideslip RMSE over those
episodes 0.186 deg for ``ekf``, 0.166 for ``ekf-combined``; 0.213 and
0.203 at the first guess, process (1, 0.5), measurement (0.5, 0.005)). Without ``sensor_mu`` among the inputs (the no-mu ablation) the
filter assumes mu = 1.
"""

from __future__ import annotations

import math

import numpy as np

from mjslip.constants import WHEELS
from mjslip.estimators import Estimator, EstimatorContext, check_inputs, register
from mjslip.estimators._single_track import ekf_step_for
from mjslip.vehicle import tyres
from mjslip.vehicle.params import FRONT

LATERAL_INPUTS = ("sensor_steer_rad", "sensor_vx_mps", "imu_ax_mps2", "imu_ay_mps2",
                  "imu_yaw_rate_radps", "sensor_mu")
WHEEL_SPEEDS = tuple(f"wheel_speed_{w}_radps" for w in WHEELS)


@register
class SingleTrackEKF(Estimator):
    name = "ekf"
    description = ("extended Kalman filter on the single-track model with the car's tyre law "
                   "(states vy, r; measurements ay, r; lateral slip only)")
    oracle = False
    inputs = LATERAL_INPUTS
    outputs = ("beta_hat_rad",)
    combined_slip = False
    """Read the wheel speeds and give each axle its slip ratio (``ekf-combined``)."""

    PROCESS_SIGMA = (0.1, 0.1)
    """Standard deviations of the model error on vy' (m/s^2) and r' (rad/s^2)."""
    MEASUREMENT_SIGMA = (3.0, 0.02)
    """Standard deviations of the ay (m/s^2) and r (rad/s) measurements' misfit."""
    MIN_SPEED_MPS = 2.0
    """Below this speed the filter holds vy = 0 (slip angles are undefined at standstill)."""
    DIFF_STEP = (1e-4, 1e-5)
    """Central-difference steps for the Jacobians (vy m/s, r rad/s)."""
    WHEEL_FILTER_S = 0.03
    """Time constant of the wheel speeds' low-pass (the encoders' noise is 0.5 rad/s)."""

    def __init__(self, context: EstimatorContext, inputs=None):
        """``inputs``: the class's, or those without ``sensor_mu`` (the filter then assumes mu 1)."""
        super().__init__(context)
        full = LATERAL_INPUTS + (WHEEL_SPEEDS if self.combined_slip else ())
        self.inputs = tuple(inputs) if inputs is not None else full
        check_inputs(self.name, self.inputs, self.oracle)
        if [c for c in self.inputs if c != "sensor_mu"] != [c for c in full if c != "sensor_mu"]:
            raise TypeError(f"estimator {self.name!r}: inputs {self.inputs} are not {full}, "
                            "with or without sensor_mu")
        self._has_mu = "sensor_mu" in self.inputs
        p = context.params
        load = p.static_load_n
        self._car = np.array([p.mass_kg, p.yaw_inertia_kgm2, p.cg_to_front_axle_m,
                              p.cg_to_rear_axle_m, p.cg_height_m, load[FRONT].mean(),
                              load[~FRONT].mean(), p.wheel_radius_m])
        self._step, self._model_at = ekf_step_for(tyres.get(p.tyre_model))
        self._tyre = tuple(float(v) for v in p.tyre)
        self._dt = context.control_dt_s
        self._wheel_gain = 1.0 - np.exp(-self._dt / self.WHEEL_FILTER_S)
        self._q = np.square(np.array(self.PROCESS_SIGMA, dtype=float) * self._dt)
        self._rm = np.square(np.array(self.MEASUREMENT_SIGMA, dtype=float))
        self._set_tyre_network(np.zeros((0, 5)), np.zeros((2, 1)), np.zeros(4), np.zeros(4), 1.0)
        self._out = np.zeros(1)
        self.reset()

    def _set_tyre_network(self, a1, a2, lo, hi, friction) -> None:
        """A learned tyre for the compiled model (none, the tyre law: a1 without rows);
        ``friction``: its force unit without the mu feature (``_single_track``)."""
        self._net = (np.ascontiguousarray(a1), np.ascontiguousarray(a2),
                     np.ascontiguousarray(lo), np.ascontiguousarray(hi), float(friction))

    def reset(self) -> None:
        self._x = np.zeros(2)
        self._p = np.diag([0.1, 0.01])
        self._omega = None  # filtered wheel speeds, from the first reading

    def signals(self, x: np.ndarray):
        """(delta, vx, ax, ay, r, mu, omega_front, omega_rear) from one input row; advances
        the wheel speeds' low-pass."""
        v = x.tolist()
        if self._has_mu:
            delta, vx, ax, ay, r, mu = v[:6]
            rest = v[6:]
        else:
            (delta, vx, ax, ay, r), mu = v[:5], 1.0
            rest = v[5:]
        if not self.combined_slip:
            return delta, vx, ax, ay, r, mu, 0.0, 0.0
        if self._omega is None:
            self._omega = rest
        else:
            k = self._wheel_gain
            self._omega = [w + k * (z - w) for w, z in zip(self._omega, rest)]
        w = self._omega
        return delta, vx, ax, ay, r, mu, 0.5 * (w[0] + w[1]), 0.5 * (w[2] + w[3])

    def model(self, vy, r, signals) -> np.ndarray:
        """(vy', r', ay) of the filter's model at states (vy, r) (arrays) and per-row signals
        (an array (n, 8) of ``signals`` tuples), shape (n, 3)."""
        s = np.asarray(signals, dtype=np.float64)
        mu = np.clip(s[:, 5], 0.1, 2.0)
        return self._model_at(np.asarray(vy, float), np.asarray(r, float), s[:, 0], s[:, 1],
                              s[:, 2], mu, s[:, 6], s[:, 7], self.combined_slip, self._car,
                              self._tyre, *self._net, self._has_mu)

    def step(self, x: np.ndarray) -> np.ndarray:
        delta, vx, ax, ay_meas, r_meas, mu, omega_f, omega_r = self.signals(x)
        if vx < self.MIN_SPEED_MPS:
            self._x[:] = 0.0
            self._out[0] = 0.0
            return self._out
        self._step(self._x, self._p, delta, vx, ax, ay_meas, r_meas, min(max(mu, 0.1), 2.0),
                   omega_f, omega_r, self.combined_slip, self._car, self._tyre, self._q,
                   self._rm, self._dt, self.DIFF_STEP[0], self.DIFF_STEP[1], *self._net,
                   self._has_mu)
        self._out[0] = math.atan2(self._x[0], vx)  # numpy's scalar arctan2 is this libm call
        return self._out


@register
class CombinedSlipEKF(SingleTrackEKF):
    name = "ekf-combined"
    description = ("the ekf with each axle's slip ratio from the wheel speeds (combined slip "
                   "on the tyre law's friction ellipse)")
    inputs = LATERAL_INPUTS + WHEEL_SPEEDS
    combined_slip = True
