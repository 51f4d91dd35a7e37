"""Tyre model ``pac2002``: Pacejka's Magic Formula (PAC2002) with combined slip, and bounded
first-order transients.

The steady-state law is the PAC2002 Magic Formula (Pacejka, Tire and Vehicle
Dynamics; MSC Adams/Tire "PAC2002") as the CommonRoad vehicle models use it
(Althoff and Wuersching, "CommonRoad: Vehicle Models", 2020, section "Tire
formulas"): zero camber, no turn slip, load increments neglected (dfz = 0,
so every coefficient applies at the actual load and the slip stiffnesses
are proportional to Fz), and the road's friction coefficient as the
friction scaling factor (lambda_mu = road mu, so mu 1.0 gives the tyre's
nominal friction). With kappa the slip ratio (ISO, > 0 driving) and
a = tan(alpha) (ISO 8855: > 0 gives a force to the left):

    pure:      F0 = D sin(C atan(B s - E (B s - atan(B s)))),  B = K / (C D)
               Fx0: s = kappa, C = p_cx1, D = p_dx1 mu Fz, E = p_ex1, K = p_kx1 Fz
               Fy0: s = a,     C = p_cy1, D = p_dy1 mu Fz, E = p_ey1, K = |p_ky1| Fz
    combined:  Fx = G_xa Fx0,  Fy = G_yk Fy0, with the PAC2002 weighting functions
               G_xa = cos(C_xa atan(B_xa a_S - E_xa(...))) / cos(C_xa atan(B_xa S_Hxa - ...)),
               B_xa = r_bx1 cos(atan(r_bx2 kappa)), C_xa = r_cx1, E_xa = r_ex1,
               a_S = -a + S_Hxa, S_Hxa = r_hx1 (alpha in the Adams sign, -alpha ISO), and
               G_yk alike with r_by1, r_by2, r_by3 (on -alpha), r_cy1, r_ey1, S_Hyk = r_hy1;
               a weight that the formula would make negative (beyond ~30 deg of
               slip angle under drive) is held at 0.

Left out, and why: the shifts S_Hx, S_Vx, S_Hy, S_Vy and the kappa-induced
side force S_Vyk (the set's p_hx1, p_vx1, p_hy1, p_vy1, r_vy*). At zero
camber CommonRoad multiplies the lateral ones by sgn(camber) = 0; all of them
are ply-steer and conicity effects that mirror between a car's left and
right tyres, and the set gives one side only; applied to all four tyres
they would make the symmetric car pull to one side. So this is a symmetric
tyre: no force without slip, odd in each slip.

Transients: Rill's first-order dynamics (``mjslip.vehicle.tyres.transient``)
with carcass stiffnesses K / sigma (sigma the relaxation lengths) and the
law's secants, as in ``normalised-mf``. Forces are limited to the friction
ellipse of the peak coefficients, (Fx / (mu_x Fz))^2 + (Fy / (mu_y Fz))^2 <= 1.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mjslip.vehicle import tyres
from mjslip.vehicle.native import njit
from mjslip.vehicle.tyres._parameters import PAC2002
from mjslip.vehicle.tyres.normalised_mf import _where, rolling_resistance_moment
from mjslip.vehicle.tyres.transient import REFERENCE_SPEED_FLOOR_MPS, deflection_step


class Pac2002Params(NamedTuple):
    """The PAC2002 coefficients used (dimensionless unless named), and the transients'."""

    p_cx1: float
    p_dx1: float
    p_ex1: float
    p_kx1: float
    p_cy1: float
    p_dy1: float
    p_ey1: float
    p_ky1: float
    r_bx1: float
    r_bx2: float
    r_cx1: float
    r_ex1: float
    r_hx1: float
    r_by1: float
    r_by2: float
    r_by3: float
    r_cy1: float
    r_ey1: float
    r_hy1: float
    relaxation_length_longitudinal_m: float
    relaxation_length_lateral_m: float
    low_speed_damping_n_s_per_m: float
    low_speed_blend_mps: float
    rolling_resistance: float


@njit
def magic_formula(s, b, c, d, e):
    """D sin(C atan(B s - E (B s - atan(B s))))."""
    bs = b * s
    return d * np.sin(c * np.arctan(bs - e * (bs - np.arctan(bs))))


@njit
def _weight(x, shift, b, c, e):
    """A PAC2002 combined-slip weight cos(C atan(B x - E(...))) / (the same at the shift), >= 0."""
    def angle(v):
        bv = b * v
        return c * np.arctan(bv - e * (bv - np.arctan(bv)))
    return np.maximum(np.cos(angle(x + shift)) / np.cos(angle(shift)), 0.0)


@njit
def _pure(kappa, tan_alpha, fz_n, mu, p):
    """(Fx0, Fy0, Kx, Ky): the pure-slip forces and slip stiffnesses, N."""
    fz = np.maximum(fz_n, 0.0)
    dx = np.maximum(p.p_dx1 * mu * fz, 1e-9)
    dy = np.maximum(p.p_dy1 * mu * fz, 1e-9)
    kx = p.p_kx1 * fz
    ky = np.abs(p.p_ky1) * fz
    fx0 = magic_formula(kappa, kx / (p.p_cx1 * dx), p.p_cx1, dx, p.p_ex1)
    fy0 = magic_formula(tan_alpha, ky / (p.p_cy1 * dy), p.p_cy1, dy, p.p_ey1)
    return fx0 * (fz > 0), fy0 * (fz > 0), kx, ky


@njit
def _weights(kappa, tan_alpha, p):
    """(G_xa, G_yk): the combined-slip weights (alpha in the Adams sign: -alpha ISO)."""
    alpha_adams = -np.arctan(tan_alpha)
    g_xa = _weight(alpha_adams, p.r_hx1, p.r_bx1 * np.cos(np.arctan(p.r_bx2 * kappa)),
                   p.r_cx1, p.r_ex1)
    g_yk = _weight(kappa, p.r_hy1, p.r_by1 * np.cos(np.arctan(p.r_by2 * (alpha_adams - p.r_by3))),
                   p.r_cy1, p.r_ey1)
    return g_xa, g_yk


@njit
def forces(kappa, tan_alpha, fz_n, mu, fz0_n, p: Pac2002Params):
    """The contract's steady-state law (Fx, Fy) at slip (kappa, tan alpha), N (fz0 unused)."""
    fx0, fy0, _, _ = _pure(kappa, tan_alpha, fz_n, mu, p)
    g_xa, g_yk = _weights(kappa, tan_alpha, p)
    return g_xa * fx0, g_yk * fy0


@njit
def _secants(kappa, tan_alpha, fz_n, mu, p):
    """(Fx / kappa, Fy / tan alpha) of the combined law, the slopes where a slip is zero."""
    fx0, fy0, kx, ky = _pure(kappa, tan_alpha, fz_n, mu, p)
    g_xa, g_yk = _weights(kappa, tan_alpha, p)
    tiny_x = np.abs(kappa) < 1e-9
    tiny_y = np.abs(tan_alpha) < 1e-9
    fx_secant = _where(tiny_x, kx * g_xa, g_xa * fx0 / _where(tiny_x, 1.0, kappa))
    fy_secant = _where(tiny_y, ky * g_yk, g_yk * fy0 / _where(tiny_y, 1.0, tan_alpha))
    return np.maximum(fx_secant, 0.0), np.maximum(fy_secant, 0.0), kx, ky


@njit
def step(state, vx_mps, vy_mps, omega_radps, fz_n, mu, fz0_n, radius_m, p: Pac2002Params, dt_s):
    """The contract's transient step: state = (u, v) carcass deflections, advanced in place."""
    v_ref = np.abs(vx_mps) + REFERENCE_SPEED_FLOOR_MPS
    slip_x = vx_mps - omega_radps * radius_m
    fx_secant, fy_secant, kx, ky = _secants(-slip_x / v_ref, -vy_mps / v_ref, fz_n, mu, p)
    loaded = fz_n > 0
    carcass_x = np.maximum(kx / p.relaxation_length_longitudinal_m, 1e-6)
    carcass_y = np.maximum(ky / p.relaxation_length_lateral_m, 1e-6)
    fade = np.maximum(0.0, 1.0 - np.abs(vx_mps) / p.low_speed_blend_mps)
    damping = p.low_speed_damping_n_s_per_m * fade * loaded
    u, fx = deflection_step(state[0], slip_x, v_ref, fx_secant, carcass_x, damping, dt_s)
    v, fy = deflection_step(state[1], vy_mps, v_ref, fy_secant, carcass_y, damping, dt_s)
    # The friction ellipse of the peak coefficients bounds the dynamic force.
    fz = np.maximum(fz_n, 0.0)
    ellipse = np.hypot(fx / np.maximum(p.p_dx1 * mu * fz, 1e-9),
                       fy / np.maximum(p.p_dy1 * mu * fz, 1e-9))
    over = ellipse > 1.0
    clip = _where(over, 1.0 / _where(over, ellipse, 1.0), 1.0)
    state[0] = _where(loaded, u, 0.0)
    state[1] = _where(loaded, v, 0.0)
    return (fx * clip * loaded, fy * clip * loaded,
            rolling_resistance_moment(omega_radps, fz_n, radius_m, p.rolling_resistance))


MODEL = tyres.register(tyres.TyreModel(
    name="pac2002",
    description="PAC2002 Magic Formula (CommonRoad's use: zero camber, dfz = 0), combined slip "
                "by the PAC2002 weights, friction scaled by road mu, bounded transients",
    params_type=Pac2002Params,
    parameters=PAC2002,
    state_names=("u_m", "v_m"),
    step=step,
    forces=forces,
))
