"""``mjslip estimator train|eval``: fit an estimator on sweeps, or score one on them.

    mjslip estimator train NAME SWEEP... --out DIR [--scenarios A,B] [--seed S]
                           [--no-mu] [--hidden H] [--restarts K] [--stride N]
                           [--cut-manoeuvres] [--vehicle NAME]
    mjslip estimator eval NAME_OR_DIR SWEEP... [--scenarios A,B] [--vehicle NAME] [--json]

``train`` reads the episodes of the sweeps (those that lost control are
left out and counted), optionally only some scenarios and cut to their
manoeuvres as seed 001's protocol does (``--cut-manoeuvres``, the rule of
``mjslip.lab.sideslip.protocol.manoeuvre``), fits the registered estimator
NAME with seed S and writes a model directory (``mjslip.estimators.save``)
that records the sweeps' manifest checksums. ``eval`` prints each
episode's RMSE per output (estimate against the ground truth it names)
and the median and worst over episodes.
"""

from __future__ import annotations

import statistics
from pathlib import Path

import numpy as np

from mjslip import estimators
from mjslip.errors import UserError
from mjslip.lab.datasets import from_sweep
from mjslip.vehicle import vehicles
from mjslip.vehicle.world import preset_params


def load_episodes(sweeps: list[str], scenarios: list[str] | None, cut: bool = False):
    """Episodes of the sweeps (lost control left out), and a record of where they came from."""
    from mjslip.lab.sideslip.protocol import manoeuvre

    episodes, sources = [], []
    for path in sweeps:
        data = from_sweep(path, scenarios)
        episodes += [manoeuvre(ep) if cut else ep for ep in data.episodes]
        sources.append({"sweep": str(Path(path)), "manifest_sha256": data.manifest_sha256,
                        "episodes": len(data.episodes), "lost_control": len(data.lost_control)})
    if not episodes:
        raise UserError(f"no usable episodes in {', '.join(sweeps)}"
                        + (f" for scenarios {', '.join(scenarios)}" if scenarios else ""))
    return episodes, sources


def context_for(episodes, vehicle: str | None) -> estimators.EstimatorContext:
    t = episodes[0]["t_s"]
    return estimators.EstimatorContext(preset_params(vehicle or vehicles.DEFAULT),
                                       float(t[1] - t[0]))


def train(name: str, sweeps: list[str], out: str, scenarios=None, seed: int = 0,
          no_mu: bool = False, hidden: int | None = None, restarts: int = 1,
          stride: int | None = None, cut: bool = False, vehicle: str | None = None) -> dict:
    cls = estimators.REGISTRY.get(name, "estimator")
    if not cls.trainable:
        raise UserError(f"estimator {name!r} is not trained (it has no fit); trained ones: "
                        + ", ".join(n for n, c in estimators.REGISTRY.items() if c.trainable))
    if estimators.model_dir.is_model_dir(out) or (Path(out).is_dir() and any(Path(out).iterdir())):
        raise UserError(f"--out {out}: exists and is not empty; a model is written into a new "
                        "directory")
    episodes, sources = load_episodes(sweeps, scenarios, cut)
    context = context_for(episodes, vehicle)
    options = {} if hidden is None else {"hidden": hidden}
    est = cls(context, **options)
    if no_mu:
        est = cls(context, inputs=tuple(c for c in est.inputs if c != "sensor_mu"), **options)
    fit_options = {"seed": seed, "restarts": restarts}
    if stride is not None:
        fit_options["stride"] = stride
    try:
        record = est.fit(episodes, **fit_options)
    except ValueError as exc:
        raise UserError(f"estimator {name}: {exc}") from None
    estimators.save(est, out, training={"sweeps": sources, "scenarios": scenarios,
                                        "cut_manoeuvres": cut, "vehicle": vehicle
                                        or vehicles.DEFAULT, **fit_options})
    return {"model": str(out), "estimator": name, "inputs": list(est.inputs),
            **{k: v for k, v in record.items() if k != "history"}}


def evaluate(name_or_dir: str, sweeps: list[str], scenarios=None,
             vehicle: str | None = None) -> dict:
    """Each episode's RMSE per output, with the estimator built for the episode's own car
    (a shipped name: that car's shipped model; a model directory trained for another car:
    the episode is refused, listed under ``skipped`` with the reason, and scored nowhere).
    ``summary`` has one group per vehicle and noise model: episodes of different cars or
    sensor sets are never folded into one median. ``vehicle``: only that car's episodes."""
    episodes, sources = load_episodes(sweeps, scenarios)
    if vehicle is not None:
        vehicles.get(vehicle)
        episodes = [ep for ep in episodes if ep.vehicle == vehicle]
        if not episodes:
            raise UserError(f"--vehicle {vehicle}: no episode of it in {', '.join(sweeps)}")
    dt = float(episodes[0]["t_s"][1] - episodes[0]["t_s"][0])
    built, rows, skipped = {}, [], []
    for ep in episodes:
        if ep.vehicle not in built:
            context = estimators.EstimatorContext(preset_params(ep.vehicle), dt)
            try:
                built[ep.vehicle] = estimators.make(name_or_dir, context)
            except UserError as exc:
                built[ep.vehicle] = exc
        est = built[ep.vehicle]
        if isinstance(est, UserError):
            skipped.append({"episode": ep.id, "vehicle": ep.vehicle, "noise": ep.noise,
                            "reason": str(est)})
            continue
        pred = est.predict(estimators.inputs_of(ep.columns, est.inputs))
        row = {"episode": ep.id, "vehicle": ep.vehicle, "noise": ep.noise}
        for j, out in enumerate(est.outputs):
            err = pred[:, j] - ep[estimators.truth_of(out)]
            scale = np.degrees(1.0) if out.endswith("_rad") else 1.0
            row[out] = float(np.sqrt(np.mean(err ** 2)) * scale)
        rows.append(row)
    if not rows:
        raise UserError(f"estimator {name_or_dir}: no episode it can score: "
                        + skipped[0]["reason"])
    outputs = [k for k in rows[0] if k not in ("episode", "vehicle", "noise")]
    groups = sorted({(r["vehicle"], r["noise"]) for r in rows})
    summary = []
    for car, noise in groups:
        members = [r for r in rows if (r["vehicle"], r["noise"]) == (car, noise)]
        summary.append({"vehicle": car, "noise": noise, "episodes": len(members),
                        **{out: {"median": statistics.median(r[out] for r in members),
                                 "max": max(r[out] for r in members)} for out in outputs}})
    units = {out: "deg" if out.endswith("_rad") else "1" for out in outputs}
    return {"estimator": name_or_dir, "rmse_units": units, "episodes": rows,
            "summary": summary, "skipped": skipped, "sweeps": sources}
