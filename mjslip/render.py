"""Video of a run and the viewer's scene: MuJoCo's renderer on the run's own loop.

``simulate(scenario, seed, controller, estimator, out, ...)`` runs the
scenario exactly as ``mjslip run`` (its plan, ``mjslip.runs.run.simulate``,
with the visual world edit below) and draws a frame every
``round(control_rate_hz / fps)`` ticks from an ``on_tick`` hook, so the
video is of the logged run itself; the hook only reads the simulation, and
the time it takes is taken out of the episode's wall time (the run's
real-time factor never includes rendering). ``view(plan)`` opens the
dm_control viewer on the same scene. Without ``--video`` / ``render`` /
``view`` nothing here is imported and a run does no rendering work.

The scene (``visual_edit``: visual only, every added geom has contype =
conaffinity = 0, and the simulated log is bit for bit that of a plain run,
``tests/test_render.py``):

- a sky (gradient skybox) and grass beyond the pad;
- the pad's friction tiles (``mjslip.vehicle.world``) drawn as concrete
  slabs (a 4 m checker) tinted by mu (``mu_colour``: dry asphalt grey at
  mu 1, wet blue-grey, snow and ice pale toward 0), so split-mu, steps and
  patches are visibly different areas;
- lane markings: solid road edges, dashed lane dividers (3 m dash, 9 m gap);
- cones at their size (``CONE_RADIUS_M`` at the base, ``CONE_HEIGHT_M``
  tall, orange with a white band, on a black base);
- light: the world's directional sun, turned to light the car's sides, and
  no shadow map: the sun's shadow map spans the model's extent (660 m on
  slalom-18m: far too coarse for a car), which striped the car with shadow
  acne and drew a floating dark slab (the map's edge) on the road, and
  shadows cost about 75 ms a frame in software GL; the car's shadow is a soft
  rectangle drawn under it each frame (``add_car_shadow``);
- the course camera ``course`` (fixed, looking straight down, turned along
  the course and high enough that its frustum holds every cone and the
  whole road the run can drive: ``course_view``).

Cameras (``--camera``): ``chase`` follows the car from behind along its
direction of travel (smoothed), so a sideslip shows as the car turned
against the view; ``top`` is the course-wide camera (``course``), the car
on a yellow disc and the cones on orange ones (at that scale a car is a
few pixels long). Traffic vehicles are drawn into the rendered scene each
frame at their ``mjslip.protocols.traffic`` poses (not in the model).

A frame is the camera image with a heads-up display (``hud_lines``: time,
speed, sideslip, road-wheel steering, mu under each wheel) and, to its
right, the sideslip strip (``BetaStrip``): beta (truth, red; the estimate
beta_hat in cyan where an estimator runs) in degrees against time in
seconds, with axes, ticks, labels and a cursor at the frame's time. Text is
drawn with matplotlib's FreeType (DejaVu Sans Mono).

Progress goes to stderr while rendering: a tqdm bar on a terminal, else a
line at every 10 % ("render: 40% (400/1000 frames)").

Rendering needs an OpenGL context: on a machine without a display set
``MUJOCO_GL=egl`` before ``mujoco`` is imported (``mjslip render`` and
``mjslip run --video`` do so when it is unset).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from mjslip.errors import UserError
from mjslip.protocols.courses import CONE_RADIUS_M
from mjslip.protocols.scenario import Scenario
from mjslip.runs import run
from mjslip.runs.plan import RunPlan, make_plan
from mjslip.sim.layout import LogLayout
from mjslip.sim.loop import Episode
from mjslip.vehicle.car import CarPhysics

CAMERAS = ("chase", "top")
"""``--camera`` names: the chase view and the course-wide camera (model camera ``course``)."""
COURSE_CAMERA = "course"
CONE_HEIGHT_M = 0.7
CONE_TOP_RADIUS_M = 0.03
LANE_LINE_WIDTH_M = 0.15
LANE_SAMPLE_M = 2.0
DASH_M, DASH_GAP_M = 3.0, 9.0
TRAFFIC_HEIGHT_M = 1.45
COURSE_FOVY_DEG = 45.0
CHASE_DISTANCE_M, CHASE_ELEVATION_DEG, CHASE_HEADING_TAU_S = 11.0, -13.0, 0.4
STRIP_WINDOW_S = 20.0
"""The beta strip shows at most this much time; longer runs scroll."""
CAR_BLUE = (0.2, 0.3, 0.6)  # body_visual in assets/car.xml

# --- the scene -------------------------------------------------------------------------

_MU_ANCHORS = np.array([0.0, 0.15, 0.35, 0.6, 0.85, 1.2])
_MU_COLOURS = np.array([[0.95, 0.97, 1.00],   # ice
                        [0.86, 0.92, 0.98],   # packed snow / ice
                        [0.62, 0.74, 0.88],   # snow, wet ice
                        [0.36, 0.45, 0.58],   # wet
                        [0.40, 0.40, 0.42],   # dry asphalt
                        [0.30, 0.29, 0.27]])  # high grip


def mu_colour(mu: float) -> tuple[float, float, float]:
    """The ground's tint for a friction coefficient (also the HUD's mu swatches), RGB 0..1."""
    mu = float(np.clip(mu, _MU_ANCHORS[0], _MU_ANCHORS[-1]))
    return tuple(float(np.interp(mu, _MU_ANCHORS, _MU_COLOURS[:, c])) for c in range(3))


@dataclasses.dataclass(frozen=True)
class CourseView:
    """The course camera: position, image axes (x right, y up; it looks along -x cross y)."""

    pos: tuple[float, float, float]
    xyaxes: tuple[float, ...]
    fovy_deg: float
    width_m: float
    """Ground width the image spans, m."""


def course_points(scenario: Scenario) -> np.ndarray:
    """(n, 2) points the course camera must hold: every cone and the road the run can drive
    (its centreline over the distance the top speed covers in the run, out to the road's
    edges; the whole loop of a closed road)."""
    line = scenario.centreline()
    top_mps = max([scenario.speed_kmh] + [v for _, v in scenario.reference.speed_phases]) / 3.6
    reach = line.length_m if line.closed else min(line.length_m, top_mps * scenario.duration_s)
    s = np.linspace(0.0, max(reach, 1.0), 200)
    x, y, psi = line.at(s)
    half = scenario.road.lanes * scenario.road.lane_width_m / 2 + 1.0
    nx, ny = -np.sin(psi), np.cos(psi)
    pts = [np.column_stack([x + side * half * nx, y + side * half * ny]) for side in (-1, 1)]
    cones = np.asarray(scenario.course().cones, dtype=float).reshape(-1, 2)
    return np.concatenate(pts + [cones])


def course_view(points: np.ndarray, aspect: float, fovy_deg: float = COURSE_FOVY_DEG,
                margin: float = 0.06, pad_m: float = 4.0) -> CourseView:
    """A camera looking straight down that frames ``points`` (the long side along the image's
    width, the direction of travel to the right) in an image of ``aspect`` = width / height;
    objects up to ``CONE_HEIGHT_M`` tall stay inside."""
    p = np.asarray(points, dtype=float)
    centre = (p.min(axis=0) + p.max(axis=0)) / 2
    d = p - centre
    if len(p) > 1 and np.ptp(p, axis=0).max() > 1e-6:
        _, vecs = np.linalg.eigh(d.T @ d)
        axis = vecs[:, -1]
    else:
        axis = np.array([1.0, 0.0])
    if axis @ (p[len(p) // 4] - p[0]) < 0:  # the points start along the direction of travel
        axis = -axis
    theta = math.atan2(axis[1], axis[0])
    c, s = math.cos(theta), math.sin(theta)
    u, v = d @ np.array([c, s]), d @ np.array([-s, c])
    mid_u, mid_v = (u.max() + u.min()) / 2, (v.max() + v.min()) / 2
    hu = (u.max() - u.min()) / 2 * (1 + margin) + pad_m
    hv = (v.max() - v.min()) / 2 * (1 + margin) + pad_m
    tan_y = math.tan(math.radians(fovy_deg) / 2)
    tan_x = tan_y * aspect
    height = max(hu / tan_x, hv / tan_y) + CONE_HEIGHT_M
    cx, cy = centre + mid_u * np.array([c, s]) + mid_v * np.array([-s, c])
    return CourseView((float(cx), float(cy), float(height)), (c, s, 0.0, -s, c, 0.0), fovy_deg,
                      2 * (height - CONE_HEIGHT_M) * tan_x)


def _cone_mesh(r0: float, r1: float, z0: float, z1: float, n: int = 20) -> list[float]:
    """Vertices of a truncated cone (MuJoCo makes the convex hull), flattened."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rings = [np.column_stack([r * np.cos(a), r * np.sin(a), np.full(n, z)])
             for r, z in ((r0, z0), (r1, z1))]
    return np.concatenate(rings).ravel().tolist()


def _line_runs(psi: np.ndarray) -> list[tuple[int, int]]:
    """Sample index pairs of straight runs along a sampled line: a run ends where the heading
    has turned 2 mrad from its start (a chord within a few cm of the curve)."""
    runs, start = [], 0
    for j in range(1, len(psi)):
        if abs(psi[j] - psi[start]) > 2e-3 and j - 1 > start:
            runs.append((start, j - 1))
            start = j - 1
    runs.append((start, len(psi) - 1))
    return runs


def visual_edit(scenario: Scenario, width: int = 640, height: int = 480):
    """The world edit (``make_plan(world_edit=...)``) that makes the scene described in the
    module doc; ``width`` x ``height`` is the camera image (the course camera's aspect and
    the offscreen buffer). Visual only: nothing it adds or changes collides or has mass."""
    road = scenario.road
    line = scenario.centreline()
    surfaces = scenario.surfaces()
    view = course_view(course_points(scenario), width / height)
    half_road = road.lanes * road.lane_width_m / 2
    edges = [(i - road.lanes / 2) * road.lane_width_m for i in range(road.lanes + 1)]
    x_lo = min(b.x_min for s in surfaces for b in s.boxes)
    x_hi = max(b.x_max for s in surfaces for b in s.boxes)
    y_lo = min(b.y_min for s in surfaces for b in s.boxes)
    y_hi = max(b.y_max for s in surfaces for b in s.boxes)
    visual = dict(contype=0, conaffinity=0, group=2)

    def edit(spec: mujoco.MjSpec) -> None:
        g = spec.visual.global_
        g.offwidth, g.offheight = max(width, 640, g.offwidth), max(height, 480, g.offheight)
        spec.visual.headlight.ambient = [0.28, 0.28, 0.28]
        spec.visual.headlight.diffuse = [0.22, 0.22, 0.22]
        spec.visual.headlight.specular = [0.05, 0.05, 0.05]
        spec.visual.rgba.haze = [0.82, 0.87, 0.93, 1.0]
        spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                         builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.46, 0.62, 0.88],
                         rgb2=[0.88, 0.91, 0.95], width=256, height=1536)
        spec.add_texture(name="slabs", type=mujoco.mjtTexture.mjTEXTURE_2D,
                         builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[1.0, 1.0, 1.0],
                         rgb2=[0.93, 0.93, 0.93], mark=mujoco.mjtMark.mjMARK_EDGE,
                         markrgb=[0.78, 0.78, 0.78], width=128, height=128)
        spec.add_texture(name="grass", type=mujoco.mjtTexture.mjTEXTURE_2D,
                         builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.33, 0.47, 0.25],
                         rgb2=[0.30, 0.44, 0.23], width=64, height=64)
        for name, tex, repeat in (("slabs", "slabs", 1 / 8.0), ("grass", "grass", 1 / 20.0)):
            mat = spec.add_material(name=name, texuniform=True, texrepeat=[repeat, repeat],
                                    specular=0.1, shininess=0.1)
            mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex
        for geom in spec.geoms:
            if geom.name.startswith("surface_"):
                geom.material = "slabs"
                geom.rgba = [*mu_colour(geom.friction[0]), 1.0]
        far = max(x_hi - x_lo, y_hi - y_lo) * 3 + 2000.0
        spec.worldbody.add_geom(name="grass", type=mujoco.mjtGeom.mjGEOM_PLANE,
                                size=[far, far, far / 8], pos=[(x_lo + x_hi) / 2, (y_lo + y_hi) / 2,
                                                           -0.3],
                                material="grass", rgba=[1, 1, 1, 1], **visual)
        _add_lane_lines(spec, line, edges, half_road, visual)
        _dress_cones(spec, visual)
        # Light: the world's sun (mjslip.vehicle.world), turned to light the car's sides, casts
        # no shadows (see the module doc); the car's shadow is a blob drawn per frame.
        sun_dir = np.array([-0.35, 0.25, -1.0])
        for light in spec.worldbody.lights:
            light.castshadow = False
            light.dir = (sun_dir / np.linalg.norm(sun_dir)).tolist()
            light.diffuse = [0.62, 0.62, 0.60]
            light.specular = [0.15, 0.15, 0.15]
        spec.worldbody.add_camera(name=COURSE_CAMERA, pos=list(view.pos),
                                  xyaxes=list(view.xyaxes), fovy=view.fovy_deg)

    return edit


def _add_lane_lines(spec, line, edges, half_road, visual) -> None:
    """Solid road edges (straight runs merged into one box) and dashed lane dividers."""
    n = 0
    for offset in edges:
        path = line.offset(offset) if offset else line
        if abs(abs(offset) - half_road) < 1e-9:
            s = np.append(np.arange(0.0, path.length_m, LANE_SAMPLE_M), path.length_m)
            x, y, psi = path.at(s)
            for a, b in _line_runs(np.unwrap(psi)):
                n += _box(spec, f"lane_line_{n}", x[a], y[a], x[b], y[b], visual)
        else:
            starts = np.arange(0.0, path.length_m - DASH_M, DASH_M + DASH_GAP_M)
            x0, y0, _ = path.at(starts)
            x1, y1, _ = path.at(starts + DASH_M)
            for j in range(len(starts)):
                n += _box(spec, f"lane_line_{n}", x0[j], y0[j], x1[j], y1[j], visual)


def _box(spec, name, x0, y0, x1, y1, visual) -> int:
    length = float(np.hypot(x1 - x0, y1 - y0))
    if length < 1e-6:
        return 0
    yaw = float(np.arctan2(y1 - y0, x1 - x0))
    spec.worldbody.add_geom(
        name=name, type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[length / 2 + LANE_LINE_WIDTH_M / 4, LANE_LINE_WIDTH_M / 2, 0.005],
        pos=[(x0 + x1) / 2, (y0 + y1) / 2, 0.006],
        quat=[np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)], rgba=[0.96, 0.96, 0.94, 1.0], **visual)
    return 1


def _dress_cones(spec, visual) -> None:
    """The world's cone cylinders become cones (base radius CONE_RADIUS_M, CONE_HEIGHT_M tall)
    with a white band and a black base."""
    cones = [g for g in spec.geoms if g.name.startswith("cone_")]
    if not cones:
        return
    def taper(z: float) -> float:
        return CONE_RADIUS_M + (CONE_TOP_RADIUS_M - CONE_RADIUS_M) * z / CONE_HEIGHT_M

    spec.add_mesh(name="cone", uservert=_cone_mesh(CONE_RADIUS_M, CONE_TOP_RADIUS_M, 0.0,
                                                   CONE_HEIGHT_M))
    z0, z1 = 0.36, 0.5
    spec.add_mesh(name="cone_band", uservert=_cone_mesh(taper(z0) + 0.004, taper(z1) + 0.004,
                                                        z0, z1))
    for geom in cones:
        x, y = float(geom.pos[0]), float(geom.pos[1])
        geom.type = mujoco.mjtGeom.mjGEOM_MESH
        geom.meshname = "cone"
        geom.pos = [x, y, 0.0]
        geom.rgba = [1.0, 0.42, 0.0, 1.0]
        spec.worldbody.add_geom(name=f"{geom.name}_band", type=mujoco.mjtGeom.mjGEOM_MESH,
                                meshname="cone_band", pos=[x, y, 0.0],
                                rgba=[0.97, 0.97, 0.97, 1.0], **visual)
        spec.worldbody.add_geom(name=f"{geom.name}_base", type=mujoco.mjtGeom.mjGEOM_BOX,
                                size=[CONE_RADIUS_M + 0.03, CONE_RADIUS_M + 0.03, 0.012],
                                pos=[x, y, 0.012], rgba=[0.08, 0.08, 0.08, 1.0], **visual)


def tune_model(model: mujoco.MjModel) -> None:
    """A 0.2 m near plane (a share of the model's extent, which a large pad makes metres
    long); known only once compiled."""
    model.vis.map.znear = 0.2 / max(float(model.stat.extent), 1e-6)


def _next_geom(scene: mujoco.MjvScene):
    """The scene's next free geom, or None when it is full (read through mujoco's own
    property: dm_control's MjvScene shows only the geoms in use)."""
    if scene.ngeom >= scene.maxgeom:
        return None
    return mujoco.MjvScene.geoms.fget(scene)[scene.ngeom]


def add_car_shadow(scene: mujoco.MjvScene, x: float, y: float, yaw: float,
                   half_length: float = 2.35, half_width: float = 0.98) -> None:
    """A soft dark rectangle under the car (scene only): its shadow, without a shadow map."""
    c, s = np.cos(yaw), np.sin(yaw)
    mat = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=np.float64).ravel()
    for grow, alpha in ((0.3, 0.12), (0.0, 0.22)):
        geom = _next_geom(scene)
        if geom is None:
            return
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_BOX,
                            np.array([half_length + grow, half_width + grow, 0.002]),
                            np.array([x, y, 0.013 + 0.001 * (grow == 0)]), mat,
                            np.array([0.0, 0.0, 0.0, alpha], dtype=np.float32))
        scene.ngeom += 1


def add_traffic(scene: mujoco.MjvScene, plan: RunPlan, t_s: float) -> None:
    """Draw the plan's traffic vehicles at time t_s into a rendered scene (not the model)."""
    traffic = plan.traffic
    if not len(traffic):
        return
    poses = traffic.poses(t_s)[:, 0]
    for vehicle, (x, y, yaw) in zip(traffic.vehicles, poses):
        c, s = np.cos(yaw), np.sin(yaw)
        mat = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=np.float64).ravel()
        body_h = 0.6 * TRAFFIC_HEIGHT_M
        parts = [((vehicle.length_m / 2, vehicle.width_m / 2, body_h / 2 - 0.1), 0.0,
                  body_h / 2 + 0.2, (0.80, 0.12, 0.10, 1.0)),
                 ((vehicle.length_m / 4, vehicle.width_m / 2 - 0.08,
                   (TRAFFIC_HEIGHT_M - body_h) / 2), -0.1 * vehicle.length_m,
                  body_h + (TRAFFIC_HEIGHT_M - body_h) / 2, (0.85, 0.85, 0.9, 0.8))]
        add_car_shadow(scene, x, y, yaw, vehicle.length_m / 2 + 0.05, vehicle.width_m / 2 + 0.05)
        for size, dx, z, rgba in parts:
            geom = _next_geom(scene)
            if geom is None:
                return
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_BOX,
                                np.array(size, dtype=np.float64),
                                np.array([x + c * dx, y + s * dx, z]), mat,
                                np.array(rgba, dtype=np.float32))
            scene.ngeom += 1


def _add_marker(scene: mujoco.MjvScene, x: float, y: float, radius: float,
                rgba=(1.0, 0.85, 0.0, 0.55)) -> None:
    """A flat disc on the ground (scene only): the car's and the cones' marks in the course
    view, where the car is a few pixels long."""
    geom = _next_geom(scene)
    if geom is None:
        return
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CYLINDER,
                        np.array([radius, 0.01, 0.0]), np.array([x, y, 0.03]),
                        np.eye(3).ravel(), np.array(rgba, dtype=np.float32))
    scene.ngeom += 1


# --- text and overlays -------------------------------------------------------------------

@functools.lru_cache(maxsize=8)
def _font(size_px: int):
    from matplotlib import font_manager, ft2font
    font = ft2font.FT2Font(font_manager.findfont("DejaVu Sans Mono"))
    font.set_size(size_px * 72 / 100, 100)
    return font


@functools.lru_cache(maxsize=4096)
def _text_mask(text: str, size_px: int) -> np.ndarray:
    """Coverage (h, w) float32 in 0..1 of a line of text: a line 1.25 size_px high, the
    baseline at size_px."""
    font = _font(size_px)
    font.set_text(text, 0.0)
    font.draw_glyphs_to_bitmap(antialiased=True)
    image = np.asarray(font.get_image(), dtype=np.float32) / 255.0
    descent = int(round(font.get_descent() / 64.0))
    line_h = int(round(size_px * 1.25))
    out = np.zeros((line_h, image.shape[1]), dtype=np.float32)
    top = size_px - (image.shape[0] - descent)
    src_top = max(0, -top)
    top = max(0, top)
    h = min(image.shape[0] - src_top, line_h - top)
    out[top:top + h] = image[src_top:src_top + h]
    return out


def draw_text(img: np.ndarray, x: int, y: int, text: str, colour, size_px: int,
              anchor: str = "left") -> int:
    """Draw text with its top-left (``anchor`` left), top-right (right) or top-centre (centre)
    at (x, y) into an RGB uint8 image; returns the width drawn, px."""
    if not text:
        return 0
    mask = _text_mask(text, size_px)
    h, w = mask.shape
    if anchor == "right":
        x -= w
    elif anchor == "centre":
        x -= w // 2
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, img.shape[1]), min(y + h, img.shape[0])
    if x1 <= x0 or y1 <= y0:
        return w
    a = mask[y0 - y:y1 - y, x0 - x:x1 - x, None]
    region = img[y0:y1, x0:x1].astype(np.float32)
    img[y0:y1, x0:x1] = (region * (1 - a) + np.asarray(colour, np.float32) * a).astype(np.uint8)
    return w


def _shade(img: np.ndarray, x0: int, y0: int, x1: int, y1: int, alpha: float = 0.55) -> None:
    x0, y0 = max(x0, 0), max(y0, 0)
    img[y0:y1, x0:x1] = (img[y0:y1, x0:x1].astype(np.float32) * (1 - alpha)).astype(np.uint8)


def _fmt(value: float, spec: str, unit: str) -> str:
    return f"{value:{spec}} {unit}" if np.isfinite(value) else f"{'--':>6} {unit}"


def hud_lines(row: dict[str, float], name: str = "") -> list[str]:
    """The heads-up display's text for one log row (column name -> value): time, speed,
    sideslip (and its estimate), road-wheel steering angle and command, mu under each wheel."""
    v_kmh = math.hypot(row["vx_mps"], row["vy_mps"]) * 3.6
    lines = [f"{name}  t {row['t_s']:6.2f} s" if name else f"t {row['t_s']:6.2f} s",
             f"v     {_fmt(v_kmh, '6.1f', 'km/h')}",
             f"beta  {_fmt(math.degrees(row['beta_rad']), '+6.2f', 'deg')}"]
    if "beta_hat_rad" in row:
        lines.append(f"beta^ {_fmt(math.degrees(row['beta_hat_rad']), '+6.2f', 'deg')} (est.)")
    lines.append(f"steer {_fmt(math.degrees(row['steer_rad']), '+6.2f', 'deg')} road wheel")
    mu = {w: row[f"mu_{w}"] for w in ("fl", "fr", "rl", "rr")}

    def fmt(w: str) -> str:
        return f"{w.upper()} {mu[w]:4.2f}" if np.isfinite(mu[w]) else f"{w.upper()}   --"

    lines.append(f"mu    {fmt('fl')}   {fmt('fr')}")
    lines.append(f"      {fmt('rl')}   {fmt('rr')}")
    return lines


HUD_COLUMNS = ("t_s", "vx_mps", "vy_mps", "beta_rad", "steer_rad", "mu_fl", "mu_fr", "mu_rl",
               "mu_rr")


def draw_hud(img: np.ndarray, row: dict[str, float], name: str = "") -> None:
    """The heads-up display in the image's top-left corner, on a shaded box; the mu values
    with swatches of the ground's colour for them."""
    size = max(10, int(round(img.shape[0] / 30)))
    lines = hud_lines(row, name)
    line_h = int(round(size * 1.25))
    width = max(_text_mask(s, size).shape[1] for s in lines) + 2 * size
    _shade(img, 0, 0, min(width + size // 2, img.shape[1]), line_h * len(lines) + size // 2)
    for i, text in enumerate(lines):
        draw_text(img, size // 2, size // 4 + i * line_h, text, (255, 255, 255), size)
    # A swatch of the ground's colour after each mu value.
    n = len(lines)
    for i, pair in enumerate((("fl", "fr"), ("rl", "rr"))):
        text = lines[n - 2 + i]
        y = size // 4 + (n - 2 + i) * line_h + size // 4
        for w in pair:
            mu = row[f"mu_{w}"]
            end = text.index(w.upper()) + 7
            if not np.isfinite(mu):
                continue
            x = size // 2 + _text_mask(text[:end], size).shape[1] + size // 4
            sw = max(4, size * 2 // 3)
            img[y:y + sw, x:x + sw] = (np.array(mu_colour(mu)) * 255).astype(np.uint8)


def _nice_range(peak_deg: float) -> float:
    for r in (2, 5, 10, 20, 45, 90, 180, 360, 720, 1440, 2880):
        if peak_deg * 1.1 <= r:
            return float(r)
    return float(10 ** math.ceil(math.log10(peak_deg * 1.1)))


def _nice_step(span: float, target: int = 5) -> float:
    raw = span / target
    mag = 10 ** math.floor(math.log10(raw))
    for m in (1, 2, 5, 10):
        if raw <= m * mag:
            return m * mag
    return 10 * mag


class BetaStrip:
    """The sideslip strip chart: beta (and beta_hat) in deg against t in s, with axes, ticks,
    labels and a time cursor (see the module doc). The time axis spans the run (at most
    ``STRIP_WINDOW_S``; a longer run scrolls so the cursor stays at 80 %); the beta axis is
    symmetric and grows with the largest |beta| shown (at least +-2 deg)."""

    def __init__(self, width: int, height: int, duration_s: float, estimate: bool = False):
        self.w, self.h, self.estimate = width, height, estimate
        self.window = max(min(duration_s, STRIP_WINDOW_S), 1e-3)
        self.range_deg = 2.0
        self.size = max(9, int(round(height / 34)))
        s = self.size
        self.left, self.right = 5 * s, width - s
        self.top, self.bottom = int(3.2 * s), height - int(2.8 * s)
        self._background: dict[tuple[float, float], np.ndarray] = {}

    def _t0(self, t: float) -> float:
        return max(0.0, t - 0.8 * self.window) if t > self.window else 0.0

    def _col(self, t, t0):
        return self.left + (np.asarray(t) - t0) / self.window * (self.right - self.left)

    def _row(self, deg):
        mid = (self.top + self.bottom) / 2
        return mid - np.asarray(deg) / self.range_deg * (self.bottom - self.top) / 2

    def background(self, t0: float) -> np.ndarray:
        key = (round(t0, 2), self.range_deg)
        if key in self._background:
            return self._background[key]
        if len(self._background) > 64:
            self._background.clear()
        s, img = self.size, np.full((self.h, self.w, 3), 22, dtype=np.uint8)
        l, r, t, b = self.left, self.right, self.top, self.bottom
        step = self.range_deg / 2
        for v in np.arange(-self.range_deg, self.range_deg + step / 2, step):
            y = int(round(float(self._row(v))))
            img[y, l:r] = 70 if abs(v) > 1e-9 else 120
            draw_text(img, l - s // 2, y - int(0.65 * s), f"{v:g}", (200, 200, 200), s,
                      anchor="right")
        tstep = _nice_step(self.window)
        for tv in np.arange(math.ceil(t0 / tstep) * tstep, t0 + self.window + 1e-9, tstep):
            x = int(round(float(self._col(tv, t0))))
            if l <= x <= r:
                img[t:b, x] = np.maximum(img[t:b, x], 45)
                img[b:b + s // 3, x] = 200
                draw_text(img, x, b + s // 2, f"{tv:g}", (200, 200, 200), s, anchor="centre")
        img[t:b + 1, l] = 200
        img[b, l:r + 1] = 200
        draw_text(img, (l + r) // 2, self.h - int(1.4 * s), "t (s)", (220, 220, 220), s,
                  anchor="centre")
        draw_text(img, s // 3, s // 3, "sideslip beta (deg)", (235, 235, 235), s)
        x = s // 3
        x += draw_text(img, x, int(1.6 * s), "- beta (truth)", (255, 70, 70), s) + s
        if self.estimate:
            draw_text(img, x, int(1.6 * s), "- beta^ (estimate)", (0, 220, 255), s)
        self._background[key] = img
        return img

    def draw(self, t: np.ndarray, series: list[tuple[np.ndarray, tuple[int, int, int]]]
             ) -> np.ndarray:
        """The strip at the last time of ``t`` (s, rising), each series in rad, (H, W, 3)."""
        now = float(t[-1])
        t0 = self._t0(now)
        start = int(np.searchsorted(t, t0))
        degs = []
        for values, colour in series:
            v = np.degrees(np.unwrap(np.nan_to_num(values[start:], nan=0.0)))
            v[~np.isfinite(values[start:])] = np.nan
            degs.append((v, colour))
            peak = np.nanmax(np.abs(v)) if np.isfinite(v).any() else 0.0
            if peak * 1.1 > self.range_deg:
                self.range_deg = _nice_range(peak)
        img = self.background(t0).copy()
        cols_f = self._col(t[start:], t0)
        rows_grid = np.arange(self.h)[:, None]
        for v, colour in degs:
            ok = np.isfinite(v)
            if ok.sum() < 1:
                continue
            cols = np.clip(np.round(cols_f[ok]).astype(int), self.left, self.right)
            rows = np.clip(self._row(v[ok]), self.top, self.bottom)
            uniq, first = np.unique(cols, return_index=True)
            lo = np.minimum.reduceat(rows, first)
            hi = np.maximum.reduceat(rows, first)
            last = rows[np.r_[first[1:] - 1, len(rows) - 1]]
            prev = np.r_[rows[0], last[:-1]]
            lo, hi = np.minimum(lo, prev), np.maximum(hi, prev)
            mask = (rows_grid >= np.floor(lo) - 1) & (rows_grid <= np.ceil(hi) + 1)
            sub = img[:, uniq]
            sub[mask] = colour
            img[:, uniq] = sub
        x = int(round(float(self._col(now, t0))))
        img[self.top:self.bottom + 1, max(x - 1, 0):x + 1] = (255, 220, 0)
        draw_text(img, self.w - self.size // 3, self.size // 3, f"t = {now:.2f} s",
                  (255, 220, 0), self.size, anchor="right")
        return img


# --- progress ------------------------------------------------------------------------------

class Progress:
    """Frames rendered, on stderr: a tqdm bar on a terminal, else a line at every 10 %."""

    def __init__(self, total: int, label: str = "render", stream=None):
        self.total, self.label, self.done = max(int(total), 1), label, 0
        self.stream = stream if stream is not None else sys.stderr
        self._bar = None
        self._next_pct = 10
        if self.stream.isatty():
            from tqdm import tqdm
            self._bar = tqdm(total=self.total, desc=label, unit="frame", file=self.stream,
                             dynamic_ncols=True, leave=False)

    def update(self, n: int = 1) -> None:
        self.done += n
        if self._bar is not None:
            self._bar.update(n)
            return
        pct = 100 * self.done // self.total
        if pct >= self._next_pct:
            print(f"{self.label}: {pct}% ({self.done}/{self.total} frames)", file=self.stream,
                  flush=True)
            self._next_pct = (pct // 10 + 1) * 10

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


# --- the video -----------------------------------------------------------------------------

class VideoRecorder:
    """The ``on_tick`` hook of ``Simulation.run``: renders every ``every`` ticks into an mp4."""

    def __init__(self, scenario: Scenario, out: Path, camera: str = "chase", fps: float = 30.0,
                 width: int = 640, height: int = 480, progress: bool = True):
        """The recorder's settings are checked here, before anything is simulated."""
        import imageio.v2 as imageio

        if camera not in CAMERAS:
            raise UserError(f"--camera {camera!r}: allowed: {', '.join(CAMERAS)}")
        if not (fps > 0):
            raise UserError(f"--fps {fps!r}: must be > 0")
        if width % 16 or height % 16 or width < 64 or height < 64:
            raise UserError(f"frame size {width}x{height}: width and height must be multiples of "
                            "16, at least 64")
        rate = scenario.sim.control_rate_hz
        self.every = max(1, int(round(rate / fps)))
        self.fps = rate / self.every
        self.camera, self.width, self.height = camera, width, height
        self.name = scenario.name
        self.panel_width = width // 2 // 16 * 16 or 16
        ticks = int(round(scenario.duration_s * rate)) + 1
        self.expected_frames = len(range(0, ticks, self.every))
        self.plan: RunPlan | None = None
        self.frames = 0
        self.render_wall_s = 0.0
        """Wall time spent in this hook (rendering, overlays, encoding), s."""
        self._renderer: mujoco.Renderer | None = None
        self._strip: BetaStrip | None = None
        self._progress = Progress(self.expected_frames) if progress else None
        self._heading: float | None = None
        self._cam = mujoco.MjvCamera()
        self._writer = imageio.get_writer(str(out), fps=self.fps, codec="libx264",
                                          quality=7, macro_block_size=16, ffmpeg_log_level="error")

    def attach(self, plan: RunPlan) -> None:
        """The run being recorded (its traffic and log layout)."""
        self.plan = plan
        layout = LogLayout(run.estimate_columns(plan))
        self._t, self._beta = layout.index("t_s"), layout.index("beta_rad")
        self._beta_hat = (layout.index("beta_hat_rad") if "beta_hat_rad" in layout.columns
                          else None)
        names = HUD_COLUMNS + (("beta_hat_rad",) if self._beta_hat is not None else ())
        self._hud = [(n, layout.index(n)) for n in names]
        self._strip = BetaStrip(self.panel_width, self.height, plan.duration_s,
                                estimate=self._beta_hat is not None)
        self._yaw, self._x, self._y = (layout.index(n) for n in ("yaw_rad", "x_m", "y_m"))
        tune_model(plan.world.model)
        cam_id = mujoco.mj_name2id(plan.world.model, mujoco.mjtObj.mjOBJ_CAMERA, COURSE_CAMERA)
        self._course_id = cam_id
        self._course_width_m = course_view(course_points(plan.scenario),
                                           self.width / self.height).width_m

    def __call__(self, k: int, car: CarPhysics, table: np.ndarray) -> None:
        if k % self.every:
            return
        started = time.perf_counter()
        try:
            self.frame(k, car, table)
        finally:
            self.render_wall_s += time.perf_counter() - started

    def _chase_camera(self, row: np.ndarray) -> mujoco.MjvCamera:
        """Behind the car along its direction of travel (heading + beta), smoothed."""
        vx, vy = row[self._hud[1][1]], row[self._hud[2][1]]
        course = row[self._yaw] + (row[self._beta] if math.hypot(vx, vy) > 1.0 else 0.0)
        if not np.isfinite(course):
            course = self._heading if self._heading is not None else 0.0
        if self._heading is None:
            self._heading = course
        else:
            delta = (course - self._heading + np.pi) % (2 * np.pi) - np.pi
            alpha = 1 - math.exp(-self.every / self.plan.scenario.sim.control_rate_hz
                                 / CHASE_HEADING_TAU_S)
            self._heading += alpha * delta
        cam = self._cam
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = (row[self._x], row[self._y], 0.8)
        cam.distance, cam.elevation = CHASE_DISTANCE_M, CHASE_ELEVATION_DEG
        cam.azimuth = math.degrees(self._heading)
        return cam

    def frame(self, k: int, car: CarPhysics, table: np.ndarray) -> None:
        """Render, overlay and encode the frame of row k."""
        if self._renderer is None:
            try:
                self._renderer = mujoco.Renderer(car.model, self.height, self.width)
            except Exception as exc:  # no GL context: say how to get one
                raise UserError(f"cannot render ({type(exc).__name__}: {exc}); on a machine "
                                "without a display set MUJOCO_GL=egl") from None
        r, row = self._renderer, table[k]
        if self.camera == "chase":
            r.update_scene(car.data, camera=self._chase_camera(row))
        else:
            r.update_scene(car.data, camera=self._course_id)
            for cx, cy in self.plan.cones:
                _add_marker(r.scene, cx, cy, max(CONE_RADIUS_M, 0.004 * self._course_width_m),
                            (1.0, 0.42, 0.0, 0.9))
            _add_marker(r.scene, row[self._x], row[self._y],
                        max(3.0, 0.012 * self._course_width_m))
        add_car_shadow(r.scene, row[self._x], row[self._y], row[self._yaw])
        add_traffic(r.scene, self.plan, row[self._t])
        image = r.render()
        draw_hud(image, {n: float(row[i]) for n, i in self._hud}, self.name)
        series = [(table[:k + 1, self._beta], (255, 70, 70))]
        if self._beta_hat is not None:
            series.insert(0, (table[:k + 1, self._beta_hat], (0, 220, 255)))
        panel = self._strip.draw(table[:k + 1, self._t], series)
        self._writer.append_data(np.concatenate([image, panel], axis=1))
        self.frames += 1
        if self._progress is not None:
            self._progress.update()

    def close(self) -> None:
        if self._progress is not None:
            self._progress.close()
        self._writer.close()
        if self._renderer is not None:
            self._renderer.close()


def simulate(scenario: Scenario, seed: int, controller: str, estimator: str | None, out: Path,
             camera: str = "chase", fps: float = 30.0, width: int = 640, height: int = 480,
             progress: bool = True) -> tuple[RunPlan, Episode, VideoRecorder]:
    """Run the scenario as ``mjslip run`` does, writing its video to ``out``; the episode's
    wall time excludes the rendering (``recorder.render_wall_s``)."""
    recorder = VideoRecorder(scenario, out, camera, fps, width, height, progress)
    try:
        plan = make_plan(scenario, seed, controller, estimator,
                         world_edit=visual_edit(scenario, width, height))
        recorder.attach(plan)
        episode = run.simulate(plan, on_tick=recorder)
    finally:
        recorder.close()
    episode = dataclasses.replace(
        episode, wall_time_s=max(episode.wall_time_s - recorder.render_wall_s, 1e-9))
    return plan, episode, recorder


# --- the viewer ----------------------------------------------------------------------------

def view(plan: RunPlan, width: int = 1024, height: int = 768) -> None:
    """The dm_control viewer on ``plan`` (made with ``visual_edit``), the plan's controller as
    its policy: it opens running, on a camera tracking the car from behind (drag to turn it,
    Esc for the free camera, [ and ] for the model's cameras), traffic drawn as in the video."""
    from mjslip import env as env_mod
    environment = env_mod.build(plan)
    policy = env_mod.controller_policy(environment)
    task = environment.task

    def car_pose():
        car = environment.physics.car
        x, y, _ = car.position_m()
        return float(x), float(y), car.yaw_rad()

    launch_viewer(plan, environment, policy, car_pose, lambda: task.k * task.control_dt_s,
                  width, height)


def launch_viewer(plan: RunPlan, environment, policy, car_pose, time_s, width: int = 1024,
                  height: int = 768) -> None:
    """The viewer application on an environment of ``plan``'s world (a live run, or a
    recording played back: ``mjslip.replay``); ``car_pose() -> (x, y, yaw)`` and
    ``time_s()`` place the car's shadow and the traffic each frame."""
    tune_model(plan.world.model)
    from dm_control.viewer import application  # after the environment chose the GL backend
    model = plan.world.model
    chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    yaw_deg = math.degrees(plan.start_pose[2])

    def scene_callback(_model, _data, scene) -> None:
        scene = getattr(scene, "ptr", scene)
        x, y, yaw = car_pose()
        add_car_shadow(scene, x, y, yaw)
        add_traffic(scene, plan, time_s())

    class App(application.Application):
        def __init__(self):
            super().__init__(title=f"mjslip view: {plan.name}", width=width, height=height)
            self._viewer._scene_callback = scene_callback
            self._pause_subject.toggle()  # open running

        def _perform_deferred_reload(self, params):
            super()._perform_deferred_reload(params)
            free = self._viewer._free_camera
            free._tracked_body_idx = chassis
            free._update_camera_mode()
            cam = self._viewer.camera._camera
            cam.distance, cam.elevation, cam.azimuth = CHASE_DISTANCE_M + 3, -15.0, yaw_deg

    App().launch(environment, policy=policy)
