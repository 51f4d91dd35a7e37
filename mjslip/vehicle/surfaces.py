"""Friction maps: road surfaces as rectangles with a friction coefficient each.

Plain records, apart from the world builder (``mjslip.vehicle.world``) that
turns them into road geoms, so that a scenario's friction map is made
without importing MuJoCo.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class Box:
    """An axis-aligned road rectangle on z = 0, world frame, m."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float


@dataclasses.dataclass(frozen=True)
class Surface:
    """A road surface: a friction coefficient and the rectangles it covers."""

    mu: float
    boxes: tuple[Box, ...]


def uniform(mu: float, x_min: float, x_max: float, half_width: float) -> list[Surface]:
    return [Surface(mu, (Box(x_min, x_max, -half_width, half_width),))]


def patches(base_mu: float, area: Box, patch_list: list[tuple[Box, float]]) -> list[Surface]:
    """A base surface with rectangular patches (later patches win where they overlap).

    The area is cut along every patch edge into cells, so no two road geoms
    overlap and each point of the road has exactly one mu.
    """
    xs = sorted({area.x_min, area.x_max} | {v for b, _ in patch_list for v in (b.x_min, b.x_max)
                                            if area.x_min < v < area.x_max})
    ys = sorted({area.y_min, area.y_max} | {v for b, _ in patch_list for v in (b.y_min, b.y_max)
                                            if area.y_min < v < area.y_max})
    cells: dict[float, list[Box]] = {}
    for x0, x1 in zip(xs[:-1], xs[1:]):
        for y0, y1 in zip(ys[:-1], ys[1:]):
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            mu = base_mu
            for box, patch_mu in patch_list:
                if box.x_min <= cx <= box.x_max and box.y_min <= cy <= box.y_max:
                    mu = patch_mu
            cells.setdefault(mu, []).append(Box(x0, x1, y0, y1))
    return [Surface(mu, tuple(boxes)) for mu, boxes in cells.items()]
