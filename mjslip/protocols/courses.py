"""Cone courses and the path through them: slalom, ISO 3888-2, ISO 3888-1.

Each layout returns a ``Course``: the cone positions, the side on which the
car passes each cone, and the x where the course ends; the reference path
through it is optimised for the car and the speed (``course_path``). Lane
widths follow the standards as the project's reference notes give them;
the entries marked (check) are documented parameters here:

- ISO 3888-2 (obstacle avoidance): sections 12 / 13.5 / 11 / 12.5 / 12 m,
  lane widths 1.1 w + 0.25, free, w + 1, free, max(1.3 w + 0.25, 3);
  the offset lane starts 1 m left of the entry lane's left edge (check); the
  exit lane is centred on the entry lane (check).
- ISO 3888-1 (double lane change): sections 15 / 30 / 25 / 25 / 15 m, lane
  widths 1.1 w + 0.25, free, 1.2 w + 0.25, free, 1.3 w + 0.25, lane offset
  3.5 m between centres (check).
- Slalom: cones on y = 0 every ``spacing_m``, passed on alternate sides, the
  first with the cone on the car's right.

w is the vehicle width. Cones are 0.15 m in radius (for hits).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

CONE_RADIUS_M = 0.15
CONE_PITCH_M = 3.0
"""Spacing of the cones along a lane boundary, m."""


class Course(NamedTuple):
    cones: list[tuple[float, float]]
    """Cone centres (x, y), m."""
    sides: list[int]
    """Per cone: +1 passed with the cone on the car's left, -1 on its right (empty without a
    course)."""
    end_x_m: float | None
    """x of the course's end (the far edge of its last gate), m; None without a course."""


def _sections(x0: float, lanes: list[tuple[float, float | None, float]]) -> Course:
    """lanes: (length, centre_y or None for free, width) from x0; a lane's cones stand one
    radius outside its edges, every ``CONE_PITCH_M`` or closer."""
    cones, sides, x = [], [], x0
    for length, centre, width in lanes:
        if centre is not None:
            n = max(int(np.ceil(length / CONE_PITCH_M)), 1)
            for cx in np.linspace(x, x + length, n + 1):
                for side in (-1, 1):
                    cones.append((float(cx), float(centre + side * (width / 2 + CONE_RADIUS_M))))
                    sides.append(side)
        x += length
    return Course(cones, sides, x)


def iso3888_2(width_m: float, x0: float) -> Course:
    entry = 1.1 * width_m + 0.25
    middle = width_m + 1.0
    exit_ = max(1.3 * width_m + 0.25, 3.0)
    offset = entry / 2 + 1.0 + middle / 2
    return _sections(x0, [(12.0, 0.0, entry), (13.5, None, 0), (11.0, offset, middle),
                          (12.5, None, 0), (12.0, 0.0, exit_)])


def iso3888_1(width_m: float, x0: float) -> Course:
    return _sections(x0, [(15.0, 0.0, 1.1 * width_m + 0.25), (30.0, None, 0),
                          (25.0, 3.5, 1.2 * width_m + 0.25), (25.0, None, 0),
                          (15.0, 0.0, 1.3 * width_m + 0.25)])


def slalom(spacing_m: float, count: int, x0: float) -> Course:
    """Cones on y = 0, the first with the cone on the car's right; the course ends one
    spacing after the last cone."""
    cones = [(x0 + i * spacing_m, 0.0) for i in range(count)]
    return Course(cones, [-1 if i % 2 == 0 else 1 for i in range(count)],
                  x0 + count * spacing_m)
