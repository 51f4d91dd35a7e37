"""The video's and the viewer's scene: the visual world edit, the course camera, the drawn
shadow, traffic and markers (see ``mjslip.render``)."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from mjslip.protocols.courses import CONE_RADIUS_M
from mjslip.protocols.scenario import Scenario
from mjslip.runs.plan import RunPlan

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
