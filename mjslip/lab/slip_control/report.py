"""The slip-control experiment's ``report.md`` and figures, from its tables."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjslip import atomic
from mjslip.constants import WHEELS
from mjslip.protocols.scenario import load
from mjslip.runs import run
from mjslip.runs.plan import make_plan
from mjslip.tables import markdown as markdown_table

TRACE_RUNS = (("straight-accel-low-mu", None, 0.3), ("straight-braking", 100.0, 0.3))


def verdict(met: bool | None) -> str:
    """A goal's verdict word: met, MISSED, or n/a where the grid cannot evaluate it."""
    return "n/a" if met is None else "met" if met else "MISSED"


def _fmt(cell, scale=1.0, digits=3) -> str:
    if cell is None:
        return "-"
    med, lo, hi = (cell[k] * scale for k in ("median", "min", "max"))
    if lo == hi:
        return f"{med:.{digits}g}"
    return f"{med:.{digits}g} [{lo:.{digits}g}, {hi:.{digits}g}]"


def figures(out: Path, histories: dict, vehicle: str, configs, models: Path) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    loops = list(histories)
    fig, axes = plt.subplots(1, len(loops), figsize=(4.2 * len(loops), 4), squeeze=False)
    for ax, loop in zip(axes[0], loops):
        h = histories[loop]
        t, p = np.asarray(h["target"]), np.asarray(h["prediction"])
        r = float(np.corrcoef(t, p)[0, 1])
        ax.plot(t, p, ".", ms=2, alpha=0.4)
        lim = [min(t.min(), p.min()), max(t.max(), p.max())]
        ax.plot(lim, lim, "k-", lw=0.8)
        ax.set(title=f"{loop}: validation R = {r:.4f}", xlabel="target y(k+d)",
               ylabel="NARMA-L2 f + g u")
    fig.suptitle("Identification regression (seed 000 Fig. 6 reports R = 0.999)")
    fig.tight_layout()
    _save(fig, out / "identification_regression.png")
    plt.close(fig)

    fig, axes = plt.subplots(1, len(loops), figsize=(4.2 * len(loops), 4), squeeze=False)
    for ax, loop in zip(axes[0], loops):
        h = histories[loop]
        train, val = np.asarray(h["train_mse"]), np.asarray(h["val_mse"])
        best = int(np.nanargmin(val))
        ax.semilogy(train, label="train")
        ax.semilogy(val, label="validation")
        ax.plot(best, val[best], "o", color="k", label=f"best {val[best]:.3g} (epoch {best})")
        ax.set(title=loop, xlabel="epoch", ylabel="MSE (normalised units)")
        ax.legend(fontsize=8)
    fig.suptitle("MSE against epoch (seed 000 Fig. 7: best validation MSE 5.8e-10)")
    fig.tight_layout()
    _save(fig, out / "identification_mse.png")
    plt.close(fig)

    from mjslip.vehicle.peak_slip import PeakSlip
    fig, axes = plt.subplots(2, len(TRACE_RUNS), figsize=(6.5 * len(TRACE_RUNS), 6.5),
                             sharex="col", squeeze=False)
    for j, (scenario, speed, mu) in enumerate(TRACE_RUNS):
        for controller, estimator in configs:
            plan = make_plan(load(scenario, speed_kmh=speed, mu=mu, vehicle=vehicle), 0,
                             controller, estimator, controller_models=models)
            log = run.simulate(plan).as_dict()
            wheel = "rl" if plan.params.drive_front_share < 1 else "fl"
            line, = axes[0, j].plot(log["t_s"], log[f"slip_ratio_{wheel}"], label=controller,
                                    lw=1.0)
            axes[1, j].plot(log["t_s"], log["vx_mps"], label=controller, lw=1.0)
            # The score's target: the peak-slip map at the wheel's true friction and load.
            i = WHEELS.index(wheel)
            mus = np.stack([log[f"mu_{w}"] for w in WHEELS])
            loads = np.stack([log[f"fz_{w}_n"] for w in WHEELS])
            targets = PeakSlip(plan.params).table(mus, loads)[0 if "accel" in scenario else 1]
            axes[0, j].plot(log["t_s"], targets[i], color=line.get_color(), lw=0.6, ls="--")
        low, high = (-0.05, 0.3) if "accel" in scenario else (-0.3, 0.05)
        axes[0, j].set(title=f"{scenario}, mu {mu}, seed 0", ylabel=f"slip ratio {wheel}",
                       ylim=(low, high))
        axes[1, j].set(xlabel="t, s", ylabel="vx, m/s")
        axes[0, j].legend(fontsize=8, loc="upper right")
    fig.suptitle("dashed: each run's peak-slip target; the driver alone spins or locks off "
                 "the scale", fontsize=9)
    fig.tight_layout()
    _save(fig, out / "closed_loop_slip.png")
    plt.close(fig)
    return ["identification_regression.png", "identification_mse.png", "closed_loop_slip.png"]


def _save(fig, path: Path) -> None:
    atomic.write_figure(path, fig, dpi=110)


def write(out: Path, tables: dict, histories: dict, configs, models: Path) -> None:
    """report.md and the figures; ``configs``: the (controller, estimator) pairs whose slip
    traces are drawn, on the identified loops in ``models`` (``RunPlan.controller_models``)."""
    names = figures(out, histories, tables["vehicle"], configs, models)
    lines = [f"# Slip control: NARMA-L2 against the baselines ({tables['vehicle']}"
             f"{', quick grid' if tables['quick'] else ''})", "",
             "Reproduce: `mjslip experiment slip-control --out DIR"
             f"{' --quick' if tables['quick'] else ''} --vehicle {tables['vehicle']}`.", "",
             "## Identification (on the estimator's slip ratios, validation split)", ""]
    rows = []
    for loop, r in tables["identification"].items():
        s = r["identification"]
        bands = ", ".join(f"{k}: {v:.4f}" for k, v in s["one_step_rms_by_speed_mps"].items())
        rows.append([loop, r["d"], r["n_y"], r["n_u"], r["hidden"], f"{s['one_step_rms']:.4f}",
                     f"{s['r_levels']:.4f}", f"{s['r_increments']:.3f}", bands,
                     f"{r['epochs']} ({r['best_epoch']})", r["samples"]])
    lines.append(markdown_table(("loop", "d", "n_y", "n_u", "hidden",
                                 "d-step error (slip ratio)", "R, levels", "R, increments",
                                 "d-step error by speed, m/s", "epochs (best)", "samples"),
                                rows))
    lines += ["", "Seed 000 reports R = 0.999 and a best validation MSE of 5.8e-10 (its units "
              "and signals are not stated). Here each loop is a wheel on its actuator (the "
              "motor's drive torque, the modulator's brake torque, per R Fz_hat) to its slip "
              "velocity, d ticks ahead (the d its closed loop chose on the tuning road, "
              "mu 0.6: the table's), 2 delayed plant outputs (its Table 1) and 1 delayed "
              "input; 8 hidden units, not its 6; the errors (d-step) are in slip-ratio units "
              "on the estimator's slip ratios, whose own tick-to-tick noise grows as the car "
              "slows.", ""]
    choices = [[loop, h["d"], "-" if h["objective"] is None else f"{h['objective']:.4f}",
                f"{h['max_wheel_locked_s']:g}"]
               for loop, r in tables["identification"].items()
               for h in r.get("horizon_choice", [])]
    if choices:
        lines += ["Each loop's d, chosen by its closed loop on its part of the tuning protocol "
                  "(mu 0.6, seeds 0-2; braking: the stops' sum over ideal, traction: the RMS "
                  "slip error; '-': a wheel locked past the protocol's limit):", "",
                  markdown_table(("loop", "d", "objective", "longest lock, s"), choices), ""]
    lines += ["## Closed loop (median [min, max] over seeds)", "",
              markdown_table(
                  ("scenario", "km/h", "mu", "controller", "feedback", "cones", "passed", "lost",
                   "peak abs beta, deg", "max lateral dev, m", "RMS slip error",
                   "max locked, s", "time to speed, s", "stopping distance, m"),
                  [[e["scenario"], f"{e['speed_kmh']:g}", f"{e['mu']:g}", e["controller"],
                    e["feedback"], _fmt(e["cones_hit"]), _fmt(e["passed"]),
                    _fmt(e["lost_control"]), _fmt(e["peak_abs_beta_rad"], np.degrees(1.0)),
                    _fmt(e["max_lateral_deviation_m"]), _fmt(e["slip_rms_error"]),
                    _fmt(e["max_wheel_locked_s"]), _fmt(e["time_to_speed_s"]),
                    _fmt(e["stopping_distance_m"], digits=4)] for e in tables["closed_loop"]])]
    lines += ["", "## Goals", ""]
    for g in tables["goals"]:
        value = g["value"]
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        extra = {k: v for k, v in g.items() if k not in ("goal", "value", "met")}
        lines.append(f"- **{verdict(g['met'])}**: {g['goal']}: {shown}"
                     + (f" ({extra})" if extra else ""))
    lines += ["", "## Figures", ""] + [f"![{n}]({n})" for n in names]
    text = "\n".join(lines) + "\n"
    atomic.write(out / "report.md", lambda p: p.write_text(text))
