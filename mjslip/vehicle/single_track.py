"""The motion a path asks of the car: a single-track model driven along the path, giving the
planned yaw and the steering angle that realises it (the path follower's feedforward).

The centre of mass follows the path at the car's speed v, so its course angle chi(s) is the
path's heading and the total lateral force is m v^2 kappa(s). What is left free is the yaw
psi (the sideslip beta = chi - psi); the rear axle's force follows from its slip angle
alpha_r = -(beta - b r / v), the front axle supplies the rest, and

    I r' = a F_f - b F_r,   F_f = m v^2 kappa - F_r(alpha_r),   psi' = r,

integrated once per control tick (semi-implicit Euler) alongside the car. The steer that
makes the front axle deliver F_f is delta = F_f^-1(F_f) + beta + a r / v. Each axle's
force against slip angle is the car's own tyre law at the static axle load on the road's
friction (two tyres, pure side slip, no load transfer): linear for small slip, saturating
at mu F_z. A demand beyond an axle's peak is held at the peak's slip angle.

In a quick weave the yaw lags the path and beta follows the lateral force, not the
steady-state beta = (b - m a v^2 / (C_r l)) kappa (the opposite sign at 60 km/h in an 18 m
slalom); a heading reference from the steady formula fought the driver by about 7 deg.
"""

from __future__ import annotations

import numpy as np

from mjslip.vehicle import tyres
from mjslip.vehicle.params import VehicleParams

SLIP_TABLE_RAD = np.linspace(0.0, 0.35, 351)
BETA_LIMIT_RAD = 0.3
"""The model is held within this sideslip: past it the planned motion is not drivable."""


class AxleCurve:
    """One axle's lateral force against slip angle (odd), and its inverse up to the peak."""

    def __init__(self, params: VehicleParams, wheels: slice, mu: float):
        model = tyres.get(params.tyre_model)
        fz0 = params.static_load_n[wheels]
        force = sum(np.asarray(model.forces(np.zeros_like(SLIP_TABLE_RAD),
                                            np.tan(SLIP_TABLE_RAD), np.full_like(
                                                SLIP_TABLE_RAD, f), mu, f, params.tyre)[1])
                    for f in fz0)
        peak = int(np.argmax(force))
        self.slip = SLIP_TABLE_RAD[:peak + 1]
        self.force = np.maximum.accumulate(force[:peak + 1])
        self.peak_n = float(self.force[-1])

    def __call__(self, alpha: float) -> float:
        return float(np.sign(alpha) * np.interp(abs(alpha), self.slip, self.force))

    def inverse(self, force: float) -> float:
        return float(np.sign(force) * np.interp(abs(force), self.force, self.slip))


class PlannedMotion:
    def __init__(self, params: VehicleParams, mu: float, dt_s: float):
        s = params.summary()
        self.m, self.iz = s["mass_kg"], s["yaw_inertia_kgm2"]
        self.a, self.b = s["cg_to_front_axle_m"], s["cg_to_rear_axle_m"]
        self.front = AxleCurve(params, slice(0, 2), mu)
        self.rear = AxleCurve(params, slice(2, 4), mu)
        self.dt = dt_s
        self.reset(0.0)

    def reset(self, yaw_rad: float, yaw_rate_radps: float = 0.0) -> None:
        self.yaw_rad = yaw_rad
        self.yaw_rate_radps = yaw_rate_radps

    def steady_state(self, kappa_1pm: float, v_mps: float) -> tuple[float, float, float]:
        """(sideslip, yaw rate, steer) of steady cornering at curvature kappa and speed v:
        r = v kappa, the axle forces in the ratio that balances the yaw moment (a F_f = b F_r,
        F_f + F_r = m v^2 kappa), each axle's slip angle from its curve, and the sideslip and
        steer that give them (a demand beyond an axle's peak is held at the peak)."""
        v = max(v_mps, 1.0)
        lateral_n = self.m * v * v * kappa_1pm
        length = self.a + self.b
        f_front = float(np.clip(lateral_n * self.b / length, -self.front.peak_n,
                                self.front.peak_n))
        f_rear = float(np.clip(lateral_n * self.a / length, -self.rear.peak_n, self.rear.peak_n))
        r = v * kappa_1pm
        beta = self.b * r / v - self.rear.inverse(f_rear)
        steer = self.front.inverse(f_front) + beta + self.a * r / v
        return float(beta), float(r), float(steer)

    def reset_steady(self, chi_rad: float, kappa_1pm: float, v_mps: float) -> None:
        """Reset into steady cornering on course angle chi (``steady_state``)."""
        beta, r, _ = self.steady_state(kappa_1pm, v_mps)
        self.reset(chi_rad - beta, r)

    def step(self, chi_rad: float, kappa_1pm: float, v_mps: float) -> tuple[float, float]:
        """Advance one tick at course angle chi and curvature kappa; (planned yaw, steer)."""
        v = max(v_mps, 1.0)
        beta = np.arctan2(np.sin(chi_rad - self.yaw_rad), np.cos(chi_rad - self.yaw_rad))
        if abs(beta) > BETA_LIMIT_RAD:
            beta = BETA_LIMIT_RAD if beta > 0 else -BETA_LIMIT_RAD
            self.yaw_rad = chi_rad - beta
        r, yaw = self.yaw_rate_radps, self.yaw_rad
        f_rear = self.rear(-(beta - self.b * r / v))
        f_front = self.m * v * v * kappa_1pm - f_rear
        f_front = min(max(f_front, -self.front.peak_n), self.front.peak_n)
        self.yaw_rate_radps = r + self.dt * (self.a * f_front - self.b * f_rear) / self.iz
        self.yaw_rad += self.dt * self.yaw_rate_radps
        steer = self.front.inverse(f_front) + beta + self.a * r / v
        return yaw, float(steer)


def sideslip_along(x: np.ndarray, y: np.ndarray, speed_mps: float,
                   motion: PlannedMotion) -> np.ndarray:
    """beta (rad) of the planned motion at each point of the curve (x, y), driven at a constant
    speed from rest in yaw on its first heading (points about 5 cm apart: the integration
    step is their spacing over the speed)."""
    ds = np.hypot(np.diff(x), np.diff(y))
    chi = np.unwrap(np.arctan2(np.gradient(y), np.gradient(x)))
    kappa = np.gradient(chi) / np.maximum(np.gradient(np.concatenate([[0.0], np.cumsum(ds)])),
                                          1e-9)
    motion.reset(float(chi[0]))
    beta = np.zeros(len(x))
    dt = motion.dt
    for k in range(len(x)):
        motion.dt = float(ds[min(k, len(ds) - 1)] / speed_mps)
        yaw, _ = motion.step(float(chi[k]), float(kappa[k]), speed_mps)
        beta[k] = chi[k] - yaw
    motion.dt = dt
    return beta
