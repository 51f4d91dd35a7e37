"""NARMA-L2 control of a single-input single-output plant (Narendra and Mukhopadhyay; Hagan,
Demuth and De Jesus 2002), identified by the estimators' Levenberg-Marquardt.

The plant is identified in companion form, d samples ahead:

    y(k+d) = f(phi(k)) + g(phi(k)) u(k),  phi(k) = [y(k) .. y(k-n_y+1), u(k-1) .. u(k-n_u)]

(newest first; a record's ``u[k]`` acts between ``y[k]`` and ``y[k+1]``), and the control
law inverts it: u(k) = (r - f(phi(k))) / g(phi(k)) makes the model's y(k+d) the reference r,
saturated to ``u_limits``. f and g are two one-hidden-layer tanh networks of ``hidden`` units
on phi, trained together as one least-squares problem (the residual f + g u - y(k+d)) on
inputs and outputs normalised to [-1, 1] by ``u_limits`` and ``y_limits``. g is kept away
from zero by construction: g = s (g_min + softplus(net_g)), with its sign s fixed before
training from the partial correlation of y(k+d) with u(k) given phi (a plant whose output
does not move with u(k) d samples later cannot be controlled this way: ``fit`` refuses it,
naming d). Levenberg-
Marquardt with ``trainlm``'s defaults and early stopping on a 15 % validation split
(``estimators.learning.lm``); the Jacobian comes from torch's forward mode at training only;
``predict`` and ``control`` are numpy.

Defaults from seed 000's Table 1 where they apply to NARMA-L2: 6 hidden units, 2 delayed
plant outputs, 1 delayed controller output, plant input within +-5, output within +-3.1.
Its "6 training epochs" and the delayed reference inputs belong to the model-reference
controller of the same table and are not used (early stopping decides the epochs).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from mjslip.errors import UserError
from mjslip.estimators.learning import model_dir
from mjslip.estimators.learning.network import split_indices

G_MIN = 1e-3
"""Smallest |g| in normalised units (output range per input range)."""
KIND = "narma-l2"
MIN_PARTIAL_CORRELATION = 0.2
"""Below this partial correlation of y(k+d) with u(k) the record says u(k) does not act."""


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
    params: np.ndarray | None = None
    sign: float = 1.0
    record: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        for name, low in (("n_y", 1), ("n_u", 0), ("hidden", 1), ("d", 1), ("max_epochs", 1)):
            value = getattr(self, name)
            if int(value) != value or value < low:
                raise UserError(f"NarmaL2: {name}={value!r}; allowed: an integer >= {low}")
        self.u_limits = _limits(self.u_limits, "u_limits")
        self.y_limits = _limits(self.y_limits, "y_limits")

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

    def _u_of(self, un):
        lo, hi = self.u_limits
        return lo + (np.asarray(un) + 1.0) * (hi - lo) / 2.0

    @property
    def n_inputs(self) -> int:
        return self.n_y + self.n_u

    def _phi(self, y_hist, u_hist) -> np.ndarray:
        y_hist, u_hist = np.asarray(y_hist, dtype=float), np.asarray(u_hist, dtype=float)
        if len(y_hist) < self.n_y or len(u_hist) < self.n_u:
            raise UserError(f"NarmaL2: y_hist has {len(y_hist)} and u_hist {len(u_hist)} "
                            f"samples; needed: at least n_y={self.n_y} and n_u={self.n_u}")
        ys = self._ny(y_hist[::-1][:self.n_y])
        us = self._nu(u_hist[::-1][:self.n_u])
        return np.concatenate([ys, us])

    def regressors(self, u: np.ndarray, y: np.ndarray):
        """(phi (N, n_y + n_u), u(k) (N,), y(k+d) (N,)) of a record, normalised."""
        u, y = np.asarray(u, dtype=float), np.asarray(y, dtype=float)
        if u.ndim != 1 or y.ndim != 1 or len(u) != len(y):
            raise UserError(f"NarmaL2.fit: u and y must be 1-D arrays of one length, got "
                            f"shapes {u.shape} and {y.shape}")
        if not (np.isfinite(u).all() and np.isfinite(y).all()):
            raise UserError("NarmaL2.fit: u and y must be finite (NaN or inf in the data)")
        first = max(self.n_y - 1, self.n_u)
        ks = np.arange(first, len(y) - self.d)
        if len(ks) < 10 * (self.n_inputs + 2) * self.hidden:
            raise UserError(f"NarmaL2.fit: {len(ks)} usable samples for {self.hidden} hidden "
                            "units; allowed: at least 10 per parameter (a longer record)")
        yn, un = self._ny(y), self._nu(u)
        phi = np.stack([yn[ks - i] for i in range(self.n_y)]
                       + [un[ks - 1 - i] for i in range(self.n_u)], axis=1)
        return phi, un[ks], yn[ks + self.d]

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

    def _f_g(self, p, phi, xp):
        """f and g (normalised) for regressors phi (N, n), with numpy or torch as xp."""
        w = self._unpack(p, xp)
        f = xp.tanh(phi @ w["wf1"].T + w["bf1"]) @ w["wf2"] + w["bf2"]
        raw = xp.tanh(phi @ w["wg1"].T + w["bg1"]) @ w["wg2"] + w["bg2"]
        softplus = xp.logaddexp(raw, 0.0 * raw) if xp is np else xp.nn.functional.softplus(raw)
        return f, self.sign * (G_MIN + softplus)

    def fit(self, u: np.ndarray, y: np.ndarray) -> "NarmaL2":
        """Identify f and g on one record (module doc); returns self."""
        import torch  # training only: importing the controllers stays torch-free

        from mjslip.estimators.learning.lm import LMOptions, levenberg_marquardt
        phi, uk, target = self.regressors(u, y)
        # What of y(k+d) and of u(k) the regressors do not explain (linearly): if those
        # parts are uncorrelated, u(k) does not act on y(k+d) and the law cannot invert it.
        base = np.column_stack([phi, np.ones(len(uk))])
        y_new = target - base @ np.linalg.lstsq(base, target, rcond=None)[0]
        u_new = uk - base @ np.linalg.lstsq(base, uk, rcond=None)[0]
        partial = float(np.dot(y_new, u_new) / max(np.linalg.norm(y_new) *
                                                   np.linalg.norm(u_new), 1e-300))
        if abs(partial) < MIN_PARTIAL_CORRELATION:
            raise UserError(f"NarmaL2.fit: y(k+{self.d}) does not move with u(k) in the data "
                            f"(partial correlation {partial:+.3f} given the regressors); "
                            f"d={self.d} is shorter than the plant's delay, or the record does "
                            "not excite it")
        self.sign = float(np.sign(partial))
        gain = np.dot(y_new, u_new) / np.dot(u_new, u_new)
        split = split_indices(len(target), self.seed)
        rng = np.random.default_rng([self.seed, 1])
        n_params = sum(int(np.prod(s)) if s else 1 for _, s in self._shapes())
        p0 = rng.normal(0.0, 0.5, n_params)
        # The g network starts near the linear fit's gain (softplus^-1 of |gain| - G_MIN).
        w = self._unpack(p0, np)
        gain = max(abs(gain) - G_MIN, 1e-3)
        w["wg2"][:] *= 0.1
        p0[n_params - 1] = np.log(np.expm1(gain))
        t = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in
             (("phi", phi), ("u", uk), ("y", target))}

        def residual(p, rows):
            f, g = self._f_g(p, t["phi"][rows], torch)
            return f + g * t["u"][rows] - t["y"][rows]

        train_rows = torch.from_numpy(split.train)
        val_rows = torch.from_numpy(split.val)
        jac = torch.func.jacfwd(lambda p: residual(p, train_rows))
        result = levenberg_marquardt(lambda p: residual(p, train_rows), jac,
                                     torch.from_numpy(p0), LMOptions(max_epochs=self.max_epochs),
                                     val_residual_fn=lambda p: residual(p, val_rows))
        self.params = result.params.numpy().copy()
        pred = self._predict_n(phi, uk)
        test = split.test
        ss = np.sum((target[test] - target[test].mean()) ** 2)
        self.record = {"epochs": result.n_epochs, "best_epoch": result.best_epoch,
                       "stop_reason": result.stop_reason, "train_mse": result.train_mse,
                       "val_mse": result.val_mse, "samples": int(len(target)),
                       "test_r2": float(1 - np.sum((pred[test] - target[test]) ** 2) / ss)}
        return self

    def _predict_n(self, phi, uk):
        f, g = self._f_g(self.params, phi, np)
        return f + g * uk

    def _trained(self):
        if self.params is None:
            raise UserError("NarmaL2: not identified yet (call fit or load)")

    def f_g(self, y_hist, u_hist) -> tuple[float, float]:
        """f and g at the histories, in plant units (g per unit of u)."""
        self._trained()
        f, g = self._f_g(self.params, self._phi(y_hist, u_hist)[None, :], np)
        (ylo, yhi), (ulo, uhi) = self.y_limits, self.u_limits
        # y = ylo + (yn + 1) (yhi - ylo) / 2 with yn = f + g un, un = 2 (u - ulo)/(uhi - ulo) - 1
        scale = (yhi - ylo) / 2.0
        f_plant = ylo + (f[0] - g[0] + 1.0) * scale - g[0] * scale * 2.0 * ulo / (uhi - ulo)
        return float(f_plant), float(g[0] * scale * 2.0 / (uhi - ulo))

    def predict(self, y_hist, u_hist, u: float) -> float:
        """The model's y(k+d) for input u(k) (histories newest last)."""
        f, g = self.f_g(y_hist, u_hist)
        return f + g * float(u)

    def control(self, y_hist, u_hist, r: float) -> float:
        """u(k): the input the model says brings y(k+d) to r, saturated to ``u_limits``."""
        f, g = self.f_g(y_hist, u_hist)
        lo, hi = self.u_limits
        return float(min(max((float(r) - f) / g, lo), hi))

    # --- files -------------------------------------------------------------------------
    def save(self, path) -> Path:
        self._trained()
        inputs = ([f"y(k-{i})" for i in range(self.n_y)] + [f"u(k-{i + 1})" for i in range(self.n_u)]
                  + ["u(k)"])
        meta = {"estimator": KIND, "inputs": inputs, "outputs": [f"y(k+{self.d})"], "state": {k: getattr(self, k) for k in
                                             ("n_y", "n_u", "hidden", "d", "u_limits",
                                              "y_limits", "seed", "max_epochs", "sign")},
                "training": self.record}
        return model_dir.write(path, json.loads(json.dumps(meta)), {"params": self.params})

    @classmethod
    def load(cls, path) -> "NarmaL2":
        meta, arrays = model_dir.read(path)
        if meta.get("estimator") != KIND or "params" not in arrays:
            raise UserError(f"{path}: not a NARMA-L2 model (it holds {meta.get('estimator')!r})")
        state = meta.get("state", {})
        try:
            ctl = cls(**{k: (tuple(v) if k.endswith("limits") else v) for k, v in state.items()
                         if k != "sign"})
        except TypeError as exc:
            raise UserError(f"{path}: model.json's state is not a NARMA-L2's ({exc})") from None
        ctl.sign = float(state.get("sign", 1.0))
        expected = sum(int(np.prod(s)) if s else 1 for _, s in ctl._shapes())
        if arrays["params"].shape != (expected,):
            raise UserError(f"{path}: {arrays['params'].shape[0]} parameters, expected "
                            f"{expected} for n_y={ctl.n_y}, n_u={ctl.n_u}, hidden={ctl.hidden}")
        ctl.params = arrays["params"]
        ctl.record = meta.get("training", {})
        return ctl
