"""Identification of the NARMA-L2 car loops from sweeps of the ``random-hold`` controller.

Each loop is one single-input single-output plant with the speed as exogenous input:

- ``traction``: a driven wheel's torque command (0 .. T_max, N m) -> its estimated slip
  ratio, in the traction blocks (torque command >= 0);
- ``braking``: any wheel's torque command (-T_max .. 0) -> its estimated slip ratio, in the
  braking blocks;
- ``yaw``: the steering command (rad) -> the gyro's yaw rate, in the steering phase.

The outputs are what the loop will feed back: the estimator's slip ratios, computed from
each episode's logged sensors (``Estimator.predict``, the same numbers the running
estimator gives), not the ground truth. Records are the contiguous stretches of one mode
above 5 m/s, less their first ``SETTLE_TICKS`` (the actuator still carries the other
mode's command); the four wheels' stretches are records of one shared model. d and n_u
follow the actuators: the drive's 20 ms lag, the brakes' 50 ms dead time and 30 ms lag
(``Timing``), the steering's rate limit.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from mjslip import atomic, estimators, jsonio
from mjslip.constants import WHEELS
from mjslip.controllers import random_hold
from mjslip.controllers.narma_l2 import NarmaL2
from mjslip.errors import UserError
from mjslip.estimators import EstimatorContext, inputs_of
from mjslip.lab import datasets
from mjslip.protocols.scenario import load
from mjslip.runs.plan import make_plan

SETTLE_TICKS = 10
MIN_SPEED_MPS = 3.0
SPEED_LIMITS = (0.0, 40.0)


@dataclasses.dataclass(frozen=True)
class Loop:
    name: str
    d: int
    n_u: int
    y_limits: tuple[float, float]
    n_y: int = 2
    hidden: int = 6
    min_partial: float = 0.02
    stride: int = 2
    held_input: bool = True


LOOPS = {
    "traction": Loop("traction", d=5, n_u=2, y_limits=(-0.15, 0.6), held_input=False),
    "braking": Loop("braking", d=8, n_u=7, y_limits=(-0.6, 0.15), min_partial=0.0,
                    held_input=False),
    "yaw": Loop("yaw", d=12, n_u=0, y_limits=(-1.0, 1.0)),
}


def params_of(vehicle: str):
    return make_plan(load("straight", vehicle=vehicle)).params


def _stretches(mask: np.ndarray):
    """(start, stop) of the runs of True in mask, less their first SETTLE_TICKS."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a > SETTLE_TICKS + 20:
            yield a + SETTLE_TICKS, b


def records(episodes, loop: str, params, estimator: str) -> tuple[list, list, list]:
    """(u, y, w) record lists of one loop from the identification episodes."""
    est = None
    us, ys, ws = [], [], []
    for ep in episodes:
        t, vx = ep["t_s"], ep["sensor_vx_mps"]
        torque_from = random_hold.torque_phase_from_s(t[-1] + (t[1] - t[0]))
        moving = vx > MIN_SPEED_MPS
        if loop == "yaw":
            phase = (t >= random_hold.SETTLE_S) & (t < torque_from)
            for a, b in _stretches(phase & moving):
                us.append(ep["steer_cmd_rad"][a:b])
                ys.append(ep["imu_yaw_rate_radps"][a:b])
                ws.append(vx[a:b, None])
            continue
        torque_phase = t >= torque_from
        if est is None:  # at the episodes' control period (a model refuses another)
            est = estimators.make(estimator, EstimatorContext(params, float(t[1] - t[0])))
        slip = est.predict(inputs_of(ep.columns, est.inputs))
        cols = [est.outputs.index(f"slip_ratio_hat_{w}") for w in WHEELS]
        for i, w in enumerate(WHEELS):
            torque = ep[f"torque_cmd_{w}_nm"]
            if loop == "traction" and not params.driven[i]:
                continue
            mode = torque >= 0 if loop == "traction" else torque <= 0
            for a, b in _stretches(mode & moving & torque_phase):
                us.append(torque[a:b])
                ys.append(slip[a:b, cols[i]])
                ws.append(vx[a:b, None])
    if not us:
        raise UserError(f"identify {loop}: no usable records (sweeps of the random-hold "
                        "controller above 3 m/s are needed)")
    return us, ys, ws


def identify(sweeps: list[str], loop: str, vehicle: str = "seed000",
             estimator: str = "narx-slip", seed: int = 0, max_epochs: int = 300) -> NarmaL2:
    """One loop's NARMA-L2, identified on the sweeps' random-hold episodes."""
    spec = LOOPS[loop]
    params = params_of(vehicle)
    episodes = []
    for sweep in sweeps:
        found = datasets.from_sweep(sweep).episodes
        episodes += [e for e in found if "torque_cmd_fl_nm" in e.columns]
    if not episodes:
        raise UserError(f"identify: no usable episodes in {', '.join(sweeps)}")
    u, y, w = records(episodes, loop, params, estimator)
    if loop == "yaw":
        u_limits = (-params.steer_max_rad, params.steer_max_rad)
    elif loop == "traction":
        u_limits = (0.0, params.wheel_torque_max_nm)
    else:
        u_limits = (-params.wheel_torque_max_nm, 0.0)
    ctl = NarmaL2(n_y=spec.n_y, n_u=spec.n_u, hidden=spec.hidden, d=spec.d, u_limits=u_limits,
                  y_limits=spec.y_limits, seed=seed, max_epochs=max_epochs, n_w=1,
                  w_limits=(SPEED_LIMITS,), min_partial=spec.min_partial, input_sign=1.0,
                  stride=spec.stride, held_input=spec.held_input)
    ctl.fit(u, y, w)
    speeds = np.concatenate([np.ravel(x) for x in w])
    ctl.record.update({"speed_range_mps": [float(speeds.min()), float(speeds.max())],
                       "loop": loop, "vehicle": vehicle, "car": estimators.car_of(params),
                       "feedback": "gyro yaw rate" if loop == "yaw" else estimator,
                       "sweeps": [{"sweep": str(s), "manifest_sha256":
                                   datasets.manifest_sha256(s)} for s in sweeps]})
    return ctl


def identify_all(sweeps: list[str], out_dir, vehicle: str = "seed000",
                 estimator: str = "narx-slip", seed: int = 0, loops=tuple(LOOPS)) -> dict:
    """Identify every loop and write ``out_dir/LOOP/`` model directories; returns a record
    per loop (validation R and MSE, epochs)."""
    out = {}
    for loop in loops:
        ctl = identify(sweeps, loop, vehicle, estimator, seed)
        ctl.save(Path(out_dir) / loop)
        out[loop] = {k: ctl.record[k] for k in ("val_r", "val_mse_plant", "test_r2", "epochs",
                                                "best_epoch", "samples", "stop_reason")}
    atomic.write(Path(out_dir) / "identification.json", lambda p: jsonio.write(p, out, indent=1))
    return out
