"""The NARMA-L2 law's per-tick pass, compiled (``mjslip.controllers.narma_l2``).

The folded network (``NarmaL2._fold``: w1 (n_inputs, 2 hidden), the f network's columns
first, and ``vec`` = [b1 (2 hidden), wf2, wg2 (hidden each), bf2, bg2, f_off, f_scale,
g_scale, g_in_f, sign, ylo, yhi, ulo, uhi], G_MIN before bf2) on B loops' histories, every sum in index order.
It replaced about 15 numpy calls per law and tick (13-15 us) with one call (2-4 us); it
agrees with that numpy form to 1e-14 relative on the shipped models.
"""

from __future__ import annotations

import math

import numpy as np

from mjslip.learning.sample import clip as _clip
from mjslip.vehicle.native import njit

# vec's tail after [b1 (2h), wf2 (h), wg2 (h)]: the indices from its end (``NarmaL2._fold``).
_G_MIN, _BF2, _BG2, _F_OFF, _F_SCALE, _G_SCALE, _G_IN_F, _SIGN, _YLO, _YHI, _ULO, _UHI = range(-12, 0)


@njit
def _f_g_row(y_hist, u_hist, w, b, w1, vec):
    """f and g in plant units of loop b: the folded network (``NarmaL2._fold``) with every
    sum in index order; softplus(x) = max(x, 0) + log1p(exp(-|x|)), numpy's logaddexp(x, 0)."""
    n_in, h2 = w1.shape
    h = h2 // 2
    n_y, n_u = y_hist.shape[1], u_hist.shape[1]
    ylo, yhi = vec[len(vec) + _YLO], vec[len(vec) + _YHI]
    f_out, g_raw = 0.0, 0.0
    for j in range(h2):
        z = 0.0
        for i in range(n_y):
            z += _clip(y_hist[b, i], ylo, yhi) * w1[i, j]
        for i in range(n_u):
            z += u_hist[b, i] * w1[n_y + i, j]
        for i in range(n_in - n_y - n_u):
            z += w[b, i] * w1[n_y + n_u + i, j]
        t = math.tanh(z + vec[j])
        if j < h:
            f_out += t * vec[h2 + j]
        else:
            g_raw += t * vec[h2 + j]
    n = len(vec)
    g_raw += vec[n + _BG2]
    softplus = max(g_raw, 0.0) + math.log1p(math.exp(-abs(g_raw)))
    g = vec[n + _SIGN] * (vec[n + _G_MIN] + softplus)
    f = vec[n + _F_OFF] + ((f_out + vec[n + _BF2]) - g * vec[n + _G_IN_F]) * vec[n + _F_SCALE]
    return f, g * vec[n + _G_SCALE]


@njit
def f_g_rows(y_hist, u_hist, w, w1, vec, f_out, g_out):
    for b in range(y_hist.shape[0]):
        f_out[b], g_out[b] = _f_g_row(y_hist, u_hist, w, b, w1, vec)


@njit
def _law(f, g, r, vec):
    n = len(vec)
    return _clip((r - f) / g, vec[n + _ULO], vec[n + _UHI])


@njit
def control_rows(y_hist, u_hist, w, r, w1, vec):
    """The law u = (r - f) / g saturated to u_limits, per loop, for one reference r."""
    out = np.empty(y_hist.shape[0])
    for b in range(y_hist.shape[0]):
        f, g = _f_g_row(y_hist, u_hist, w, b, w1, vec)
        out[b] = _law(f, g, r, vec)
    return out


@njit
def control_rows_to(y_hist, u_hist, w, r, w1, vec):
    """``control_rows`` with one reference per loop, r (B,)."""
    out = np.empty(y_hist.shape[0])
    for b in range(y_hist.shape[0]):
        f, g = _f_g_row(y_hist, u_hist, w, b, w1, vec)
        out[b] = _law(f, g, r[b], vec)
    return out


@njit
def wheel_law_rows(y_hist, u_hist, w, w1, vec, target_v, share, error, grip, applied, sign,
                   step_grip, fall_grip, release_grip, f_out, g_out, torque_out):
    """The slip loops' law (``narma_car.WheelLaw.torque_nm``) on B wheels after its error
    update, in one call: the model's f and g (into f_out, g_out) and each wheel's torque
    magnitude for the coming tick (torque_out): u = (y + share (r v - y) - f - e) / g within
    u_limits, times ``sign`` R Fz_hat (grip), within ``fall_grip`` below and ``step_grip``
    above the applied torque; a wheel whose slip velocity is outside y_limits asks for none,
    within ``release_grip`` below, and its error e is zeroed (in place)."""
    n = len(vec)
    ylo, yhi, ulo, uhi = vec[n + _YLO], vec[n + _YHI], vec[n + _ULO], vec[n + _UHI]
    last = y_hist.shape[1] - 1
    for b in range(y_hist.shape[0]):
        f, g = _f_g_row(y_hist, u_hist, w, b, w1, vec)
        f_out[b], g_out[b] = f, g
        y = y_hist[b, last]
        reference = y + share * (target_v[b] - y)
        torque = sign * _clip((reference - f - error[b]) / g, ulo, uhi) * grip[b]
        fall = fall_grip
        if y < ylo or y > yhi:  # deep past the peak: let off (``WheelLaw``)
            error[b] = 0.0
            torque = 0.0
            fall = release_grip
        torque_out[b] = _clip(torque, applied[b] - fall * grip[b],
                              applied[b] + step_grip * grip[b])
