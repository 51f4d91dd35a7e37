"""The compiled core of the single-track filters (``ekf``, ``ekf-combined``, ``ekf-nn``).

One numba function per tyre model (a closure over its ``forces``, cached
on disk like the physics loop): the single-track model at five points
(the state and +-h in each coordinate, for the central-difference
Jacobians), its tyres either the tyre law or a learned network, then the
EKF's predict and update on the 2x2 matrices written out. One tick costs a few
microseconds instead of the ~100 of the same algebra in numpy calls. The
equations are in ``estimators/ekf.py``'s docstring.

``car`` packs the car: [m, Iz, a, b, h, Fz0 front, Fz0 rear (per tyre),
wheel radius]. A learned tyre arrives folded (``MLP.folded``): features
[tan alpha, Fz / Fz0 (, mu)] clipped to [lo, hi], hidden ``tanh(A1 [x;
1])``, output ``A2 [t; 1]`` = Fy / (Fz m), the force in units of m = ``friction`` times
the friction estimate mu (with the mu feature; without it, ``friction`` alone), held within
[-1, 1]: a learned tyre never gives more than m Fz, by construction (``friction``: the
largest ratio its training data showed); ``a1`` with zero rows means the tyre law.
"""

from __future__ import annotations

import numpy as np

from mjslip.constants import GRAVITY_MPS2
from mjslip.vehicle.native import njit

_STEPS = {}


def ekf_step_for(model):
    """The compiled EKF step for a tyre model (``mjslip.vehicle.tyres``), built once."""
    if model.name in _STEPS:
        return _STEPS[model.name]
    forces = model.forces
    params_type = model.params_type
    g = GRAVITY_MPS2

    @njit(identity=f"{__name__}.{model.name}.network_force")
    def network_force(tan_alpha, load, mu, a1, a2, lo, hi, has_mu, feat, hidden):
        """The learned Fy / Fz at one point, features clipped to [lo, hi]."""
        n_hidden = a1.shape[0]
        feat[0], feat[1] = tan_alpha, load
        n_in = 2
        if has_mu:
            feat[2] = mu
            n_in = 3
        for i in range(n_in):
            feat[i] = min(max(feat[i], lo[i]), hi[i])
        fy = a2[0, n_hidden]
        for j in range(n_hidden):
            z = a1[j, n_in]
            for i in range(n_in):
                z += a1[j, i] * feat[i]
            fy += a2[0, j] * np.tanh(z)
        return fy

    @njit(identity=f"{__name__}.{model.name}.tyre_forces")
    def tyre_forces(kappa, tan_alpha, fz, mu, fz0, tyre, a1, a2, lo, hi, friction, has_mu,
                    feat, hidden):
        """(Fx, Fy) of one tyre: the tyre law, or the learned lateral one when a1 has rows.

        The learned tyre is the network's odd part, (N(alpha) - N(-alpha)) / 2: exactly no
        force without slip, and a tyre's mirror symmetry by construction; held within the
        friction (module doc).
        """
        if a1.shape[0] == 0:
            return forces(kappa, tan_alpha, fz, mu, fz0, tyre)
        load = fz / fz0
        fy1 = network_force(tan_alpha, load, mu, a1, a2, lo, hi, has_mu, feat, hidden)
        fy2 = network_force(-tan_alpha, load, mu, a1, a2, lo, hi, has_mu, feat, hidden)
        ratio = min(max(0.5 * (fy1 - fy2), -1.0), 1.0)
        return 0.0, ratio * friction * (mu if has_mu else 1.0) * fz

    @njit(identity=f"{__name__}.{model.name}.single_track")
    def single_track(vy, r, delta, vx, ax, mu, omega_f, omega_r, combined, car, tyre,
                     a1, a2, lo, hi, friction, has_mu, feat, hidden):
        m, iz, a, b, h, fz0_f, fz0_r, radius = (car[0], car[1], car[2], car[3], car[4],
                                                car[5], car[6], car[7])
        cos_d, sin_d = np.cos(delta), np.sin(delta)
        vy_f = vy + a * r
        vx_wheel = vx * cos_d + vy_f * sin_d
        tan_f = -(vy_f * cos_d - vx * sin_d) / vx_wheel
        tan_r = -(vy - b * r) / vx
        transfer = m * ax * h / (a + b)
        fz_f = 0.5 * max(m * g * b / (a + b) - transfer, 0.0)
        fz_r = 0.5 * max(m * g * a / (a + b) + transfer, 0.0)
        kappa_f, kappa_r = 0.0, 0.0
        if combined:
            kappa_f = (omega_f * radius - vx_wheel) / max(vx_wheel, 0.5)
            kappa_r = (omega_r * radius - vx) / vx
        fxf, fyf = tyre_forces(kappa_f, tan_f, fz_f, mu, fz0_f, tyre, a1, a2, lo, hi,
                               friction, has_mu, feat, hidden)
        _, fyr = tyre_forces(kappa_r, tan_r, fz_r, mu, fz0_r, tyre, a1, a2, lo, hi, friction,
                             has_mu, feat, hidden)
        front = 2.0 * (fyf * cos_d + fxf * sin_d)
        rear = 2.0 * fyr
        ay = (front + rear) / m
        return ay - r * vx, (a * front - b * rear) / iz, ay

    @njit(identity=f"{__name__}.{model.name}.ekf_step")
    def ekf_step(x, p, delta, vx, ax, ay_meas, r_meas, mu, omega_f, omega_r, combined, car,
                 tyre_fields, q, rm, dt, hv, hr, a1, a2, lo, hi, friction, has_mu):
        tyre = params_type(*tyre_fields)
        feat = np.empty(5)
        hidden = np.empty(max(a1.shape[0], 1))
        vy, r = x[0], x[1]
        args = (car, tyre, a1, a2, lo, hi, friction, has_mu, feat, hidden)
        f0, g0, ay0 = single_track(vy, r, delta, vx, ax, mu, omega_f, omega_r, combined, *args)
        f1, g1, ay1 = single_track(vy + hv, r, delta, vx, ax, mu, omega_f, omega_r, combined,
                                   *args)
        f2, g2, ay2 = single_track(vy - hv, r, delta, vx, ax, mu, omega_f, omega_r, combined,
                                   *args)
        f3, g3, ay3 = single_track(vy, r + hr, delta, vx, ax, mu, omega_f, omega_r, combined,
                                   *args)
        f4, g4, ay4 = single_track(vy, r - hr, delta, vx, ax, mu, omega_f, omega_r, combined,
                                   *args)
        # F = I + dt df/dx
        f00 = 1.0 + dt * (f1 - f2) / (2 * hv)
        f01 = dt * (f3 - f4) / (2 * hr)
        f10 = dt * (g1 - g2) / (2 * hv)
        f11 = 1.0 + dt * (g3 - g4) / (2 * hr)
        xp0, xp1 = vy + dt * f0, r + dt * g0
        p00, p01, p10, p11 = p[0, 0], p[0, 1], p[1, 0], p[1, 1]
        # P- = F P F^T + Q
        t00, t01 = f00 * p00 + f01 * p10, f00 * p01 + f01 * p11
        t10, t11 = f10 * p00 + f11 * p10, f10 * p01 + f11 * p11
        pp00 = t00 * f00 + t01 * f01 + q[0]
        pp01 = t00 * f10 + t01 * f11
        pp10 = t10 * f00 + t11 * f01
        pp11 = t10 * f10 + t11 * f11 + q[1]
        # H = [[d ay/d vy, d ay/d r], [0, 1]]
        h00, h01 = (ay1 - ay2) / (2 * hv), (ay3 - ay4) / (2 * hr)
        e0 = ay_meas - (ay0 + h00 * (xp0 - vy) + h01 * (xp1 - r))
        e1 = r_meas - xp1
        # S = H P- H^T + R; K = P- H^T S^-1
        ph00, ph01 = pp00 * h00 + pp01 * h01, pp01
        ph10, ph11 = pp10 * h00 + pp11 * h01, pp11
        s00 = h00 * ph00 + h01 * ph10 + rm[0]
        s01 = h00 * ph01 + h01 * ph11
        s10 = ph10
        s11 = ph11 + rm[1]
        det = s00 * s11 - s01 * s10
        i00, i01, i10, i11 = s11 / det, -s01 / det, -s10 / det, s00 / det
        k00, k01 = ph00 * i00 + ph01 * i10, ph00 * i01 + ph01 * i11
        k10, k11 = ph10 * i00 + ph11 * i10, ph10 * i01 + ph11 * i11
        x[0] = xp0 + k00 * e0 + k01 * e1
        x[1] = xp1 + k10 * e0 + k11 * e1
        # P = (I - K H) P-
        m00, m01 = 1.0 - k00 * h00, -(k00 * h01 + k01)
        m10, m11 = -k10 * h00, 1.0 - (k10 * h01 + k11)
        p[0, 0] = m00 * pp00 + m01 * pp10
        p[0, 1] = m00 * pp01 + m01 * pp11
        p[1, 0] = m10 * pp00 + m11 * pp10
        p[1, 1] = m10 * pp01 + m11 * pp11

    @njit(identity=f"{__name__}.{model.name}.model_at")
    def model_at(vy, r, delta, vx, ax, mu, omega_f, omega_r, combined, car, tyre_fields,
                 a1, a2, lo, hi, friction, has_mu):
        """(vy', r', ay) at arrays of states."""
        tyre = params_type(*tyre_fields)
        feat = np.empty(5)
        hidden = np.empty(max(a1.shape[0], 1))
        n = vy.shape[0]
        out = np.empty((n, 3))
        for k in range(n):
            out[k, 0], out[k, 1], out[k, 2] = single_track(
                vy[k], r[k], delta[k], vx[k], ax[k], mu[k], omega_f[k], omega_r[k], combined,
                car, tyre, a1, a2, lo, hi, friction, has_mu, feat, hidden)
        return out

    _STEPS[model.name] = (ekf_step, model_at)
    return _STEPS[model.name]
