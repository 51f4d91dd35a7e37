"""Identification of the yaw-moment loop (``narma_yaw``) from sweeps of ``random-yaw``.

The plant is the car's yaw response to one braked wheel:

- output y: the gyro's yaw rate (rad/s), what the law feeds back;
- input u: the signed brake torque, sum over the left wheels' brake torque less the right
  wheels' (N m, ``brake_torque_{w}_nm``: the ECU's pressure model, what the brakes gave;
  positive turns the car to the left by the brake force's moment about the centre of mass,
  so g > 0: ``input_sign`` +1);
- exogenous w: the speed sensor's vx, the measured steer (the driver's), the friction
  sensor's mu and whether the braked wheel is a rear one (1) or a front one (0), since a
  rear wheel's brake also takes lateral force from the axle that holds the car's yaw and a
  front wheel's from the axle that turns it: the same torque moves the yaw rate by different
  amounts (the law knows which axle it brakes).

Records are each episode's stretch above ``MIN_SPEED_MPS`` up to the first tick where the
sideslip (the logged truth: a choice of data, offline, never an input) passes
``BETA_CUT_RAD``: past it the car is spinning, where no stability control works, and in
the identification sweeps (the bare driver, random brakes, sine with dwell and slaloms up
to 100 km/h) more than half the episodes lose control in the end, so they are cut rather
than left out. ``validate`` scores a model on
other sweeps (another seed of the excitation, other speeds and friction): the d-step
prediction's RMS error and the regression R on the levels y(k+d) and on the increments
y(k+d) - y(k) (a model that predicts y(k+d) = y(k) has a high R on levels and none on
increments).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjslip import atomic, estimators, jsonio
from mjslip.constants import WHEELS
from mjslip.controllers.narma_l2 import NarmaL2
from mjslip.controllers.narma_yaw import LOOP, PLANT
from mjslip.errors import UserError
from mjslip.lab import datasets
from mjslip.lab.slip_control.identify import params_of

MIN_SPEED_MPS = 5.0
BETA_CUT_RAD = 0.15
Y_LIMITS = (-1.2, 1.2)
U_LIMITS_NM = (-2500.0, 2500.0)
W_LIMITS = ((0.0, 40.0), (-0.2, 0.2), (0.0, 1.2), (0.0, 1.0))
W_NAMES = ("sensor_vx_mps", "sensor_steer_rad", "sensor_mu", "rear")
N_Y, N_U, HIDDEN = 2, 2, 8
LEFT = np.array([1.0, -1.0, 1.0, -1.0])
REAR = np.array([0.0, 0.0, 1.0, 1.0])


def plant_input(brake_nm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u, rear flag) of brake torques (..., 4) in N m: u = left less right; the flag 1
    where the rear wheels carry more of the brake torque than the front ones."""
    brake_nm = np.asarray(brake_nm, dtype=float)
    rear = (brake_nm @ REAR > brake_nm @ (1.0 - REAR)).astype(float)
    return brake_nm @ LEFT, rear


def new_model(d: int = 2, seed: int = 0, max_epochs: int = 300, hidden: int = HIDDEN) -> NarmaL2:
    """An unidentified model of the loop's shape (the module doc's input, output and w)."""
    return NarmaL2(n_y=N_Y, n_u=N_U, hidden=hidden, d=d, u_limits=U_LIMITS_NM,
                   y_limits=Y_LIMITS, seed=seed, max_epochs=max_epochs, n_w=len(W_LIMITS),
                   w_limits=W_LIMITS, min_partial=0.02, input_sign=1.0)


def records(episodes) -> tuple[list, list, list]:
    """(u, y, w) record lists from the episodes (anything that maps log column names to
    arrays: a sweep's ``Episode``, a log's columns), each one's stretches above the speed."""
    us, ys, ws = [], [], []
    for ep in episodes:
        brake = np.stack([ep[f"brake_torque_{w}_nm"] for w in WHEELS], axis=1)
        u, rear = plant_input(brake)
        w = np.column_stack([ep[c] for c in W_NAMES[:-1]] + [rear])
        moving = ep["sensor_vx_mps"] > MIN_SPEED_MPS
        sliding = np.flatnonzero(np.abs(ep["beta_rad"]) > BETA_CUT_RAD)
        if len(sliding):
            moving[sliding[0]:] = False
        edges = np.flatnonzero(np.diff(np.r_[0, moving.astype(np.int8), 0]))
        for a, b in zip(edges[::2], edges[1::2]):
            if b - a > 50:
                us.append(u[a:b])
                ys.append(ep["imu_yaw_rate_radps"][a:b])
                ws.append(w[a:b])
    if not us:
        raise UserError("identify yaw-moment: no usable records (sweeps of the random-yaw "
                        "controller above 5 m/s are needed)")
    return us, ys, ws


def _episodes(sweeps) -> list:
    found = []
    for sweep in sweeps:
        found += datasets.from_sweep(sweep, keep_lost_control=True).episodes
    if not found:
        raise UserError(f"identify yaw-moment: no usable episodes in {', '.join(map(str, sweeps))}")
    return found


def identify(sweeps: list, vehicle: str = "seed000", d: int = 2, seed: int = 0,
             max_epochs: int = 300, hidden: int = HIDDEN) -> NarmaL2:
    """The yaw-moment loop's NARMA-L2 identified on the sweeps' episodes of one vehicle."""
    params = params_of(vehicle)
    episodes = [e for e in _episodes(sweeps) if e.vehicle == vehicle]
    u, y, w = records(episodes)
    model = new_model(d, seed, max_epochs, hidden).fit(u, y, w)
    speeds = np.concatenate([x[:, 0] for x in w])
    model.record.update({"loop": LOOP, "plant": PLANT, "vehicle": vehicle,
                         "car": estimators.car_of(params), "feedback": "gyro yaw rate",
                         "input": "brake torque, left wheels less right, N m",
                         "exogenous": list(W_NAMES),
                         "speed_range_mps": [float(speeds.min()), float(speeds.max())],
                         "sweeps": [{"sweep": str(s), "manifest_sha256":
                                     datasets.manifest_sha256(s)} for s in sweeps]})
    return model


def validate(model: NarmaL2, sweeps: list, vehicle: str | None = None) -> dict:
    """The model's d-step prediction on the sweeps' episodes: RMS error (rad/s) and R on the
    levels y(k+d) and on the increments y(k+d) - y(k), over the samples inside its limits."""
    episodes = [e for e in _episodes(sweeps) if vehicle is None or e.vehicle == vehicle]
    u, y, w = records(episodes)
    phi, uk, target = model.regressors(u, y, w)
    f, g = model._f_g(model.params, phi)
    lo, hi = model.y_limits
    scale = (hi - lo) / 2.0
    pred, level = lo + (f + g * uk + 1.0) * scale, lo + (target + 1.0) * scale
    now = lo + (phi[:, 0] + 1.0) * scale
    return {"samples": int(len(level)), "d": model.d,
            "rms_error_radps": float(np.sqrt(np.mean((pred - level) ** 2))),
            "r_levels": float(np.corrcoef(pred, level)[0, 1]),
            "r_increments": float(np.corrcoef(pred - now, level - now)[0, 1]),
            "rms_increment_radps": float(np.sqrt(np.mean((level - now) ** 2)))}


def identify_to(out_dir, sweeps: list, vehicle: str = "seed000", d: int = 2, seed: int = 0,
                validation: list | None = None) -> dict:
    """Identify, write ``out_dir`` (a model directory) and its ``identification.json``
    beside the model (validation figures on ``validation`` sweeps where given)."""
    model = identify(sweeps, vehicle, d, seed)
    result = {k: model.record[k] for k in ("val_r", "val_mse_plant", "test_r2", "epochs",
                                           "best_epoch", "samples", "stop_reason")}
    if validation:
        result["validation"] = validate(model, validation, vehicle)
        result["validation"]["sweeps"] = [str(s) for s in validation]
        model.record["validation"] = result["validation"]
    model.save(out_dir)
    atomic.write(Path(out_dir) / "identification.json",
                 lambda p: jsonio.write(p, result, indent=1))
    return result
