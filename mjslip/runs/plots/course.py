"""The course as drawn: road, lanes, cones, reference and driven path, traffic (see
``mjslip.runs.plots``)."""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.patches import Polygon, Rectangle

from mjslip.runs.plots.facts import gates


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
