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

Modules: ``scene`` (the visual edit, cameras, drawn shadow and traffic),
``overlay`` (HUD and sideslip strip), ``video`` (the recorder and
``simulate``), ``viewer`` (``view``, ``launch_viewer``).
"""

from mjslip.render.overlay import (HUD_COLUMNS, BetaStrip, draw_hud, draw_text,
                                   hud_lines)
from mjslip.render.scene import (CAMERAS, CAR_BLUE, CONE_HEIGHT_M, COURSE_CAMERA,
                                 CourseView, add_car_shadow, add_traffic, course_points,
                                 course_view, mu_colour, tune_model, visual_edit)
from mjslip.render.video import Progress, VideoRecorder, simulate
from mjslip.render.viewer import launch_viewer, view

__all__ = ["HUD_COLUMNS", "BetaStrip", "draw_hud", "draw_text", "hud_lines", "CAMERAS",
           "CAR_BLUE", "CONE_HEIGHT_M", "COURSE_CAMERA", "CourseView", "add_car_shadow",
           "add_traffic", "course_points", "course_view", "mu_colour", "tune_model",
           "visual_edit", "Progress", "VideoRecorder", "simulate", "launch_viewer", "view"]
