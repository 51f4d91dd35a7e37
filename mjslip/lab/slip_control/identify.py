"""Identification of the NARMA-L2 slip loops from ``random-slip`` sweeps.

Each loop is a wheel on its actuator, d = 1: the torque the wheel had over a tick per its
estimated R Fz_hat (braking: the modulator's brake torque, from ``straight-braking``;
traction: the motor's drive torque on the driven wheels, from ``straight-accel-low-mu``)
-> its slip velocity kappa_hat max(vx, 0.5), with the speed as exogenous input, down to
``WHEEL_MIN_SPEED_MPS`` (``wheel_records``).

The outputs are what the loop will feed back: the estimator's slip ratios, computed from
each episode's logged sensors (``Estimator.predict``, the same numbers the running
estimator gives), not the ground truth; the wheels' records are records of one shared
model. Each model's record carries ``identification`` (``scores``): the one-step error in
slip-ratio units, R on the levels and on the increments, on the validation split.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from mjslip import atomic, estimators, jsonio
from mjslip.constants import WHEELS
from mjslip.controllers.car_loops import DEFAULT_ESTIMATOR
from mjslip.controllers.narma_car import PLANTS, SLIP_SPEED_FLOOR_MPS
from mjslip.controllers.narma_l2 import NarmaL2
from mjslip.errors import UserError
from mjslip.estimators import EstimatorContext, inputs_of
from mjslip.lab import datasets
from mjslip.learning import model_dir
from mjslip.protocols.scenario import load
from mjslip.runs.plan import make_plan

SPEED_LIMITS = (0.0, 40.0)
WHEEL_MIN_SPEED_MPS = 0.8
WHEEL_SETTLE_TICKS = 5
U_LIMITS = {"braking": (-1.6, 0.0), "traction": (0.0, 1.6)}
"""The slip loops' input ranges, torque per R Fz_hat (``random-slip`` levels reach 1.3 times
the grip on the nominal friction)."""


@dataclasses.dataclass(frozen=True)
class Loop:
    name: str
    d: int
    n_u: int
    y_limits: tuple[float, float]
    """The slip velocity's range, m/s (the braking loop's negative)."""
    n_y: int = 2
    hidden: int = 8
    min_partial: float = 0.0
    stride: int = 2
    """Every stride-th sample trains (neighbouring ticks say almost the same)."""
    held_input: bool = False


LOOPS = {
    "traction": Loop("traction", d=1, n_u=1, y_limits=(-1.0, 3.0)),
    "braking": Loop("braking", d=1, n_u=1, y_limits=(-3.0, 1.0)),
}


SCENARIOS = {"traction": "straight-accel-low-mu", "braking": "straight-braking"}


def params_of(vehicle: str):
    return make_plan(load("straight", vehicle=vehicle)).params


def wheel_records(episodes, params, estimator: str, loop: str) -> tuple[list, list, list]:
    """(u, y, w) records of a slip loop on its actuator, from ``random-slip`` episodes.

    u(k): the torque the wheel had over tick k per R Fz_hat(k) (braking: minus the brake
    torque of the ECU's pressure model, ``brake_torque_{w}_nm``; traction: the motor's drive
    torque, ``drive_torque_{w}_nm``; both logged in row k after the tick's actuation, a
    controller reads the brake's at k + 1); y(k): the slip velocity kappa_hat
    max(vx, ``SLIP_SPEED_FLOOR_MPS``), m/s; w: vx. Records: the stretches of the loop's
    mode (braking: the master cylinder pressurised; traction: a driven wheel under drive,
    no brake) above ``WHEEL_MIN_SPEED_MPS``, less their first ``WHEEL_SETTLE_TICKS``."""
    from mjslip.vehicle.brakes import BRAKING_MASTER_NM
    from mjslip.vehicle.peak_slip import PeakSlip
    peak = PeakSlip(params)
    est = None
    us, ys, ws = [], [], []
    for ep in episodes:
        t, vx = ep["t_s"], ep["sensor_vx_mps"]
        if est is None:
            est = estimators.make(estimator, EstimatorContext(params, float(t[1] - t[0])))
        slip = est.predict(inputs_of(ep.columns, est.inputs))
        grip = params.wheel_radius_m * peak.estimated_loads_over(ep["imu_ax_mps2"],
                                                                 ep["imu_ay_mps2"])
        moving = (vx > WHEEL_MIN_SPEED_MPS) & np.r_[vx[1:] > WHEEL_MIN_SPEED_MPS, False]
        for i, w in enumerate(WHEELS):
            braked = ep[f"brake_master_torque_{w}_nm"] > BRAKING_MASTER_NM
            if loop == "braking":
                u = -ep[f"brake_torque_{w}_nm"] / grip[:, i]
                mode = braked
            elif params.driven[i]:
                u = ep[f"drive_torque_{w}_nm"] / grip[:, i]
                mode = (ep[f"torque_cmd_{w}_nm"] > 0) & ~braked
            else:
                continue
            y = slip_velocity(slip[:, est.outputs.index(f"slip_ratio_hat_{w}")], vx)
            edges = np.flatnonzero(np.diff(np.r_[0, (mode & moving).astype(np.int8), 0]))
            for a, b in zip(edges[::2], edges[1::2]):
                a += WHEEL_SETTLE_TICKS
                if b - a >= 20:
                    us.append(u[a:b])
                    ys.append(y[a:b])
                    ws.append(vx[a:b, None])
    if not us:
        raise UserError(f"identify {loop}: no usable records (sweeps of the random-slip "
                        f"controller on {SCENARIOS[loop]} are needed)")
    return us, ys, ws


def slip_velocity(slip_ratio, vx):
    """The slip loops' output: kappa max(vx, SLIP_SPEED_FLOOR_MPS), m/s."""
    return np.asarray(slip_ratio) * np.maximum(vx, SLIP_SPEED_FLOOR_MPS)


def scores(ctl: NarmaL2, u, y, w) -> dict:
    """One-step (d-step) error in slip-ratio units, R on the levels and R on the increments
    y(k+d) - y(k), on the validation split of the loop's own records; with the error by
    speed band (the estimate's tick-to-tick noise grows as the car slows)."""
    phi, uk, target = ctl.regressors(u, y, w)
    pred = ctl._y_of(ctl._predict_n(phi, uk))
    y_d, y_k = ctl._y_of(target), ctl._y_of(phi[:, 0])
    lo, hi = SPEED_LIMITS
    speed = lo + (phi[:, ctl.n_y + ctl.n_u] + 1.0) * (hi - lo) / 2.0
    per = np.maximum(speed, SLIP_SPEED_FLOOR_MPS)
    pred, y_d, y_k = pred / per, y_d / per, y_k / per
    from mjslip.learning.network import split_indices
    val = split_indices(len(target), ctl.seed).val
    err = pred[val] - y_d[val]
    bands = {}
    for a, b in ((1, 5), (5, 10), (10, 20), (20, 40)):
        s = val[(speed[val] >= a) & (speed[val] < b)]
        if len(s):
            bands[f"{a}-{b}"] = float(np.sqrt(np.mean((pred[s] - y_d[s]) ** 2)))
    return {"one_step_rms": float(np.sqrt(np.mean(err ** 2))),
            "r_levels": float(np.corrcoef(pred[val], y_d[val])[0, 1]),
            "r_increments": float(np.corrcoef(pred[val] - y_k[val], y_d[val] - y_k[val])[0, 1]),
            "one_step_rms_by_speed_mps": bands}


def identify(sweeps: list[str], loop: str, vehicle: str = "seed000",
             estimator: str = DEFAULT_ESTIMATOR, seed: int = 0,
             max_epochs: int = 300, d: int | None = None) -> NarmaL2:
    """One loop's NARMA-L2, identified on the sweeps' episodes of its scenario, d ticks
    ahead (default the loop's ``Loop.d``), in the plain form y(k+d) = f + g u(k): on the
    wheel's applied torque (ramped by the modulator, lagged by the motor) the held-input form
    keeps few windows (the bmw320i's traction data 8 693 samples of 37 677) and lost in
    closed loop (docs/control.md)."""
    params = params_of(vehicle)
    episodes = []
    for sweep in sweeps:
        episodes += datasets.from_sweep(sweep, [SCENARIOS[loop]]).episodes
    if not episodes:
        raise UserError(f"identify {loop}: no {SCENARIOS[loop]} episodes in "
                        f"{', '.join(sweeps)} (random-slip sweeps of it are needed)")
    spec = LOOPS[loop]
    if d is not None:
        spec = dataclasses.replace(spec, d=int(d))
    u, y, w = wheel_records(episodes, params, estimator, loop)
    ctl = NarmaL2(n_y=spec.n_y, n_u=spec.n_u, hidden=spec.hidden, d=spec.d,
                  u_limits=U_LIMITS[loop], y_limits=spec.y_limits, seed=seed,
                  max_epochs=max_epochs, n_w=1, w_limits=(SPEED_LIMITS,),
                  min_partial=spec.min_partial, input_sign=1.0, stride=spec.stride,
                  held_input=spec.held_input)
    ctl.fit(u, y, w)
    speeds = np.concatenate([np.ravel(x) for x in w])
    ctl.record.update({"speed_range_mps": [float(speeds.min()), float(speeds.max())],
                       "loop": loop, "vehicle": vehicle, "car": estimators.car_of(params),
                       "feedback": estimator, "plant": PLANTS[loop],
                       "output": "slip velocity, m/s",
                       "input": f"{'brake' if loop == 'braking' else 'drive'} torque per "
                                "R Fz_hat",
                       "identification": scores(ctl, u, y, w),
                       "sweeps": [{"sweep": str(s), "manifest_sha256":
                                   datasets.manifest_sha256(s)} for s in sweeps]})
    return ctl


RECORD_KEYS = ("val_r", "val_mse_plant", "test_r2", "epochs", "best_epoch", "samples",
               "stop_reason", "identification", "horizon_choice")
"""What ``identification.json`` keeps of each loop's record."""
HORIZONS = (1, 2)
"""The d a slip loop's closed loop chooses from (``choose_horizon``): one tick is the wheel's
own response to its torque; a second holds the input over the modulator's or motor's next
tick as well."""


def choose_horizon(sweeps: list[str], loop: str, out_dir, vehicle: str = "seed000",
                   estimator: str = DEFAULT_ESTIMATOR, seed: int = 0, max_epochs: int = 300,
                   horizons=HORIZONS, protocol=None) -> NarmaL2:
    """The loop identified at each d of ``horizons`` and run in closed loop: ``narma-l2`` on
    the loop's part of its tuning protocol (``tune.score``: mu 0.6, not a scored road;
    ``protocol``: another ``tune.Protocol``) on ``vehicle``, with the other loops as in
    ``out_dir`` (else the shipped ones). Returns the model with the lowest objective (braking:
    the stops over the ideal one; traction: the RMS slip error) among the candidates within
    the protocol's lock limit,
    or, if none is, the one with the shortest lock (said on stderr); its record's
    ``horizon_choice`` holds each d's objective and scores."""
    import shutil
    import tempfile

    from mjslip.controllers.narma_l2 import vehicle_dir
    from mjslip.lab.slip_control import tune
    horizons = sorted({int(d) for d in horizons})
    if not horizons or horizons[0] < 1:
        raise UserError(f"--horizon {','.join(map(str, horizons))}: allowed: whole numbers "
                        ">= 1 (ticks ahead)")
    models = {d: identify(sweeps, loop, vehicle, estimator, seed, max_epochs, d)
              for d in horizons}
    if len(models) == 1:
        return models[horizons[0]]
    rows = []
    with tempfile.TemporaryDirectory(prefix="mjslip-horizon-") as tmp:
        base = Path(tmp) / f"narma-l2-{vehicle}"
        shipped = vehicle_dir(vehicle)
        if shipped.is_dir():
            shutil.copytree(shipped, base)
        base.mkdir(exist_ok=True)
        for other in Path(out_dir).iterdir() if Path(out_dir).is_dir() else ():
            if model_dir.is_model_dir(other) and other.name != loop:
                shutil.rmtree(base / other.name, ignore_errors=True)
                shutil.copytree(other, base / other.name)
        for d, ctl in models.items():
            shutil.rmtree(base / loop, ignore_errors=True)
            ctl.save(base / loop)
            row = tune.score("narma-l2", {}, vehicle=vehicle, models=tmp, how=protocol,
                             parts=(loop,))
            rows.append({"d": d, **{k: v for k, v in row.items() if k != "controller"}})
    best = min(rows, key=_rank)
    if best["objective"] is None:
        from mjslip import progress
        progress.line(f"identify {loop}: no horizon of {horizons} keeps every wheel within "
                      f"the protocol's lock limit; d={best['d']} locks the least "
                      f"({best['max_wheel_locked_s']:g} s)")
    chosen = models[best["d"]]
    chosen.record["horizon_choice"] = rows
    return chosen


def _rank(row: dict) -> tuple:
    """A horizon's rank: within the lock limit by the objective; else by the longest lock."""
    if row["objective"] is not None:
        return (0, row["objective"])
    return (1, row["max_wheel_locked_s"])


def identify_all(sweeps: list[str], out_dir, vehicle: str = "seed000",
                 estimator: str = DEFAULT_ESTIMATOR, seed: int = 0,
                 loops=tuple(LOOPS), max_epochs: int = 300, horizons=(1,)) -> dict:
    """Identify the loops and write ``out_dir/LOOP/`` model directories and
    ``out_dir/identification.json``, a record per loop in the directory (validation R and
    MSE, epochs, the one-step scores): the loops identified now replace theirs (their model
    directories too), the others' stay (each loop is identified from its own sweep, one
    command at a time). Returns the records of the loops identified now."""
    path = Path(out_dir) / "identification.json"
    kept = {}
    if path.is_file():
        try:
            kept = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise UserError(f"{path}: not valid JSON ({exc}); remove it to start it anew "
                            "(the model directories beside it are kept)") from None
        if not isinstance(kept, dict):
            raise UserError(f"{path}: not an identification record (expected an object "
                            "keyed by loop)")
    for loop in loops:  # before minutes of identification
        model_dir.check_writable(Path(out_dir) / loop, replace=True)
    out = {}
    for loop in loops:
        ctl = choose_horizon(sweeps, loop, out_dir, vehicle, estimator, seed, max_epochs,
                             horizons)
        ctl.save(Path(out_dir) / loop, replace=True)
        out[loop] = {k: ctl.record[k] for k in RECORD_KEYS if k in ctl.record}
        out[loop]["d"] = ctl.d
    records = {loop: kept[loop] for loop in LOOPS if loop in kept and loop not in out}
    records.update(out)
    atomic.write(path, lambda p: jsonio.write(p, {k: records[k] for k in LOOPS if k in records},
                                              indent=1))
    return out
