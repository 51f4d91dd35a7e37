"""Training the seed-001 network by Levenberg-Marquardt (numpy float64).

Training runs in numpy float64 on arithmetic that gives the same bits on every x86
machine and thread count (``lm.py``, ``mjslip.reproducible``), on one BLAS thread by
default (``DEFAULT_TRAIN_THREADS`` says why). It works in a samples-last layout (inputs (n_in + 1, N) with a
row of ones for the biases, hidden (H + 1, N) likewise) so every broadcast
runs over contiguous memory; the Jacobian is written by hand into one
reused (P, m N) buffer and handed to the optimiser as its transpose (no
copy). Residuals are ``prediction - target`` in normalised units,
output-major: all samples of output 0, then output 1, ... (shape (m N,)).

Seeds: the split of ``fit(seed=s)`` comes from ``default_rng([s, 0])``,
restart k's initial weights from ``default_rng([s, 1, k])``, so the split is
the same whatever ``n_restarts`` is, and restart k is the same in any run.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time

import numpy as np

from mjslip.estimators.learning import lm
from mjslip.estimators.learning.network import (MLP, SPLIT_RATIOS, MinMax, Score, Split,
                                                augmented, init_params, n_params, score,
                                                split_indices, unpack)

#: BLAS threads for training. One, because the 2-core machines are shared:
#: with other processes running, every product waits for a descheduled second
#: thread (measured with torch's BLAS: 100-220 ms an epoch on two threads where one
#: took 35-44 ms). The result is the same bits with any number.
DEFAULT_TRAIN_THREADS = 1


@contextlib.contextmanager
def blas_threads(n_threads: int | None):
    """Run a block with numpy's BLAS on ``n_threads`` threads, then restore (None: as is)."""
    if n_threads is None:
        yield
        return
    from threadpoolctl import threadpool_limits
    with threadpool_limits(n_threads, user_api="blas"):
        yield


# --------------------------------------------------------------------------
# Forward pass, residuals and Jacobian (normalised units, samples last)
# --------------------------------------------------------------------------

def _with_ones_row(a: np.ndarray) -> np.ndarray:
    """(N, n) array -> (n + 1, N) contiguous float64 array, last row 1 (the bias input)."""
    out = np.ones((a.shape[1] + 1, a.shape[0]))
    out[:-1] = np.asarray(a, dtype=np.float64).T
    return out


def _forward_into(params: np.ndarray, x_aug: np.ndarray, t_out: np.ndarray,
                  h_aug: np.ndarray, y_out: np.ndarray) -> None:
    """Forward pass in the samples-last layout, into the caller's buffers.

    Args:
        params: Flat parameters, shape (P,).
        x_aug: Normalised inputs with a last row of ones, shape (n_in + 1, N).
        t_out: Receives t = tanh(z / 2), shape (H, N), z the hidden
            pre-activations; the Jacobian takes the logistic's derivative
            from it: h (1 - h) = (1 - t^2) / 4.
        h_aug: Its first H rows receive the hidden activations
            h = 0.5 t + 0.5; its last row must hold ones. Shape (H + 1, N).
        y_out: Receives the normalised outputs, shape (m, N).
    """
    n_hidden, n_outputs = t_out.shape[0], y_out.shape[0]
    a1, a2 = augmented(params, x_aug.shape[0] - 1, n_hidden, n_outputs)
    np.matmul(0.5 * a1, x_aug, out=t_out)  # z / 2 (times 0.5: exact)
    np.tanh(t_out, out=t_out)
    np.multiply(t_out, 0.5, out=h_aug[:n_hidden])
    h_aug[:n_hidden] += 0.5
    np.matmul(a2, h_aug, out=y_out)


class LeastSquaresProblem:
    """Residuals and hand-written Jacobian of the network on one data set.

    Works on numpy float64 arrays (the interface of ``lm.levenberg_marquardt``).
    Holds the data (normalised, samples last), the buffers of one forward
    pass and one Jacobian buffer (P x m N float64: 40 MB for 71 parameters
    and 70 000 samples), so an LM epoch allocates no large arrays. The
    forward pass is cached by parameter value: LM asks for the Jacobian at
    the point whose residuals it has just accepted, so that pass is reused.
    """

    def __init__(self, xn: np.ndarray, yn: np.ndarray, n_hidden: int):
        """Args: xn normalised inputs (N, n_in); yn normalised targets (N, m)."""
        self.x_aug = _with_ones_row(xn)  # (n_in + 1, N)
        self.yn_t = np.ascontiguousarray(np.asarray(yn, dtype=np.float64).T)  # (m, N)
        self.n_hidden = n_hidden
        self.n_outputs, n = self.yn_t.shape
        self._t = np.empty((n_hidden, n))
        self._h_aug = np.ones((n_hidden + 1, n))
        self._y = np.empty((self.n_outputs, n))
        self._forward_at: np.ndarray | None = None  # params of the buffers' pass
        self._g: np.ndarray | None = None  # Jacobian work buffers, on first use
        self._jac_t: np.ndarray | None = None

    @property
    def n_samples(self) -> int:
        return self.x_aug.shape[1]

    @property
    def n_params(self) -> int:
        return n_params(self.x_aug.shape[0] - 1, self.n_hidden, self.n_outputs)

    def _forward(self, params: np.ndarray) -> None:
        if self._forward_at is not None and np.array_equal(params, self._forward_at):
            return
        _forward_into(params, self.x_aug, self._t, self._h_aug, self._y)
        self._forward_at = params.copy()

    def residuals(self, params: np.ndarray) -> np.ndarray:
        """prediction - target, normalised units, output-major, shape (m N,).

        A new tensor each call (LM keeps the accepted one across trial steps).
        """
        self._forward(params)
        return (self._y - self.yn_t).reshape(-1)

    def jacobian(self, params: np.ndarray) -> np.ndarray:
        """d residuals / d params, shape (m N, P) (a transposed view of a reused buffer).

        For output k and sample n, with x~ = [x; 1], h~ = [h; 1] and the
        logistic's slope s_j = h_j (1 - h_j):
        d/dA1[j, i] = W2[k, j] s_j x~_i,   d/dA2[k', j] = [k' = k] h~_j.
        """
        n_in1, n_h, m, n = self.x_aug.shape[0], self.n_hidden, self.n_outputs, self.n_samples
        if self._jac_t is None:
            # Zeroed once: the cross-output [W2 | b2] blocks stay 0 for good.
            self._jac_t = np.zeros((self.n_params, m * n))
            self._g = np.empty((n_h, n))
        self._forward(params)
        jt, g, t = self._jac_t, self._g, self._t
        per_output = jt.reshape(self.n_params, m, n)  # a view: column k N + s is [:, k, s]
        _, a2 = augmented(params, n_in1 - 1, n_h, m)
        n_a1 = n_h * n_in1
        for k in range(m):
            # g = d y_k / d z = W2[k] (1 - t^2) / 4, shape (H, N).
            c = (0.25 * a2[k, :n_h])[:, None]
            np.multiply(t, t, out=g)
            g *= -c
            g += c
            # A1 rows (j, i) = g_j x~_i: one broadcast into the (H, n_in + 1, N) view.
            np.multiply(g[:, None, :], self.x_aug[None, :, :],
                        out=per_output[:n_a1, k, :].reshape(n_h, n_in1, n))
            row = n_a1 + k * (n_h + 1)
            per_output[row:row + n_h + 1, k, :] = self._h_aug
        return jt.T


def _as_2d(y: np.ndarray) -> np.ndarray:
    y = np.asarray(y, dtype=np.float64)
    return y[:, None] if y.ndim == 1 else y


def train(
    x_train: np.ndarray,
    y_train: np.ndarray,
    x_val: np.ndarray | None,
    y_val: np.ndarray | None,
    n_hidden: int = 10,
    init_rng: np.random.Generator | int = 0,
    options: lm.LMOptions = lm.LMOptions(),
    n_threads: int | None = DEFAULT_TRAIN_THREADS,
) -> tuple[MLP, lm.LMResult]:
    """One LM training run from a Nguyen-Widrow start.

    Normalisation ranges come from the training data only. MSEs in the LM
    result (and its history) are in normalised target units.

    Args:
        x_train: Inputs (N, n_in), original units.
        y_train: Targets (N,) or (N, m), original units.
        x_val: Validation inputs (M, n_in) for early stopping, or None.
        y_val: Validation targets (M,) or (M, m), or None.
        n_hidden: Hidden units H.
        init_rng: Generator or seed for the initial weights.
        options: LM options.
        n_threads: BLAS threads while training (restored after); None
            keeps the caller's setting. See ``DEFAULT_TRAIN_THREADS``.

    Returns:
        ``(model, lm_result)`` with the best-validation weights.
    """
    x_train = np.asarray(x_train, dtype=np.float64)
    y_train = _as_2d(y_train)
    x_norm, y_norm = MinMax.fit(x_train), MinMax.fit(y_train)
    problem = LeastSquaresProblem(x_norm.forward(x_train), y_norm.forward(y_train), n_hidden)
    val_fn = None
    if x_val is not None:
        val_problem = LeastSquaresProblem(
            x_norm.forward(np.asarray(x_val, dtype=np.float64)), y_norm.forward(_as_2d(y_val)), n_hidden
        )
        val_fn = val_problem.residuals
    rng = init_rng if isinstance(init_rng, np.random.Generator) else np.random.default_rng(init_rng)
    p0 = init_params(x_train.shape[1], n_hidden, y_train.shape[1], rng)
    with blas_threads(n_threads):
        result = lm.levenberg_marquardt(problem.residuals, problem.jacobian, p0, options, val_fn)
    params = result.params
    w1, b1, w2, b2 = (a.copy() for a in unpack(params, x_train.shape[1], n_hidden, y_train.shape[1]))
    return MLP(w1, b1, w2, b2, x_norm, y_norm), result


@dataclasses.dataclass
class FitResult:
    """Outcome of ``fit``.

    Attributes:
        model: The kept network (lowest validation MSE over the restarts).
        split: Row indices of the three sets.
        scores: ``{"train", "val", "test"}`` -> Score, original units.
        lm_result: LM result of the kept restart (history for MSE-vs-epoch
            plots; its MSEs are in normalised units).
        restart: Index of the kept restart.
        restart_val_mse: Best validation MSE of each restart, normalised units.
        train_time_s: Wall time of all restarts, s.
    """

    model: MLP
    split: Split
    scores: dict[str, Score]
    lm_result: lm.LMResult
    restart: int
    restart_val_mse: list[float]
    train_time_s: float


def fit(
    x: np.ndarray,
    y: np.ndarray,
    seed: int = 0,
    n_hidden: int = 10,
    n_restarts: int = 1,
    options: lm.LMOptions = lm.LMOptions(),
    ratios=SPLIT_RATIOS,
    n_threads: int | None = DEFAULT_TRAIN_THREADS,
) -> FitResult:
    """Split 70/15/15 by seed, train with LM (restarts), score each split.

    Args:
        x: Inputs, shape (N, n_in), original units.
        y: Targets, shape (N,) or (N, m), original units.
        seed: Seeds the split and the restarts' initial weights (module docstring).
        n_hidden: Hidden units H (seed 001: 10).
        n_restarts: Independent LM runs from different initial weights; the
            one with the lowest validation MSE is kept (LM stops in local minima).
        options: LM options (MATLAB ``trainlm`` defaults).
        ratios: Train, validation, test fractions.
        n_threads: BLAS threads while training (``train``).

    Returns:
        The kept model, the split, per-split scores and the LM record.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.ndim != 2 or y.ndim not in (1, 2) or len(x) != len(y):
        raise ValueError(f"need x (N, n_in) and y (N,) or (N, m); got {x.shape}, {y.shape}")
    if n_restarts < 1:
        raise ValueError("n_restarts must be >= 1")
    split = split_indices(len(x), seed, ratios)
    t0 = time.perf_counter()
    has_val = len(split.val) > 0
    best: tuple[MLP, lm.LMResult, int] | None = None
    val_mses = []
    for k in range(n_restarts):
        model, res = train(
            x[split.train], y[split.train],
            x[split.val] if has_val else None, y[split.val] if has_val else None,
            n_hidden=n_hidden, init_rng=np.random.default_rng([seed, 1, k]), options=options,
            n_threads=n_threads,
        )
        val_mses.append(res.val_mse)
        # Without a validation set (ratios[1] == 0) the training MSE decides.
        crit = (lambda r: r.val_mse) if has_val else (lambda r: r.train_mse)
        if best is None or crit(res) < crit(best[1]):
            best = (model, res, k)
    train_time_s = time.perf_counter() - t0
    model, res, k_best = best
    scores = {name: score(model.predict(x[idx]), y[idx]) for name, idx in
              (("train", split.train), ("val", split.val), ("test", split.test))}
    return FitResult(model, split, scores, res, k_best, val_mses, train_time_s)


def fit_record(result: FitResult) -> dict:
    """What an estimator's training record keeps of a fit (JSON-able).

    ``scores`` per split in the targets' own units; ``history`` the MSE per
    epoch in normalised target units ([-1, 1]), as trainlm plots it.
    """
    from mjslip.reproducible import blas_kernels
    history = result.lm_result.history
    return {"scores": {k: {"mse": s.mse, "r": s.r, "n": s.n} for k, s in result.scores.items()},
            "blas": blas_kernels(),
            "best_epoch": result.lm_result.best_epoch, "epochs": result.lm_result.n_epochs,
            "stop_reason": result.lm_result.stop_reason,
            "history": {"train_mse": history.train_mse, "val_mse": history.val_mse}}


def fit_bounded(x: np.ndarray, y: np.ndarray, seed: int, n_hidden: int, n_restarts: int,
                **record) -> tuple[MLP, float, dict]:
    """``fit`` on targets in units of their largest magnitude (a network whose output is then
    held within [-1, 1] never exceeds the largest target: the learned tyres' friction bound).

    Returns the model, that unit and the estimator's training record (``record`` plus the
    rows, the time and ``fit_record``).
    """
    if len(x) < 20:
        raise ValueError("too few training rows (need episodes that move)")
    unit = float(np.max(np.abs(y)))
    t0 = time.perf_counter()
    result = fit(x, y / unit, seed=seed, n_hidden=n_hidden, n_restarts=n_restarts)
    return result.model, unit, {"seed": seed, "restarts": n_restarts, **record,
                                "rows": int(len(x)), "train_time_s": time.perf_counter() - t0,
                                **fit_record(result)}
