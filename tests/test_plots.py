"""The run plots show the test: read back from the figures' axes, lines and text (not pixels).

Every run is real and short (``support.run``, memoised). Expected values are
written from the documented definitions (FMVSS 126 BOS, the ISO 3888-2
section lengths, the stopping distance as the path driven until the speed
falls below 0.1 m/s, cone hits from ``support.cone_gaps``), not read from
the plotting code.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

import support
from mjslip.constants import WHEELS
from mjslip.protocols import scenario as scenario_mod
from mjslip.runs import fmvss126, plots
from mjslip.runs import run as run_mod
from mjslip.runs.plan import make_plan

MOVING_MPS = 1.0
"""Below this speed beta and slip are undefined and not drawn (``metrics.MOVING_SPEED_MPS``)."""


def spun_slalom():
    """slalom-18m at 90 km/h: the car spins, two cones are hit, a wheel's slip ratio reaches
    tens."""
    return support.run("slalom-18m", 90, sets=("duration_s=10",))


def lane_change():
    """ISO 3888-2 at 80 km/h: the car spins out of the offset lane."""
    return support.run("double-lane-change", sets=("duration_s=9",))


def axis(fig, ylabel: str):
    found = [a for a in fig.axes if a.get_ylabel().startswith(ylabel)]
    assert len(found) == 1, f"{len(found)} panels labelled {ylabel!r}: " \
                            f"{[a.get_ylabel() for a in fig.axes]}"
    return found[0]


def line(ax, label: str):
    found = [ln for ln in ax.get_lines() if ln.get_label() == label] or [
        ln for ln in ax.get_lines() if ln.get_label().startswith(label)]
    assert len(found) == 1, f"{len(found)} lines labelled {label!r}: " \
                            f"{[ln.get_label() for ln in ax.get_lines()]}"
    return found[0]


def event_times(ax) -> np.ndarray:
    return np.array(sorted(ln.get_xdata()[0] for ln in ax.get_lines() if ln.get_gid() == "event"))


def legend_texts(fig) -> list[str]:
    legends = list(fig.legends) + [a.get_legend() for a in fig.axes if a.get_legend()]
    out = []
    for lg in legends:
        out += [t.get_text() for t in lg.get_texts()] + [lg.get_title().get_text()]
    return out


def moving(log) -> np.ndarray:
    return np.hypot(log["vx_mps"], log["vy_mps"]) > MOVING_MPS


def test_overview_has_the_steering_speed_and_body_panels():
    r = spun_slalom()
    fig, log = plots.overview(r.log, r.plan), r.log
    steer = axis(fig, "road-wheel angle [deg]")
    np.testing.assert_allclose(line(steer, "command").get_ydata(), np.degrees(log["steer_cmd_rad"]))
    np.testing.assert_allclose(line(steer, "road-wheel").get_ydata(), np.degrees(log["steer_rad"]))
    speed = line(axis(fig, "speed [km/h]"), "speed").get_ydata()
    np.testing.assert_allclose(speed, np.hypot(log["vx_mps"], log["vy_mps"]) * 3.6)
    for label in ("beta [deg], unwrapped", "yaw rate [deg/s]", "ay [g]",
                  "offset from reference path [m]", "y [m]"):
        axis(fig, label)


def test_course_panel_has_road_cones_reference_and_a_stated_stretch():
    r = support.run("slalom-18m", sets=("duration_s=8",))
    ax = axis(plots.overview(r.log, r.plan), "y [m]")
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert {"road edge", "reference path", "driven (centre of mass)"} <= set(labels)
    stated = re.fullmatch(r"y \[m\], stretched ([\d.]+)x", ax.get_ylabel())
    assert stated, f"a slalom drawn at {ax.get_ylabel()!r}: not stretched"
    assert float(stated.group(1)) >= 2 and ax.get_aspect() == pytest.approx(float(stated.group(1)))
    ref = line(ax, "reference path")
    np.testing.assert_allclose(ref.get_xydata(), np.c_[r.plan.reference_path.x,
                                                        r.plan.reference_path.y])


@pytest.mark.parametrize("make", [spun_slalom, lane_change], ids=["slalom", "iso3888-2"])
def test_hit_cones_and_only_those_are_marked(make):
    r = make()
    gaps = support.cone_gaps(r.log, r.plan.cones, r.params.body_half_length_m,
                             r.params.body_half_width_m)
    hit = (gaps < support.CONE_RADIUS_M).any(axis=0)
    assert 0 < hit.sum() < len(hit) and hit.sum() == r.metrics["cones_hit"]
    for fig, ylabel in ((plots.overview(r.log, r.plan), "y [m]"),
                        (plots.track(r.log, r.plan), "y [m]")):
        ax = axis(fig, ylabel)
        marked = [ln for ln in ax.get_lines() if ln.get_gid() == "cones hit"]
        plain = [ln for ln in ax.get_lines() if ln.get_gid() == "cones"]
        assert len(marked) == 1 and marked[0].get_label() == f"cone hit ({hit.sum()})"
        np.testing.assert_allclose(marked[0].get_xydata(), r.plan.cones[hit])
        np.testing.assert_allclose(plain[0].get_xydata(), r.plan.cones[~hit])


def test_no_hit_marker_without_a_hit():
    r = support.run("slalom-36m", sets=("duration_s=8",))
    ax = axis(plots.track(r.log, r.plan), "y [m]")
    assert not [ln for ln in ax.get_lines() if ln.get_gid() == "cones hit"]


def test_beta_is_unwrapped_after_a_spin():
    r = lane_change()
    log, go = r.log, moving(lane_change().log)
    raw = np.degrees(log["beta_rad"][go])
    assert np.abs(np.diff(raw)).max() > 300, "the run must wrap beta for this test to mean much"
    y = line(axis(plots.overview(log, r.plan), "beta [deg]"), "beta (").get_ydata()
    assert np.isnan(y[~go]).all()
    assert np.abs(np.diff(y[go])).max() < 20.0
    assert np.nanmax(np.abs(y)) > 180.0
    np.testing.assert_allclose(np.mod(y[go] - raw + 180, 360) - 180, 0, atol=1e-9)


def test_sine_with_dwell_marks_bos_cos_the_two_instants_and_the_limits():
    r = support.run("sine-with-dwell")
    log, sine = r.log, r.plan.sine_with_dwell
    t = log["t_s"]
    swa = np.abs(np.degrees(log["steer_cmd_rad"]) * sine.steering_ratio)
    k = int(np.flatnonzero(swa >= 5.0)[0])  # S7.11.6: first reaches 5 deg, interpolated
    bos = t[k - 1] + (5.0 - swa[k - 1]) / (swa[k] - swa[k - 1]) * (t[k] - t[k - 1])
    _, cos = fmvss126.steer_timing(t, np.degrees(log["steer_cmd_rad"]) * sine.steering_ratio)
    fig = plots.overview(log, r.plan)
    yaw = axis(fig, "yaw rate [deg/s]")
    np.testing.assert_allclose(event_times(yaw), sorted([bos, cos, bos + 1.07, cos + 1.00,
                                                         cos + 1.75]), atol=1e-6)
    r_deg = np.degrees(log["yaw_rate_radps"])
    window = (t >= bos) & (t <= cos)
    peak = r_deg[window][np.argmax(np.abs(r_deg[window]))]
    for after, limit in ((1.00, 0.35), (1.75, 0.20)):
        seg = [c for c in yaw.collections if c.get_gid() == f"limit {after:.2f}"]
        assert len(seg) == 1, f"no limit segment at COS + {after} s"
        (x0, y0), (x1, y1) = seg[0].get_segments()[0]
        assert x0 < cos + after < x1 and y0 == y1 == pytest.approx(limit * peak, rel=1e-6)
    texts = " | ".join(legend_texts(fig))
    for needle in ("BOS", "COS", "COS + 1.00 s", "limit 35%", "COS + 1.75 s", "limit 20%",
                   "FMVSS 126"):
        assert needle in texts, f"{needle!r} not in the legends: {texts}"


def test_iso3888_2_gates_drawn_where_the_lanes_begin_and_end():
    r = lane_change()
    fig = plots.overview(r.log, r.plan)
    ax = axis(fig, "y [m]")
    gates = sorted(ln.get_xdata()[0] for ln in ax.get_lines()
                   if ln.get_color() == "tab:olive" and len(ln.get_xdata()) == 2)
    x0 = r.scenario.cones.start_x_m  # sections 12 / 13.5 / 11 / 12.5 / 12 m
    np.testing.assert_allclose(gates, [x0, x0 + 12, x0 + 25.5, x0 + 36.5, x0 + 49, x0 + 61])
    crossed = [r.log["t_s"][np.flatnonzero(r.log["x_m"] >= g)[0]] for g in gates]
    lost = r.metrics["lost_control_t_s"]
    np.testing.assert_allclose(event_times(axis(fig, "speed [km/h]")), sorted(crossed + [lost]))
    assert "ISO 3888 gates passed" in legend_texts(fig)


def test_braking_run_states_its_stopping_distance():
    r = support.run("straight-braking", sets=("duration_s=6",))
    log = r.log
    t0 = r.scenario.reference.full_brake_from_s
    i0 = int(np.searchsorted(log["t_s"], t0))
    i1 = i0 + int(np.flatnonzero(np.hypot(log["vx_mps"], log["vy_mps"])[i0:] < 0.1)[0])
    distance = np.hypot(np.diff(log["x_m"][i0:i1 + 1]), np.diff(log["y_m"][i0:i1 + 1])).sum()
    fig = plots.overview(log, r.plan)
    np.testing.assert_allclose(event_times(axis(fig, "speed [km/h]")), [t0, log["t_s"][i1]])
    texts = " | ".join(legend_texts(fig))
    assert f"stopped: {distance:.1f} m in {log['t_s'][i1] - t0:.2f} s" in texts, texts
    assert "stopping distance" in texts and "locked" in texts


@pytest.mark.parametrize("sets, expected", [
    ((), "uniform mu 1"),
    (("road.friction=split", "road.mu=0.9", "road.mu_other=0.2"),
     "split mu 0.9 left (y > 0) / 0.2 right (y < 0)"),
    (("road.friction=step", "road.mu_other=0.4", "road.step_x_m=50"),
     "mu step 1 -> 0.4 at x = 50 m"),
    (("road.friction=patches",
      "road.patches=[{x_min=10.0, x_max=20.0, y_min=-2.0, y_max=2.0, mu=0.3}]"),
     "mu 1 with 1 patch(es) of mu 0.3"),
], ids=["uniform", "split", "step", "patches"])
def test_title_describes_the_friction_map(sets, expected):
    plan = make_plan(scenario_mod.load("straight", sets=list(sets) + ["duration_s=1"]))
    assert expected in plots.title(plan) and "mu 1," not in plots.title(plan).replace(expected, "")


def test_track_legend_names_each_friction():
    r = support.run("split-mu-braking", sets=("duration_s=3",))
    texts = legend_texts(plots.track(r.log, r.plan))
    assert "road mu 1" in texts and "road mu 0.3" in texts


def test_traffic_is_drawn_on_the_track_and_its_distance_on_the_overview():
    r = support.run("s-road-traffic", sets=("duration_s=12",))
    t = r.log["t_s"]
    poses = r.plan.traffic.poses(t)
    ax = axis(plots.track(r.log, r.plan), "y [m]")
    for k in range(len(r.plan.traffic)):
        np.testing.assert_allclose(line(ax, f"traffic {k}:").get_xydata(), poses[k][:, :2])
    gaps = axis(plots.overview(r.log, r.plan), "centre distance [m]")
    for k in range(len(r.plan.traffic)):
        ego = np.c_[r.log["x_m"], r.log["y_m"]]
        np.testing.assert_allclose(line(gaps, f"traffic {k}:").get_ydata(),
                                   np.hypot(*(poses[k][:, :2] - ego).T))


def test_wheels_has_slip_force_load_and_friction_per_wheel():
    r = lane_change()
    fig, log = plots.wheels(r.log, r.plan), r.log
    for ylabel, column, scale in (("Fx [kN]", "fx_{w}_n", 1e-3), ("Fy [kN]", "fy_{w}_n", 1e-3),
                                  ("Fz [kN]", "fz_{w}_n", 1e-3), ("mu under", "mu_{w}", 1.0),
                                  ("slip angle [deg]", "slip_angle_{w}_rad", np.degrees(1.0)),
                                  ("slip ratio [-]", "slip_ratio_{w}", 1.0)):
        ax = axis(fig, ylabel)
        for w in WHEELS:
            want = log[column.format(w=w)] * scale
            got = line(ax, w).get_ydata()
            keep = np.isfinite(got)
            np.testing.assert_allclose(got[keep], want[keep])
            assert keep.sum() >= moving(log).sum()


def test_slip_ratio_axis_clipped_and_the_clip_stated():
    r = spun_slalom()
    log, go = r.log, moving(spun_slalom().log)
    peak = max(np.abs(log[f"slip_ratio_{w}"][go]).max() for w in WHEELS)
    assert peak > 10, "the run must spin a wheel up for this test to mean much"
    ax = axis(plots.wheels(log, r.plan), "slip ratio [-]")
    assert ax.get_ylim() == pytest.approx((-plots.SLIP_CLIP, plots.SLIP_CLIP))
    assert ax.get_title(loc="left").startswith(f"axis clipped to [-{plots.SLIP_CLIP:g}, "
                                               f"{plots.SLIP_CLIP:g}]")
    assert f"reaches {peak:.3g}" in ax.get_title(loc="left")


def test_slip_ratio_axis_not_clipped_when_everything_fits():
    r = support.run("slalom-18m", sets=("duration_s=8",))
    ax = axis(plots.wheels(r.log, r.plan), "slip ratio [-]")
    peak = max(np.abs(r.log[f"slip_ratio_{w}"]).max() for w in WHEELS)
    assert ax.get_title(loc="left") == "" and ax.get_ylim()[1] < 10 * peak


def test_estimates_are_drawn_beside_the_truth():
    r = support.run("slalom-36m", sets=("duration_s=5",), estimator="default")
    log, go = r.log, moving(r.log)
    fig = plots.overview(log, r.plan)
    beta = axis(fig, "beta [deg]")
    hat = [ln for ln in beta.get_lines() if ln.get_gid() == "beta_hat"]
    assert len(hat) == 1 and "RMS error" in hat[0].get_label()
    np.testing.assert_allclose(hat[0].get_ydata()[go],
                               np.degrees(np.unwrap(log["beta_hat_rad"][go])))
    wheels = plots.wheels(log, r.plan)
    est = axis(wheels, "slip ratio estimate [-]")
    for w in WHEELS:
        got = line(est, f"{w} estimate").get_ydata()
        np.testing.assert_allclose(got[go], log[f"slip_ratio_hat_{w}"][go])
    assert axis(wheels, "slip ratio estimate - truth").get_title(loc="left").startswith("RMS")
    # Without an estimator: no estimate drawn anywhere.
    plain = spun_slalom()
    assert not [ln for ln in axis(plots.overview(plain.log, plain.plan), "beta [deg]")
                .get_lines() if ln.get_gid() == "beta_hat"]
    assert not [a for a in plots.wheels(plain.log, plain.plan).axes
                if "estimate" in a.get_ylabel()]


@pytest.mark.parametrize("which", ["overview", "wheels", "track"])
def test_legends_sit_outside_the_data(which):
    r = support.run("sine-with-dwell") if which != "track" else lane_change()
    fig = getattr(plots, which)(r.log, r.plan)
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    legends = list(fig.legends) + [a.get_legend() for a in fig.axes if a.get_legend()]
    assert legends
    for lg in legends:
        box = lg.get_window_extent(renderer)
        for a in fig.axes:
            data = a.get_window_extent(renderer)
            overlap_w = min(box.x1, data.x1) - max(box.x0, data.x0)
            overlap_h = min(box.y1, data.y1) - max(box.y0, data.y0)
            assert min(overlap_w, overlap_h) <= 1.0, \
                f"a legend ({lg.get_texts()[0].get_text()!r}...) covers {a.get_ylabel()!r}"


def test_write_run_writes_the_three_plots(tmp_path):
    r = support.run("straight-braking", sets=("duration_s=6",))
    out = run_mod.write_run(tmp_path / "run", r.plan, r.episode, run_mod.summary(r.plan, r.episode))
    for name in ("overview.png", "wheels.png", "track.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
