"""Transient tyre forces with a bounded carcass deflection (first-order tyre dynamics).

One direction (longitudinal or lateral) of the contact patch is a carcass
spring c (N/m) and damper d (N s/m) in series with the road contact, whose
steady-state force law is F_s(kappa). Following Rill's first-order tyre
dynamics (TMeasy: G. Rill, "First order tire dynamics", III European
Conference on Computational Mechanics, 2006; G. Rill and A. A. Castro, Road
Vehicle Dynamics, 2nd ed., 2020, section 3.10), the law is linearised with
its *secant* (global derivative) f = F_s(kappa_s) / kappa_s at the
kinematic slip kappa_s = -v_s / v* (v_s the slip velocity of the wheel
against the road, v* = |vx| + v_N a reference speed that never vanishes),
and the deflection x obeys

    c x + d x' = f (-(v_s + x') / v*)   =>   (d + f / v*) x' = -c x - f v_s / v*

so that

- in steady state c x = f kappa_s = F_s(kappa_s): the force is exactly the
  steady-state law, and the deflection is bounded by F_max / c (a few mm),
  however long the tyre slides (an integrated slip state is not);
- in the linear range (f = C the slip stiffness) the time constant is
  (C / c) / v* + d / c: the relaxation length sigma = C / c of Pacejka's
  first-order model, shortening as the tyre saturates (f < C), as measured
  relaxation lengths do (Pacejka, Tire and Vehicle Dynamics, 3rd ed., 7.2);
- at standstill (v* -> v_N) x' -> -v_s: the carcass is a spring with
  stiffness c (and damper d) between rim and road, so a braked car at rest
  settles on its tyres instead of creeping.

The step is the exact solution over dt with the coefficients held (stable
for any dt); the force is c x + d x' with x' the step's mean rate. The
tyre model then limits |F| to its friction circle.
"""

from __future__ import annotations

import numpy as np

from mjslip.vehicle.native import njit

REFERENCE_SPEED_FLOOR_MPS = 0.01
"""v_N: keeps v* = |vx| + v_N above zero at standstill (TMeasy's fictitious velocity)."""


@njit
def deflection_step(x_m, slip_velocity_mps, ref_speed_mps, secant_n, stiffness_n_per_m,
                    damping_n_s_per_m, dt_s):
    """Advance the deflection over dt; return (x_new, force).

    slip_velocity: v_s (longitudinal: vx - omega R; lateral: vy), m/s;
    ref_speed: v* > 0, m/s; secant: f = F_s / kappa_s > 0 (N per unit slip);
    stiffness c and damping d of the carcass in this direction.
    """
    k = secant_n / ref_speed_mps  # N s/m: the road's "damper" through the slip law
    # Nothing holds the carcass (no load, no damper): it relaxes within the step.
    rate = stiffness_n_per_m / np.maximum(damping_n_s_per_m + k, 1e-12)  # 1/s
    target = -k * slip_velocity_mps / stiffness_n_per_m  # steady deflection, m
    x_new = target + (x_m - target) * np.exp(-rate * dt_s)
    mean_rate = (x_new - x_m) / dt_s
    return x_new, stiffness_n_per_m * x_new + damping_n_s_per_m * mean_rate

