"""``wheels.png``: per-wheel slip, forces, load and friction (see ``mjslip.runs.plots``)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from mjslip.constants import WHEELS
from mjslip.runs import metrics
from mjslip.runs.plots.facts import SLIP_CLIP, WHEEL_COLOURS, draw_events, events, events_legend, title


# --- wheels.png ------------------------------------------------------------------------------

def slip_axis(ax, t, series: dict[str, np.ndarray], what: str = "slip ratio") -> str | None:
    """Clip a slip-ratio axis to +-SLIP_CLIP when a series goes beyond; returns the stated clip
    (also the panel's title), None when everything fits."""
    peak = {name: np.nanmax(np.abs(y), initial=0.0) for name, y in series.items()}
    name = max(peak, key=peak.get)
    if peak[name] <= SLIP_CLIP:
        return None
    ax.set_ylim(-SLIP_CLIP, SLIP_CLIP)
    i = int(np.nanargmax(np.abs(series[name])))
    text = (f"axis clipped to [-{SLIP_CLIP:g}, {SLIP_CLIP:g}]: |{what}| reaches "
            f"{peak[name]:.3g} ({name}, t = {t[i]:.2f} s)")
    ax.set_title(text, fontsize=8, loc="left")
    return text


WHEEL_PANELS = (("slip_ratio_{w}", 1.0, "slip ratio [-]"),
                ("slip_angle_{w}_rad", np.degrees(1.0), "slip angle [deg]"),
                ("fx_{w}_n", 1e-3, "Fx [kN]"), ("fy_{w}_n", 1e-3, "Fy [kN]"),
                ("fz_{w}_n", 1e-3, "Fz [kN]"), ("mu_{w}", 1.0, "mu under the wheel [-]"))


def wheels(log, plan, end: dict | None = None) -> Figure:
    t = log["t_s"]
    evs, notes = events(log, plan)
    moving = np.hypot(log["vx_mps"], log["vy_mps"]) > metrics.MOVING_SPEED_MPS
    estimated = [w for w in WHEELS if f"slip_ratio_hat_{w}" in log]
    fig = Figure(figsize=(14, 14 if estimated else 11), layout="constrained")
    ax = fig.subplots(4 if estimated else 3, 2, sharex=True)
    for a, (column, scale, label) in zip(ax.flat, WHEEL_PANELS):
        for w in WHEELS:
            y = log[column.format(w=w)] * scale
            if column.startswith("slip"):  # undefined at rest
                y = np.where(moving, y, np.nan)
            a.plot(t, y, color=WHEEL_COLOURS[w], lw=1, label=w)
        a.set_ylabel(label)
    truth = {w: np.where(moving, log[f"slip_ratio_{w}"], np.nan) for w in WHEELS}
    slip_axis(ax[0, 0], t, truth)
    ax[2, 1].plot(t, log["sensor_mu"], ":", color="k", lw=1, label="friction sensor")
    top = max(np.nanmax([log[f"mu_{w}"] for w in WHEELS] + [log["sensor_mu"]]), 0.1)
    ax[2, 1].set_ylim(0, 1.1 * top)  # from zero: a 1.000 vs 1.005 offset is not a change
    if estimated:
        _slip_estimates(ax[3], log, plan, truth, estimated)
    for a in ax.flat:
        a.grid(alpha=0.3)
        draw_events(a, evs)
    for a in ax[-1]:
        a.set_xlabel("t [s]")
    handles = [Line2D([], [], color=WHEEL_COLOURS[w], label=w) for w in WHEELS]
    if estimated:
        handles.append(Line2D([], [], color="0.3", ls="--", label=f"estimate ({plan.estimator})"))
    handles.append(Line2D([], [], color="k", ls=":", label="friction sensor (mu panel)"))
    fig.legend(handles=handles, loc="outside right upper", fontsize=9, title="slip not drawn\n"
               f"below {metrics.MOVING_SPEED_MPS:g} m/s", title_fontsize=8)
    events_legend(fig, evs, notes)
    fig.suptitle(title(plan, end))
    return fig


def _slip_estimates(row, log, plan, truth, estimated) -> None:
    """The estimator's slip ratios over the truth (thin), and their error, on their own
    panels: a noisy estimate would hide a small true slip on a shared axis."""
    t = log["t_s"]
    hats = {w: np.where(np.isfinite(truth[w]), log[f"slip_ratio_hat_{w}"], np.nan)
            for w in estimated}
    errors = {w: hats[w] - truth[w] for w in estimated}
    for w in estimated:
        row[0].plot(t, truth[w], color=WHEEL_COLOURS[w], lw=0.6, alpha=0.6)
        row[0].plot(t, hats[w], "--", color=WHEEL_COLOURS[w], lw=0.9, label=f"{w} estimate")
        row[1].plot(t, errors[w], color=WHEEL_COLOURS[w], lw=0.8, label=f"{w} error")
    row[0].set_ylabel("slip ratio estimate [-]")
    row[1].set_ylabel("slip ratio estimate - truth [-]")
    slip_axis(row[0], t, hats, "estimate")
    rms = ", ".join(f"{w} {np.sqrt(np.nanmean(errors[w] ** 2)):.3g}" for w in estimated)
    if slip_axis(row[1], t, errors, "error") is None:
        row[1].set_title(f"RMS error: {rms}", fontsize=8, loc="left")
