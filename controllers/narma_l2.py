"""NARMA-L2 control of a single-input single-output plant (Narendra and Mukhopadhyay; Hagan,
Demuth and De Jesus 2002), identified by the estimators' Levenberg-Marquardt.

The plant is identified in companion form, d samples ahead:

    y(k+d) = f(phi(k)) + g(phi(k)) u(k),
    phi(k) = [y(k) .. y(k-n_y+1), u(k-1) .. u(k-n_u), w(k)]

(newest first; a record's ``u[k]`` acts between ``y[k]`` and ``y[k+1]``; ``w`` are
``n_w`` measured exogenous signals that schedule the plant, e.g. a wheel's slip dynamics
scale with 1/vx, so the car loops pass the speed; none by default), and the control
law inverts it: u(k) = (r - f(phi(k))) / g(phi(k)) makes the model's y(k+d) the reference r,
saturated to ``u_limits``. On a plant whose input acts more through its past values than
through u(k) (a delay, an actuator's lag or rate limit) that inverse is unstable: the law
swings between its limits with growing amplitude (tried on the car's steering: d = 8, a
validation R of 0.9989, and the car oscillated off the course). ``held_input`` is the cure
for such plants: the extended-horizon form, y(k+d) identified for an input held over
k .. k+d-1, whose inverse is stable for a stable plant and a long enough d. f and g are two one-hidden-layer tanh networks of ``hidden`` units
on phi, trained together as one least-squares problem (the residual f + g u - y(k+d)) on
inputs and outputs normalised to [-1, 1] by ``u_limits``, ``y_limits`` and ``w_limits``. A
sample whose outputs (y(k-n_y+1) .. y(k+d)) leave ``y_limits`` is not used (the plant left
its range: Hagan's "stop when the output leaves its limits"); at run time the measured
outputs are clipped to the limits. ``fit`` takes one record or a list of records (each a
separate experiment: no regressor spans two). g is kept away
from zero by construction: g = s (g_min + softplus(net_g)), with its sign s fixed before
training from the partial correlation of y(k+d) with u(k) given phi (a plant whose output
does not move with u(k) d samples later cannot be controlled this way: ``fit`` refuses it,
naming d). Levenberg-
Marquardt with ``trainlm``'s defaults and early stopping on a 15 % validation split
(``mjslip.learning.lm``), on a Jacobian written out below, with the same bits on every
machine (``mjslip.reproducible``); the laws' per-tick pass (``control_batch``, ``f_g_batch``)
is one compiled call on the folded network, agreeing with the numpy form to rounding.

Defaults from seed 000's Table 1 where they apply to NARMA-L2: 6 hidden units, 2 delayed
plant outputs, 1 delayed controller output, plant input within +-5, output within +-3.1.
Its "6 training epochs" and the delayed reference inputs belong to the model-reference
controller of the same table and are not used (early stopping decides the epochs).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from mjslip.errors import UserError
from mjslip.learning import model_dir
from mjslip.learning.network import split_indices

SHIPPED_MODELS = Path(__file__).parent / "models"
"""The identified loops shipped with the package, ``narma-l2-VEHICLE/LOOP/`` per vehicle."""
G_MIN = 1e-3
"""Smallest |g| in normalised units (output range per input range)."""
KIND = "narma-l2"
MIN_PARTIAL_CORRELATION = 0.2
"""Below this partial correlation of y(k+d) with u(k) the record says u(k) does not act
(the default of ``min_partial``: a linear measure, so a strongly nonlinear plant whose input
acts only in part of its range, as a wheel's slip does, needs a lower one)."""


def vehicle_dir(vehicle: str, models: str | Path | None = None) -> Path:
    """A vehicle's identified loops, ``narma-l2-VEHICLE/`` in ``models`` (a directory of
    such folders, e.g. an experiment's own), or in ``SHIPPED_MODELS`` when None."""
    return Path(SHIPPED_MODELS if models is None else models) / f"narma-l2-{vehicle}"


def random_hold_inputs(n: int, u_limits: tuple[float, float], hold_steps=(5, 50),
                       rng: np.random.Generator | None = None) -> np.ndarray:
    """Identification input: levels uniform in ``u_limits``, each held for a random whole
    number of steps in ``hold_steps`` (inclusive), n samples."""
    lo, hi = _limits(u_limits, "u_limits")
    if n < 1 or hold_steps[0] < 1 or hold_steps[1] < hold_steps[0]:
        raise UserError(f"random_hold_inputs: n={n}, hold_steps={hold_steps}; allowed: n >= 1, "
                        "1 <= hold_steps[0] <= hold_steps[1]")
    rng = rng if rng is not None else np.random.default_rng(0)
    out, k = np.empty(n), 0
    while k < n:
        hold = int(rng.integers(hold_steps[0], hold_steps[1] + 1))
        out[k:k + hold] = rng.uniform(lo, hi)
        k += hold
    return out


def _limits(pair, name: str) -> tuple[float, float]:
    lo, hi = (float(v) for v in pair)
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise UserError(f"NarmaL2: {name}={tuple(pair)}; allowed: finite (lo, hi) with hi > lo")
    return lo, hi


@dataclasses.dataclass
class NarmaL2:
    n_y: int = 2
    n_u: int = 1
    hidden: int = 6
    d: int = 2
    u_limits: tuple[float, float] = (-5.0, 5.0)
    y_limits: tuple[float, float] = (-3.1, 3.1)
    seed: int = 0
    max_epochs: int = 300
    n_w: int = 0
    w_limits: tuple = ()
    min_partial: float = MIN_PARTIAL_CORRELATION
    stride: int = 1
    input_sign: float = 0.0
    """The sign of g when the physics knows it (+1 or -1); 0: from the data."""
    held_input: bool = False
    """Extended-horizon form (Ydstie 1984): identify y(k+d) for an input held constant over
    k .. k+d-1 (only such windows of the record are used), so that u(k) is the constant input
    that brings y(k+d) to r, applied for one tick and recomputed. See the module doc."""
    params: np.ndarray | None = None
    sign: float = 1.0
    record: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        for name, low in (("n_y", 1), ("n_u", 0), ("hidden", 1), ("d", 1), ("max_epochs", 1),
                          ("stride", 1)):
            value = getattr(self, name)
            if int(value) != value or value < low:
                raise UserError(f"NarmaL2: {name}={value!r}; allowed: an integer >= {low}")
        self.u_limits = _limits(self.u_limits, "u_limits")
        self.y_limits = _limits(self.y_limits, "y_limits")
        if int(self.n_w) != self.n_w or self.n_w < 0 or len(self.w_limits) != self.n_w:
            raise UserError(f"NarmaL2: n_w={self.n_w!r} with {len(self.w_limits)} w_limits; "
                            "allowed: an integer >= 0 and one (lo, hi) pair per exogenous input")
        self.w_limits = tuple(_limits(pair, "w_limits") for pair in self.w_limits)
        self._folded = None

    # --- normalisation and regressors ----------------------------------------------------
    def _nu(self, u):
        lo, hi = self.u_limits
        return 2.0 * (np.asarray(u, dtype=float) - lo) / (hi - lo) - 1.0

    def _ny(self, y):
        lo, hi = self.y_limits
        return 2.0 * (np.asarray(y, dtype=float) - lo) / (hi - lo) - 1.0

    def _y_of(self, yn):
        lo, hi = self.y_limits
        return lo + (np.asarray(yn) + 1.0) * (hi - lo) / 2.0

    def _nw(self, w):
        w = np.asarray(w, dtype=float)
        if not self.n_w:
            return w.reshape(w.shape[:-1] + (0,)) if w.ndim else np.zeros(0)
        lo = np.array([p[0] for p in self.w_limits])
        hi = np.array([p[1] for p in self.w_limits])
        return 2.0 * (w - lo) / (hi - lo) - 1.0

    @property
    def n_inputs(self) -> int:
        return self.n_y + self.n_u + self.n_w

    def regressors(self, u, y, w=None):
        """(phi (N, n_inputs), u(k) (N,), y(k+d) (N,)) of one record or a list of records,
        normalised; samples whose outputs leave ``y_limits`` are left out."""
        if isinstance(u, (list, tuple)):
            ws = w if w is not None else [None] * len(u)
            if not (len(u) == len(y) == len(ws)) or not u:
                raise UserError("NarmaL2.fit: u, y (and w) must be lists of one length")
            parts = [self._record_regressors(*rec) for rec in zip(u, y, ws)]
            phi, uk, target = (np.concatenate(a) for a in zip(*parts))
        else:
            phi, uk, target = self._record_regressors(u, y, w)
        if len(uk) < 10 * (self.n_inputs + 2) * self.hidden:
            raise UserError(f"NarmaL2.fit: {len(uk)} usable samples for {self.hidden} hidden "
                            "units; allowed: at least 10 per parameter (a longer record)")
        return phi, uk, target

    def _record_regressors(self, u, y, w):
        u, y = np.asarray(u, dtype=float), np.asarray(y, dtype=float)
        if u.ndim != 1 or y.ndim != 1 or len(u) != len(y):
            raise UserError(f"NarmaL2.fit: u and y must be 1-D arrays of one length, got "
                            f"shapes {u.shape} and {y.shape}")
        w = np.zeros((len(u), 0)) if w is None else np.asarray(w, dtype=float).reshape(len(u), -1)
        if w.shape[1] != self.n_w:
            raise UserError(f"NarmaL2.fit: w has {w.shape[1]} columns, the model n_w={self.n_w}")
        if not (np.isfinite(u).all() and np.isfinite(y).all() and np.isfinite(w).all()):
            raise UserError("NarmaL2.fit: u, y and w must be finite (NaN or inf in the data)")
        first = max(self.n_y - 1, self.n_u)
        ks = np.arange(first, len(y) - self.d)
        inside = (y >= self.y_limits[0]) & (y <= self.y_limits[1])
        window = np.ones(len(ks), bool)
        for i in range(-self.d, self.n_y):
            window &= inside[ks - i]
        if self.held_input:
            tolerance = 1e-3 * (self.u_limits[1] - self.u_limits[0])
            for i in range(1, self.d):
                window &= np.abs(u[ks + i] - u[ks]) <= tolerance
        ks = ks[window]
        yn, un, wn = self._ny(y), self._nu(u), self._nw(w)
        phi = np.column_stack([yn[ks - i] for i in range(self.n_y)]
                              + [un[ks - 1 - i] for i in range(self.n_u)] + [wn[ks]])
        return phi.reshape(len(ks), self.n_inputs), un[ks], yn[ks + self.d]

    # --- the network -----------------------------------------------------------------------
    def _shapes(self):
        n, h = self.n_inputs, self.hidden
        return [("wf1", (h, n)), ("bf1", (h,)), ("wf2", (h,)), ("bf2", ()),
                ("wg1", (h, n)), ("bg1", (h,)), ("wg2", (h,)), ("bg2", ())]

    def _unpack(self, p, xp):
        out, i = {}, 0
        for name, shape in self._shapes():
            size = int(np.prod(shape)) if shape else 1
            out[name] = p[i:i + size].reshape(shape) if shape else p[i]
            i += size
        return out

    def _f_g(self, p, phi, parts=False):
        """f and g (normalised) for regressors phi (N, n); ``parts``: also the hidden
        activations and g's raw output, for the Jacobian."""
        w = self._unpack(p, np)
        tf = np.tanh(phi @ w["wf1"].T + w["bf1"])
        tg = np.tanh(phi @ w["wg1"].T + w["bg1"])
        f = tf @ w["wf2"] + w["bf2"]
        raw = tg @ w["wg2"] + w["bg2"]
        g = self.sign * (G_MIN + np.logaddexp(raw, 0.0))  # softplus
        return (f, g, tf, tg, raw) if parts else (f, g)

    def _residual_jacobian(self, p, phi, u, y):
        """The residual f + g u - y and its Jacobian (N, P) in the order of ``_shapes``:
        d/dwf1[j, i] = wf2_j (1 - tf_j^2) phi_i, d/dwf2[j] = tf_j, and the g network's alike
        times c = s softplus'(raw) u, softplus' the logistic 0.5 tanh(raw / 2) + 0.5."""
        w = self._unpack(p, np)
        f, g, tf, tg, raw = self._f_g(p, phi, parts=True)
        c = self.sign * (0.5 * np.tanh(0.5 * raw) + 0.5) * u
        n, h = phi.shape[1], self.hidden
        jac = np.empty((len(u), 2 * (h * n + 2 * h + 1)))
        col = 0
        for slope, out_w, scale in ((1.0 - tf * tf, w["wf2"], None), (1.0 - tg * tg, w["wg2"], c)):
            dz = slope * out_w  # d out / d z, (N, h)
            if scale is not None:
                dz = dz * scale[:, None]
            jac[:, col:col + h * n] = (dz[:, :, None] * phi[:, None, :]).reshape(len(u), h * n)
            jac[:, col + h * n:col + h * n + h] = dz
            t = tf if scale is None else tg * scale[:, None]
            jac[:, col + h * n + h:col + h * n + 2 * h] = t
            jac[:, col + h * n + 2 * h] = 1.0 if scale is None else scale
            col += h * n + 2 * h + 1
        return f + g * u - y, jac

    def fit(self, u, y, w=None) -> "NarmaL2":
        """Identify f and g on one record or a list of records (module doc); returns self."""
        from mjslip.learning.lm import (LMOptions, dot, least_squares,
                                                   levenberg_marquardt)
        phi, uk, target = (a[::self.stride] for a in self.regressors(u, y, w))
        # What of y(k+d) and of u(k) the regressors do not explain (linearly): if those
        # parts are uncorrelated, u(k) does not act on y(k+d) and the law cannot invert it.
        base = np.column_stack([phi, np.ones(len(uk))])
        y_new = target - base @ least_squares(base, target)
        u_new = uk - base @ least_squares(base, uk)
        partial = float(dot(y_new, u_new) / max(np.sqrt(dot(y_new, y_new) * dot(u_new, u_new)),
                                                1e-300))
        if self.input_sign not in (0.0, 1.0, -1.0):
            raise UserError(f"NarmaL2: input_sign={self.input_sign!r}; allowed: -1, 0, 1")
        if abs(partial) < self.min_partial:
            raise UserError(f"NarmaL2.fit: y(k+{self.d}) does not move with u(k) in the data "
                            f"(partial correlation {partial:+.3f} given the regressors); "
                            f"d={self.d} is shorter than the plant's delay, or the record does "
                            "not excite it")
        self.sign = float(self.input_sign or np.sign(partial))
        gain = dot(y_new, u_new) / dot(u_new, u_new)
        split = split_indices(len(target), self.seed)
        rng = np.random.default_rng([self.seed, 1])
        n_params = sum(int(np.prod(s)) if s else 1 for _, s in self._shapes())
        p0 = rng.normal(0.0, 0.5, n_params)
        # The g network starts near the linear fit's gain (softplus^-1 of |gain| - G_MIN).
        w = self._unpack(p0, np)
        gain = max(abs(gain) - G_MIN, 1e-3)
        w["wg2"][:] *= 0.1
        p0[n_params - 1] = math.log(math.expm1(gain))
        train = [np.ascontiguousarray(a[split.train]) for a in (phi, uk, target)]
        val = [np.ascontiguousarray(a[split.val]) for a in (phi, uk, target)]
        last = {}  # the Jacobian at the point whose residual was asked for last

        def residual(p):
            r, last["jac"] = self._residual_jacobian(p, *train)
            return r

        def val_residual(p):
            f, g = self._f_g(p, val[0])
            return f + g * val[1] - val[2]

        result = levenberg_marquardt(residual, lambda p: last["jac"], p0,
                                     LMOptions(max_epochs=self.max_epochs),
                                     val_residual_fn=val_residual)
        self.params = result.params.copy()
        self._folded = None
        pred = self._predict_n(phi, uk)
        test, val = split.test, split.val
        # Validation targets and predictions in plant units, for a regression plot (not saved).
        self.validation = (self._y_of(target[val]), self._y_of(pred[val]))
        ss = np.sum((target[test] - target[test].mean()) ** 2)
        scale = (self.y_limits[1] - self.y_limits[0]) / 2.0  # normalised -> plant units
        from mjslip.reproducible import blas_kernels
        self.record = {"epochs": result.n_epochs, "best_epoch": result.best_epoch,
                       "blas": blas_kernels(),
                       "stop_reason": result.stop_reason, "train_mse": result.train_mse,
                       "val_mse": result.val_mse, "samples": int(len(target)),
                       "history": {"train_mse": [float(v) for v in result.history.train_mse],
                                   "val_mse": [float(v) for v in result.history.val_mse]},
                       "val_r": float(np.corrcoef(pred[val], target[val])[0, 1]),
                       "val_mse_plant": float(np.mean((pred[val] - target[val]) ** 2)
                                              * scale ** 2),
                       "test_r2": float(1 - np.sum((pred[test] - target[test]) ** 2) / ss)}
        return self

    def _predict_n(self, phi, uk):
        f, g = self._f_g(self.params, phi)
        return f + g * uk

    def _trained(self):
        if self.params is None:
            raise UserError("NarmaL2: not identified yet (call fit or load)")

    def f_g(self, y_hist, u_hist, w=None) -> tuple[float, float]:
        """f and g at the histories (and exogenous inputs w(k)), in plant units (g per unit
        of u)."""
        y_hist, u_hist = np.asarray(y_hist, dtype=float), np.asarray(u_hist, dtype=float)
        if len(y_hist) < self.n_y or len(u_hist) < self.n_u:
            raise UserError(f"NarmaL2: y_hist has {len(y_hist)} and u_hist {len(u_hist)} "
                            f"samples; needed: at least n_y={self.n_y} and n_u={self.n_u}")
        w = np.zeros(0) if w is None else np.atleast_1d(np.asarray(w, dtype=float))
        if len(w) != self.n_w:
            raise UserError(f"NarmaL2: {len(w)} exogenous inputs given, the model has "
                            f"n_w={self.n_w}")
        f, g = self.f_g_batch(y_hist[len(y_hist) - self.n_y:][None, :],
                              u_hist[len(u_hist) - self.n_u:][None, :], w[None, :])
        return float(f[0]), float(g[0])

    def f_g_batch(self, y_hist: np.ndarray, u_hist: np.ndarray,
                  w: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """f and g in plant units for B loops at once (the car's four wheels): y_hist
        (B, n_y) and u_hist (B, n_u), exactly n_y and n_u samples, newest last; w (B, n_w).
        The normalisation and the histories' order are folded into the first layer
        (``_fold``), and the pass is one compiled call (``_f_g_rows``: the per-tick path)."""
        w1, vec = self.folded()
        y_hist, u_hist, w = self._batch_inputs(y_hist, u_hist, w)
        f, g = np.empty(len(y_hist)), np.empty(len(y_hist))
        compiled().f_g_rows(y_hist, u_hist, w, w1, vec, f, g)
        return f, g

    def control_batch(self, y_hist: np.ndarray, u_hist: np.ndarray, w: np.ndarray | None,
                      r) -> np.ndarray:
        """``control`` for B loops at once (shapes as ``f_g_batch``; r scalar or (B,))."""
        w1, vec = self.folded()
        y_hist, u_hist, w = self._batch_inputs(y_hist, u_hist, w)
        passes = compiled()
        if type(r) is float or np.ndim(r) == 0:
            return passes.control_rows(y_hist, u_hist, w, float(r), w1, vec)
        return passes.control_rows_to(y_hist, u_hist, w, np.asarray(r, dtype=np.float64), w1,
                                      vec)

    def _batch_inputs(self, y_hist, u_hist, w):
        """The histories as float64 2-D arrays (B, n): the loops' own buffers pass as they
        are (no copy per tick); no columns (n_u or n_w 0) read as an empty array."""
        return (_rows(y_hist, self.n_y), _rows(u_hist, self.n_u) if self.n_u else _NO_COLUMNS,
                _rows(w, self.n_w) if self.n_w else _NO_COLUMNS)

    def folded(self) -> tuple[np.ndarray, np.ndarray]:
        """The folded network (w1, vec) of the compiled passes (``_fold``)."""
        if self._folded is None:
            self._fold()
        return self._folded

    def _fold(self) -> None:
        """The network on raw histories in plant units: phi = a x + c per input (the
        normalisation) and phi's newest-first order are folded into the first layer; with
        yn = f + g un, un = u_gain u - u_off - 1 and y = ylo + (yn + 1) scale, the output is
        f_plant = (ylo + scale) + (f - g (1 + u_off)) scale and g_plant = g scale u_gain.

        Kept as two arrays for the compiled pass: w1 (n_inputs, 2 hidden), the f network's
        columns first, and ``vec`` = [b1 (2 hidden), wf2, wg2 (hidden each), G_MIN, bf2, bg2,
        f_off, f_scale, g_scale, g_in_f, sign, ylo, yhi, ulo, uhi] (``narma_pass``)."""
        self._trained()
        w = self._unpack(self.params, np)
        (ylo, yhi), (ulo, uhi) = self.y_limits, self.u_limits
        a = [2.0 / (yhi - ylo)] * self.n_y + [2.0 / (uhi - ulo)] * self.n_u
        c = ([-2.0 * ylo / (yhi - ylo) - 1.0] * self.n_y
             + [-2.0 * ulo / (uhi - ulo) - 1.0] * self.n_u)
        for lo, hi in self.w_limits:
            a.append(2.0 / (hi - lo))
            c.append(-2.0 * lo / (hi - lo) - 1.0)
        # phi (newest first) column j reads raw column perm[j] of [y oldest..newest, u ..., w].
        perm = ([self.n_y - 1 - i for i in range(self.n_y)]
                + [self.n_y + self.n_u - 1 - i for i in range(self.n_u)]
                + [self.n_y + self.n_u + i for i in range(self.n_w)])
        stacked = np.vstack([w["wf1"], w["wg1"]])
        raw = np.empty_like(stacked)
        raw[:, perm] = stacked * np.array(a)
        bias = np.concatenate([w["bf1"], w["bg1"]]) + stacked @ np.array(c)
        scale, u_off, u_gain = (yhi - ylo) / 2.0, 2.0 * ulo / (uhi - ulo), 2.0 / (uhi - ulo)
        tail = [G_MIN, float(w["bf2"]), float(w["bg2"]), ylo + scale, scale, u_gain * scale,
                1.0 + u_off, self.sign, ylo, yhi, ulo, uhi]
        vec = np.concatenate([bias, w["wf2"], w["wg2"], tail]).astype(np.float64)
        self._folded = (np.ascontiguousarray(raw.T), vec)

    def predict(self, y_hist, u_hist, u: float, w=None) -> float:
        """The model's y(k+d) for input u(k) (histories newest last)."""
        f, g = self.f_g(y_hist, u_hist, w)
        return f + g * float(u)

    def control(self, y_hist, u_hist, r: float, w=None) -> float:
        """u(k): the input the model says brings y(k+d) to r, saturated to ``u_limits``."""
        f, g = self.f_g(y_hist, u_hist, w)
        lo, hi = self.u_limits
        return float(min(max((float(r) - f) / g, lo), hi))

    # --- files -------------------------------------------------------------------------
    def save(self, path, replace: bool = False) -> Path:
        """The model directory at ``path`` (``replace``: over a model directory there)."""
        self._trained()
        inputs = ([f"y(k-{i})" for i in range(self.n_y)]
                  + [f"u(k-{i + 1})" for i in range(self.n_u)]
                  + [f"w{i}(k)" for i in range(self.n_w)] + ["u(k)"])
        state = {k: getattr(self, k) for k in ("n_y", "n_u", "hidden", "d", "u_limits",
                                               "y_limits", "seed", "max_epochs", "n_w",
                                               "w_limits", "min_partial", "stride",
                                               "input_sign", "held_input", "sign")}
        meta = {"estimator": KIND, "inputs": inputs, "outputs": [f"y(k+{self.d})"],
                "state": state, "training": self.record}
        return model_dir.write(path, json.loads(json.dumps(meta)), {"params": self.params},
                               replace=replace)

    @classmethod
    def load(cls, path) -> "NarmaL2":
        meta, arrays = model_dir.read(path)
        if meta.get("estimator") != KIND or "params" not in arrays:
            raise UserError(f"{path}: not a NARMA-L2 model (it holds {meta.get('estimator')!r})")
        state = meta.get("state", {})
        try:
            ctl = cls(**{k: (tuple(tuple(p) for p in v) if k == "w_limits" else
                             tuple(v) if k.endswith("limits") else v)
                         for k, v in state.items() if k != "sign"})
        except (TypeError, ValueError) as exc:
            raise UserError(f"{path}: model.json's state is not a NARMA-L2's ({exc})") from None
        ctl.sign = float(state.get("sign", 1.0))
        expected = sum(int(np.prod(s)) if s else 1 for _, s in ctl._shapes())
        if arrays["params"].shape != (expected,):
            raise UserError(f"{path}: {arrays['params'].shape[0]} parameters, expected "
                            f"{expected} for n_y={ctl.n_y}, n_u={ctl.n_u}, hidden={ctl.hidden}")
        if not np.isfinite(arrays["params"]).all():
            raise UserError(f"{path}: weights are not finite")
        ctl.params = arrays["params"]
        ctl.record = meta.get("training", {})
        return ctl


_NO_COLUMNS = np.zeros((0, 0))
"""The histories of a model without u or w columns (the compiled pass reads none of it)."""


def _rows(a, n: int) -> np.ndarray:
    if type(a) is np.ndarray and a.ndim == 2 and a.dtype == np.float64:
        return a
    return np.asarray(a, dtype=np.float64).reshape(-1, n)


def compiled():
    """The compiled law (``mjslip.learning.narma_pass``), imported on first use: a
    command that only checks its arguments loads no numba."""
    from mjslip.learning import narma_pass
    return narma_pass
