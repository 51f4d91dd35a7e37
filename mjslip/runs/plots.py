"""Plots of a run: what the test was and what the car did.

- ``overview.png``: the course (road edges, lanes, cones with the hit ones
  marked, ISO 3888 gates, reference and driven path, traffic) at a stretched
  y scale that the axis label states; steering (command and road-wheel
  angle, steering-wheel angle on the right axis), speed, beta unwrapped,
  yaw rate, ay and the offset from the reference path; the test's markers
  (FMVSS 126 BOS, COS, 1.00 s / 1.75 s after COS with the yaw-rate ratio
  limits, the 1.07 s displacement; ISO 3888 gate passages; the stopping
  distance of a braking run; loss of control) on every time panel.
- ``wheels.png``: per wheel slip ratio (axis clipped to +-1.1 when a wheel
  goes beyond, the clip stated), slip angle, Fx, Fy, Fz and mu.
- ``track.png``: the friction map with a legend, cones, traffic paths with
  time marks.

Estimates (``beta_hat_rad``, ``slip_ratio_hat_*``) are drawn beside the
ground truth whenever the log has them. Every per-test mark comes from the
run's metrics (``mjslip.runs.metrics``, ``fmvss126``), never from a rule of
its own. ``overview``, ``wheels`` and ``track`` return the figures;
``plot_run`` and ``plot_track`` write them. Figures are made with
``matplotlib.figure.Figure`` directly (no pyplot): no backend is chosen and
nothing global is set.
"""

from __future__ import annotations

import dataclasses
import types
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon, Rectangle

from mjslip.constants import GRAVITY_MPS2, WHEELS
from mjslip.protocols.courses import CONE_PITCH_M
from mjslip.protocols.traffic import boxes_overlap
from mjslip.runs import fmvss126, metrics

SLIP_CLIP = 1.1
"""Slip-ratio axis limit when a wheel goes beyond it (-1 is locked; a spun-out car's wheels
reach tens and would flatten the useful range)."""
WHEEL_COLOURS = dict(zip(WHEELS, ("tab:blue", "tab:orange", "tab:green", "tab:red")))
DPI = 90


# --- titles and per-test facts ---------------------------------------------------------------

def friction_map(road) -> str:
    """The road's friction map in words."""
    if road.friction == "split":
        return f"split mu {road.mu:g} left (y > 0) / {road.mu_other:g} right (y < 0)"
    if road.friction == "step":
        return f"mu step {road.mu:g} -> {road.mu_other:g} at x = {road.step_x_m:g} m"
    if road.friction == "patches" and road.patches:
        mus = ", ".join(f"{p.mu:g}" for p in road.patches)
        return f"mu {road.mu:g} with {len(road.patches)} patch(es) of mu {mus}"
    return f"uniform mu {road.mu:g}"


def title(plan) -> str:
    sc = plan.scenario
    who = f"vehicle {sc.vehicle}, controller {plan.controller}" + (
        f", estimator {plan.estimator}" if plan.estimator else "")
    return f"{sc.name} at {sc.speed_kmh:g} km/h, {friction_map(sc.road)}, seed {plan.seed}\n{who}"


def cone_hits(log, plan) -> np.ndarray:
    """Per cone, whether it was hit: ``metrics.cones_hit`` (the run's rule) on each cone alone."""
    def alone(j):
        return types.SimpleNamespace(cones=plan.cones[j:j + 1], params=plan.params)
    return np.array([metrics.cones_hit(log, alone(j))["cones_hit"] > 0
                     for j in range(len(plan.cones))], dtype=bool)


def gates(plan) -> list[tuple[str, float, float, float]]:
    """ISO 3888 courses: (name, x, y of the right cone, y of the left cone) at the start and end
    of each lane, read from the course's cones (a lane's cones stand at most CONE_PITCH_M
    apart; a longer step is a free section)."""
    layout = plan.scenario.cones.layout
    if layout not in ("iso3888-1", "iso3888-2") or not len(plan.cones):
        return []
    xs = np.unique(np.round(plan.cones[:, 0], 6))
    lanes = np.split(xs, np.flatnonzero(np.diff(xs) > CONE_PITCH_M + 1e-6) + 1)
    names = (["entry", "offset" if layout == "iso3888-2" else "side", "exit"]
             if len(lanes) == 3 else [f"lane {k + 1}" for k in range(len(lanes))])
    out = []
    for name, lane in zip(names, lanes):
        for x, end in ((lane[0], "in"), (lane[-1], "out")):
            ys = plan.cones[np.isclose(plan.cones[:, 0], x), 1]
            out.append((f"{name} {end}", float(x), float(ys.min()), float(ys.max())))
    return out


@dataclasses.dataclass(frozen=True)
class Event:
    """A marked instant on every time panel."""

    t_s: float
    label: str
    colour: str
    style: str = "--"
    legend: bool = True
    """False: drawn but named once by an earlier event of the same kind."""


def events(log, plan) -> tuple[list[Event], list[str]]:
    """The run's marked instants and the lines of text that state the test's results."""
    out, notes = [], []
    sine = plan.sine_with_dwell
    if sine is not None:
        m = fmvss126.metrics(log, sine)
        notes.append(f"FMVSS 126 sine with dwell at {sine.amplitude_a:g} A "
                     f"(A = {sine.a_swa_deg:.1f} deg steering wheel): "
                     + ("PASS" if m["passed"] else "FAIL"))
        out += [Event(m["bos_s"], f"BOS {m['bos_s']:.2f} s", "tab:purple", ":"),
                Event(m["cos_s"], f"COS {m['cos_s']:.2f} s", "tab:purple", "-."),
                Event(m["bos_s"] + fmvss126.DISPLACEMENT_AT_S,
                      f"BOS + {fmvss126.DISPLACEMENT_AT_S:.2f} s: lateral displacement "
                      f"{m['lateral_displacement_1_07s_m']:.2f} m (min "
                      f"{fmvss126.DISPLACEMENT_MIN_M:g} m)", "tab:brown", ":")]
        for after, limit in fmvss126.YAW_RATIO_LIMITS.items():
            ratio = m["yaw_rate_ratio_" + f"{after:.2f}".replace(".", "_") + "s"]
            out.append(Event(m["cos_s"] + after, f"COS + {after:.2f} s: yaw-rate ratio "
                             f"{ratio:.0%} (limit {limit:.0%})", "tab:pink", "--"))
    ref = plan.scenario.reference
    if ref.full_brake_from_s < plan.duration_s:
        m = metrics.stopping_distance(log, plan)
        if np.isfinite(m.get("brake_speed_mps", np.nan)):
            out.append(Event(ref.full_brake_from_s, f"brake floored at "
                             f"{m['brake_speed_mps'] * 3.6:.0f} km/h", "tab:gray", "--"))
        if np.isfinite(m["stopping_distance_m"]):
            out.append(Event(ref.full_brake_from_s + m["stopping_time_s"],
                             f"stopped: {m['stopping_distance_m']:.1f} m in "
                             f"{m['stopping_time_s']:.2f} s", "k", "--"))
            # The predictions assume one mu under all four wheels.
            if plan.scenario.road.friction == "uniform":
                notes.append(f"stopping distance {m['stopping_distance_m']:.1f} m; predicted "
                             f"{m['stopping_distance_ideal_m']:.1f} m at the peak friction, "
                             f"{m['stopping_distance_locked_m']:.1f} m locked")
        else:
            notes.append("not stopped by the end of the run")
    for k, (name, x, _, _) in enumerate(gates(plan)):
        passed = np.flatnonzero(log["x_m"] >= x)
        if len(passed):
            out.append(Event(float(log["t_s"][passed[0]]), "ISO 3888 gates passed",
                             "tab:olive", (0, (1, 3)), legend=k == 0))
    lost = metrics.lost_control(log, plan)
    if lost["lost_control"]:
        out.append(Event(lost["lost_control_t_s"],
                         f"lost control {lost['lost_control_t_s']:.2f} s", "red", "-"))
    return [e for e in out if np.isfinite(e.t_s)], notes


def draw_events(ax, evs: list[Event]) -> None:
    for e in evs:
        ax.axvline(e.t_s, color=e.colour, ls=e.style, lw=0.9, gid="event")


def events_legend(fig, evs: list[Event], notes: list[str]) -> None:
    """One legend of the events (and the test's result lines) below the panels."""
    handles = [Line2D([], [], color=e.colour, ls=e.style, label=e.label)
               for e in evs if e.legend]
    if handles or notes:
        fig.legend(handles=handles, loc="outside lower center", ncol=min(max(len(handles), 1), 3),
                   fontsize=8, title="\n".join(notes) or None, title_fontsize=8)


# --- the course ------------------------------------------------------------------------------

def draw_course(ax, log, plan, hits: np.ndarray, friction: bool = False,
                time_marks: bool = False) -> None:
    """Road, lanes, cones (hit ones marked), gates, reference, traffic and the driven path."""
    if friction:
        cmap, seen = matplotlib.colormaps["RdYlGn"], {}
        for surface in plan.world.surfaces:
            colour = cmap(min(surface.mu, 1.2) / 1.2)
            seen.setdefault(surface.mu, colour)
            for b in surface.boxes:
                ax.add_patch(Rectangle((b.x_min, b.y_min), b.x_max - b.x_min, b.y_max - b.y_min,
                                       color=colour, alpha=0.25, lw=0))
        for mu, colour in sorted(seen.items()):
            # A zero-size proxy: the legend names each mu once, whatever the cell count.
            ax.add_patch(Rectangle((0, 0), 0, 0, color=colour, alpha=0.25, lw=0,
                                   label=f"road mu {mu:g}"))
    line, road = plan.centreline, plan.scenario.road
    for k in range(road.lanes + 1):
        edge = line.offset((k - road.lanes / 2) * road.lane_width_m)
        outer = k in (0, road.lanes)
        ax.plot(edge.x, edge.y, color="0.3", lw=1.2 if outer else 0.6, ls="-" if outer else "--",
                label="road edge" if k == 0 else "lane line" if k == 1 and not outer else None)
    if plan.scenario.reference.kind == "path":
        ref = plan.reference_path
        ax.plot(ref.x, ref.y, color="tab:blue", lw=0.9, ls=":", label="reference path")
    cones = plan.cones
    if len(cones):
        ax.plot(*cones[~hits].T, ls="none", marker="o", ms=4, color="tab:orange",
                label="cone", gid="cones")
        if hits.any():
            ax.plot(*cones[hits].T, ls="none", marker="X", ms=9, color="red", mec="k", mew=0.5,
                    label=f"cone hit ({int(hits.sum())})", gid="cones hit", zorder=5)
    for k, (name, x, y0, y1) in enumerate(gates(plan)):
        ax.plot([x, x], [y0, y1], color="tab:olive", lw=2, label="ISO 3888 gate" if not k else None)
        if name.endswith("in"):
            ax.annotate(name.split()[0], (x, y1), xytext=(2, 4), textcoords="offset points",
                        fontsize=7, color="tab:olive")
    _draw_traffic(ax, log, plan, time_marks)
    ax.plot(log["x_m"], log["y_m"], color="k", lw=1.2, label="driven (centre of mass)")
    ax.plot(log["x_m"][0], log["y_m"][0], "k>", ms=6, label="start")


def _draw_traffic(ax, log, plan, time_marks: bool) -> None:
    traffic = plan.traffic
    if not len(traffic):
        return
    t = log["t_s"]
    every = max(round(t[-1] / 8 / 5) * 5, 1.0)  # a mark every 5 s or so, at most ~8 of them
    marks = np.arange(0.0, t[-1] + 1e-9, every)
    poses = traffic.poses(t)
    for k, (vehicle, pose) in enumerate(zip(traffic.vehicles, poses)):
        colour = f"C{(k + 4) % 10}"
        ax.plot(pose[:, 0], pose[:, 1], color=colour, lw=2.5, alpha=0.5,
                label=f"traffic {k}: lane {vehicle.lane}, {vehicle.speed_kmh:g} km/h")
        for i, fill in ((0, False), (-1, True)):
            ax.add_patch(Polygon(_box(pose[i], vehicle.length_m, vehicle.width_m), closed=True,
                                 fill=fill, alpha=0.8, color=colour, lw=1))
        if time_marks:
            xy = traffic.poses(marks)[k]
            ax.plot(xy[:, 0], xy[:, 1], ls="none", marker="s", ms=5, mec="k", mew=0.5,
                    color=colour)
    if time_marks:
        ex, ey = np.interp(marks, t, log["x_m"]), np.interp(marks, t, log["y_m"])
        ax.plot(ex, ey, ls="none", marker="o", ms=4, color="k",
                label=f"ego and traffic every {every:g} s")
        for tm, x, y in zip(marks, ex, ey):
            ax.annotate(f"{tm:g} s", (x, y), xytext=(3, -10), textcoords="offset points",
                        fontsize=7)


def _box(pose, length, width) -> np.ndarray:
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    corners = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [length / 2, width / 2]
    return corners @ np.array([[c, s], [-s, c]]) + [x, y]


def frame(ax, log, plan, margin_x: float = 20.0, margin_y: float = 4.0) -> float:
    """Limits around what the car met, and a y stretch that fills the panel (stated in the
    y label: equal scale would flatten a slalom into a line); returns the stretch."""
    xs = [log["x_m"]] + ([plan.cones[:, 0]] if len(plan.cones) else [])
    x0, x1 = min(v.min() for v in xs) - margin_x, max(v.max() for v in xs) + margin_x
    line, road = plan.centreline, plan.scenario.road
    near = (line.x >= x0) & (line.x <= x1)
    ys = [log["y_m"]] + ([plan.cones[:, 1]] if len(plan.cones) else [])
    if near.any():
        half = road.lanes * road.lane_width_m / 2
        ys.append(np.r_[line.y[near] - half, line.y[near] + half])
    y0, y1 = min(v.min() for v in ys) - margin_y, max(v.max() for v in ys) + margin_y
    box = ax.get_position()
    width, height = ax.figure.get_size_inches()
    shape = (box.height * height) / (box.width * width)
    exact = (x1 - x0) / (y1 - y0) * shape
    steps = (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50, 60, 80, 100)
    stretch = max([s for s in steps if s <= exact], default=1)
    # Widen one range so that the panel is filled at exactly the stated stretch.
    grow_y = (x1 - x0) * shape / stretch - (y1 - y0)
    grow_x = (y1 - y0) * stretch / shape - (x1 - x0)
    y0, y1 = (y0 - grow_y / 2, y1 + grow_y / 2) if grow_y > 0 else (y0, y1)
    x0, x1 = (x0 - grow_x / 2, x1 + grow_x / 2) if grow_x > 0 else (x0, x1)
    ax.set(xlim=(x0, x1), ylim=(y0, y1))
    ax.set_aspect(stretch, adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m], equal scale" if stretch == 1 else f"y [m], stretched {stretch:g}x")
    return stretch


# --- overview.png ----------------------------------------------------------------------------

def _legend_above(ax, **kw) -> None:
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=4, fontsize=8, frameon=False,
              borderaxespad=0.2, **kw)


def beta_unwrapped_deg(log, column: str = "beta_rad") -> np.ndarray:
    """beta in degrees, unwrapped (no +-180 jump after a spin); NaN below 1 m/s where beta is
    undefined (``metrics.MOVING_SPEED_MPS``)."""
    moving = np.hypot(log["vx_mps"], log["vy_mps"]) > metrics.MOVING_SPEED_MPS
    out = np.full(len(moving), np.nan)
    out[moving] = np.degrees(np.unwrap(log[column][moving]))
    return out


def overview(log, plan) -> Figure:
    t = log["t_s"]
    evs, notes = events(log, plan)
    traffic = len(plan.traffic) > 0
    fig = Figure(figsize=(14, 17 if traffic else 14), layout="constrained")
    grid = fig.add_gridspec(5 if traffic else 4, 2, height_ratios=(1.3, 1, 1, 1, 1)[:4 + traffic])
    course = fig.add_subplot(grid[0, :])
    draw_course(course, log, plan, cone_hits(log, plan))
    _mark_points(course, log, evs)
    frame(course, log, plan)
    course.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8)
    axes = [fig.add_subplot(grid[1 + i // 2, i % 2]) for i in range(6)]
    if traffic:
        axes.append(fig.add_subplot(grid[4, :]))
        _traffic_gaps(axes[-1], log, plan)
    for a in axes[1:]:
        a.sharex(axes[0])
    steer, speed, beta, yaw, ay, offset = axes[:6]

    ratio = plan.params.steering_ratio
    steer.plot(t, np.degrees(log["steer_cmd_rad"]), label="command (steer_cmd)")
    steer.plot(t, np.degrees(log["steer_rad"]), label="road-wheel angle")
    steer.set_ylabel("road-wheel angle [deg]")
    steer.secondary_yaxis("right", functions=(lambda d: d * ratio, lambda s: s / ratio)) \
        .set_ylabel("steering wheel [deg]")
    speed.plot(t, np.hypot(log["vx_mps"], log["vy_mps"]) * 3.6, label="speed")
    target = _target_speed_kmh(log, plan)
    if target is not None:
        speed.plot(t, target, "--", color="0.4", lw=0.9, label="target")
    speed.set_ylabel("speed [km/h]")
    beta.plot(t, beta_unwrapped_deg(log), gid="beta",
              label=f"beta (not drawn below {metrics.MOVING_SPEED_MPS:g} m/s)")
    if "beta_hat_rad" in log:
        beta.plot(t, beta_unwrapped_deg(log, "beta_hat_rad"), "--",
                  label=f"estimate ({plan.estimator}), RMS error {_rms_deg(log):.2f} deg",
                  gid="beta_hat")
    beta.set_ylabel("beta [deg], unwrapped")
    yaw.plot(t, np.degrees(log["yaw_rate_radps"]), label="truth")
    yaw.plot(t, np.degrees(log["imu_yaw_rate_radps"]), lw=0.6, alpha=0.6, label="gyro")
    yaw.set_ylabel("yaw rate [deg/s]")
    ay.plot(t, log["ay_mps2"] / GRAVITY_MPS2, label="truth")
    ay.plot(t, log["imu_ay_mps2"] / GRAVITY_MPS2, lw=0.6, alpha=0.6, label="accelerometer")
    ay.set_ylabel("ay [g]")
    offset.plot(t, _offsets(log, plan), label="centre of mass")
    offset.set_ylabel("offset from reference path [m], left +" if plan.scenario.reference.kind
                      == "path" else "offset from lane centre [m], left +")
    if plan.sine_with_dwell is not None:
        _fmvss_marks(log, plan, steer, yaw, offset)
    # Least spans: a straight run's 1e-14 deg is not a signal to magnify.
    for a, half in zip(axes, (1.0, 5.0, 1.0, 1.0, 0.05, 0.1)):
        _least_span(a, half)
    for a in axes:
        draw_events(a, evs)
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            _legend_above(a)
    for a in axes[-1:] if traffic else axes[-2:]:
        a.set_xlabel("t [s]")
    events_legend(fig, evs, notes)
    fig.suptitle(title(plan))
    return fig


def _least_span(ax, half: float) -> None:
    lo, hi = ax.get_ylim()
    if hi - lo < 2 * half:
        mid = (lo + hi) / 2
        ax.set_ylim(mid - half, mid + half)


TRAFFIC_GAP_CLIP_M = 60.0
"""The traffic panel's axis ends here: what matters is how close the vehicles come."""


def _traffic_gaps(ax, log, plan) -> None:
    """Centre distance to each traffic vehicle; where the bodies overlap (the collisions
    metric's test, ``boxes_overlap``) shaded red."""
    t, params = log["t_s"], plan.params
    ego = np.stack([log["x_m"], log["y_m"], log["yaw_rad"]], -1)
    for k, (vehicle, pose) in enumerate(zip(plan.traffic.vehicles, plan.traffic.poses(t))):
        gap = np.hypot(*(pose[:, :2] - ego[:, :2]).T)
        hit = boxes_overlap(ego, (params.body_half_length_m, params.body_half_width_m), pose,
                            (vehicle.length_m / 2, vehicle.width_m / 2))
        ax.plot(t, gap, color=f"C{(k + 4) % 10}", label=f"traffic {k}: closest {gap.min():.1f} m"
                + (", COLLISION" if hit.any() else ""))
        for i0, i1 in _runs(hit):
            ax.axvspan(t[i0], t[i1], color="red", alpha=0.3, lw=0)
    ax.set_ylim(0, TRAFFIC_GAP_CLIP_M)
    ax.set_ylabel(f"centre distance [m], clipped at {TRAFFIC_GAP_CLIP_M:g}")


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2])]


def _target_speed_kmh(log, plan):
    """The speed profile while the driver follows it: until a pedal is floored or the throttle
    released (``reference``); None for a test without a held speed."""
    ref, t = plan.scenario.reference, log["t_s"]
    held = t < min(ref.full_brake_from_s, ref.full_drive_from_s)
    past = np.flatnonzero(log["x_m"] > ref.coast_from_x_m)
    if len(past):
        held &= t < t[past[0]]
    if not held.any():
        return None
    return np.where(held, [plan.speed_profile(ti) * 3.6 for ti in t], np.nan)


def _rms_deg(log) -> float:
    moving = np.hypot(log["vx_mps"], log["vy_mps"]) > metrics.MOVING_SPEED_MPS
    err = np.angle(np.exp(1j * (log["beta_hat_rad"] - log["beta_rad"])))[moving]
    return float(np.degrees(np.sqrt(np.mean(err ** 2)))) if len(err) else np.nan


def _offsets(log, plan) -> np.ndarray:
    path, hint, out = plan.reference_path, None, np.empty(len(log["t_s"]))
    for i, (x, y) in enumerate(zip(log["x_m"], log["y_m"])):
        hint, out[i] = path.project(float(x), float(y), hint)
    return out


def _mark_points(ax, log, evs: list[Event]) -> None:
    """The brake, stop and loss-of-control events where they happened on the course."""
    t = log["t_s"]
    for e in evs:
        if e.label.startswith(("brake", "stopped", "lost")):
            ax.plot(np.interp(e.t_s, t, log["x_m"]), np.interp(e.t_s, t, log["y_m"]),
                    marker="*" if e.label.startswith("lost") else "D", ls="none", ms=9,
                    color=e.colour, label=e.label, zorder=6)


def _fmvss_marks(log, plan, steer, yaw, offset) -> None:
    """FMVSS 126: the 5 deg steering-wheel threshold, the yaw-rate peak and the 35 % / 20 %
    limits at their instants, the 1.07 s displacement and its minimum."""
    sine = plan.sine_with_dwell
    m = fmvss126.metrics(log, sine)
    threshold = fmvss126.BOS_SWA_DEG / sine.steering_ratio
    for sign in (1, -1):
        steer.axhline(sign * threshold, color="tab:purple", lw=0.6, ls=":",
                      label="|SWA| 5 deg (BOS)" if sign > 0 else None)
    peak = np.degrees(m["yaw_rate_peak_radps"])
    bos, cos = m["bos_s"], m["cos_s"]
    if np.isfinite(peak):
        yaw.hlines(peak, bos, cos, color="tab:purple", lw=1, ls="--",
                   label=f"peak {peak:.1f} deg/s")
        for after, limit in fmvss126.YAW_RATIO_LIMITS.items():
            yaw.hlines(limit * peak, cos + after - 0.2, cos + after + 0.2, color="tab:pink",
                       lw=2.5, gid=f"limit {after:.2f}",
                       label=None if after > 1 else "limits: 35 % (1.00 s), 20 % (1.75 s) of peak")
            yaw.plot(cos + after, np.degrees(np.interp(cos + after, log["t_s"],
                                                       log["yaw_rate_radps"])),
                     "o", color="tab:pink", ms=5)
    d = m["lateral_displacement_1_07s_m"]
    if np.isfinite(d):
        at = bos + fmvss126.DISPLACEMENT_AT_S
        offset.plot(at, d, "s", color="tab:brown", label="displacement across BOS heading")
        offset.hlines(np.sign(d) * fmvss126.DISPLACEMENT_MIN_M, at - 0.3, at + 0.3,
                      color="tab:brown", lw=2.5, label=f"min {fmvss126.DISPLACEMENT_MIN_M:g} m")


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


def wheels(log, plan) -> Figure:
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
    fig.suptitle(title(plan))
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


# --- track.png -------------------------------------------------------------------------------

def track(log, plan) -> Figure:
    fig = Figure(figsize=(14, 6.5), layout="constrained")
    ax = fig.add_subplot()
    evs, _ = events(log, plan)
    draw_course(ax, log, plan, cone_hits(log, plan), friction=True, time_marks=True)
    _mark_points(ax, log, evs)
    frame(ax, log, plan, margin_x=20.0, margin_y=8.0)
    ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8)
    ax.set_title(title(plan), fontsize=10)
    return fig


def plot_run(log: dict[str, np.ndarray], plan, out_dir: Path) -> list[Path]:
    """Write overview.png and wheels.png."""
    paths = [out_dir / "overview.png", out_dir / "wheels.png"]
    overview(log, plan).savefig(paths[0], dpi=DPI)
    wheels(log, plan).savefig(paths[1], dpi=DPI)
    return paths


def plot_track(log: dict[str, np.ndarray], plan, out_dir: Path) -> Path:
    """Write track.png."""
    path = out_dir / "track.png"
    track(log, plan).savefig(path, dpi=DPI)
    return path
