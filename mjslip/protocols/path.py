"""Plane curves for roads and reference paths, sampled at a fixed arc-length step.

A path is built from segments, each with a curvature that varies linearly
along its length: ``straight`` (0), ``arc`` (1/R, left positive), or
``clothoid`` (from ``curvature_start`` to ``curvature_end``). One mechanism
integrates them all: heading psi(s) = psi0 + int kappa ds, and
(x, y) = int (cos psi, sin psi) ds, with the midpoint rule on a fine step.
Waypoint paths (a scenario's own ``reference.waypoints``) join knots (x_i, y_i), x
increasing, with cosine blends of y, so heading is continuous and the path
is flat at every knot.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjslip.errors import UserError
from mjslip.schema import field

STEP_M = 0.1


@dataclasses.dataclass(frozen=True)
class Segment:
    """One piece of a centreline (the scenario's ``road.segments`` items)."""

    kind: str = field("straight", "straight | arc | clothoid",
                      choices=("straight", "arc", "clothoid"))
    length_m: float = field(0.0, "length, m (arcs: 0 = from radius and angle)", 0.0, 1e5, False)
    radius_m: float = field(0.0, "arc radius, m, > 0 left, < 0 right", -1e5, 1e5)
    angle_deg: float = field(0.0, "arc angle, deg", 0.0, 3600.0, False)
    curvature_start: float = field(0.0, "clothoid start curvature, 1/m (left positive)", -1.0,
                                   1.0, False)
    curvature_end: float = field(0.0, "clothoid end curvature, 1/m", -1.0, 1.0, False)

    def curvature_and_length(self) -> tuple[float, float, float]:
        if self.kind == "straight":
            return 0.0, 0.0, self.length_m
        if self.kind == "arc":
            length = self.length_m or abs(self.radius_m) * np.radians(self.angle_deg)
            return 1.0 / self.radius_m, 1.0 / self.radius_m, length
        return self.curvature_start, self.curvature_end, self.length_m


@dataclasses.dataclass
class Path:
    """A sampled plane curve: arc length s, position, heading and curvature."""

    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    kappa: np.ndarray
    closed: bool = False
    """A loop: arc length wraps around (a circuit driven for several laps)."""

    @property
    def length_m(self) -> float:
        return float(self.s[-1])

    @classmethod
    def from_segments(cls, segments: list[Segment], x0: float = 0.0, y0: float = 0.0,
                      psi0: float = 0.0) -> "Path":
        kappa_parts = []
        for seg in segments:
            k0, k1, length = seg.curvature_and_length()
            n = max(int(np.ceil(length / STEP_M)), 1)
            frac = (np.arange(n) + 0.5) / n
            kappa_parts.append((k0 + (k1 - k0) * frac, np.full(n, length / n)))
        kappa_mid = np.concatenate([k for k, _ in kappa_parts])
        ds = np.concatenate([d for _, d in kappa_parts])
        psi = psi0 + np.concatenate([[0.0], np.cumsum(kappa_mid * ds)])
        psi_mid = 0.5 * (psi[1:] + psi[:-1])
        x = x0 + np.concatenate([[0.0], np.cumsum(np.cos(psi_mid) * ds)])
        y = y0 + np.concatenate([[0.0], np.cumsum(np.sin(psi_mid) * ds)])
        s = np.concatenate([[0.0], np.cumsum(ds)])
        kappa = np.concatenate([kappa_mid[:1], 0.5 * (kappa_mid[1:] + kappa_mid[:-1]),
                                kappa_mid[-1:]])
        return cls(s, x, y, psi, kappa)

    @classmethod
    def from_waypoints(cls, points: list[tuple[float, float]]) -> "Path":
        """Knots with increasing x joined by cosine blends of y."""
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise UserError(f"waypoints must be a list of at least two [x, y] pairs, got {points}")
        if np.any(np.diff(pts[:, 0]) <= 0):
            raise UserError(f"waypoints must have strictly increasing x, got {points}")
        x = np.arange(pts[0, 0], pts[-1, 0] + STEP_M / 2, STEP_M / 2)
        i = np.clip(np.searchsorted(pts[:, 0], x, side="right") - 1, 0, len(pts) - 2)
        t = (x - pts[i, 0]) / (pts[i + 1, 0] - pts[i, 0])
        y = pts[i, 1] + (pts[i + 1, 1] - pts[i, 1]) * (1 - np.cos(np.pi * t)) / 2
        return cls.from_xy(x, y)

    @classmethod
    def from_xy(cls, x: np.ndarray, y: np.ndarray, closed: bool = False) -> "Path":
        """Heading and curvature by central differences; a closed curve (its last point on
        its first) is differenced through the seam, so both are continuous there (one-sided
        differences at the ends made the curvature dip where a lap meets the next)."""
        ds = np.hypot(np.diff(x), np.diff(y))
        s = np.concatenate([[0.0], np.cumsum(ds)])
        if not closed:
            psi = np.unwrap(np.arctan2(np.gradient(y), np.gradient(x)))
            kappa = np.gradient(psi) / np.maximum(np.gradient(s), 1e-9)
            return cls(s, x, y, psi, kappa)
        # Each end padded with its two neighbours across the seam (central differences of
        # the heading need one, those of the curvature two).
        xe = np.concatenate([x[-3:-1], x, x[1:3]])
        ye = np.concatenate([y[-3:-1], y, y[1:3]])
        se = np.concatenate([-ds[-2:][::-1].cumsum()[::-1], s, s[-1] + ds[:2].cumsum()])
        psi = np.unwrap(np.arctan2(np.gradient(ye), np.gradient(xe)))
        kappa = np.gradient(psi) / np.maximum(np.gradient(se), 1e-9)
        return cls(s, x, y, psi[2:-2], kappa[2:-2], closed=True)

    def offset(self, lateral_m: float) -> "Path":
        """The parallel curve lateral_m to the left."""
        x = self.x - lateral_m * np.sin(self.psi)
        y = self.y + lateral_m * np.cos(self.psi)
        return Path.from_xy(x, y, closed=self.closed)

    def at(self, s_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position and heading at arc length s.

        A loop wraps around, its heading continuous from lap to lap (each lap adds the
        loop's turn, e.g. 2 pi); an open path continues straight beyond its ends, so a
        driver looking past the end keeps going the same way.
        """
        laps = 0.0
        if self.closed:
            laps = np.floor(np.asarray(s_m) / self.length_m)
            s_m = s_m - laps * self.length_m
        inside = np.clip(s_m, 0.0, self.length_m)
        x, y = np.interp(inside, self.s, self.x), np.interp(inside, self.s, self.y)
        psi = np.interp(inside, self.s, self.psi) + laps * (self.psi[-1] - self.psi[0])
        beyond = np.asarray(s_m) - inside
        return x + beyond * np.cos(psi), y + beyond * np.sin(psi), psi

    def curvature_at(self, s_m: float) -> float:
        """Curvature at arc length s (0 beyond the ends of an open path)."""
        if self.closed:
            s_m = s_m % self.length_m
        elif not 0.0 <= s_m <= self.length_m:
            return 0.0
        return float(np.interp(s_m, self.s, self.kappa))

    def speed_limit_ahead(self, s_m: float, distance_m: float, ay_max_mps2: float,
                          decel_mps2: float) -> float:
        """Highest speed at s from which braking at ``decel`` reaches every point s' of
        [s, s + distance] at no more than its curvature limit (wrapping on a loop):
        min over s' of sqrt(ay_max / |kappa(s')| + 2 decel (s' - s)), m/s (inf if straight)."""
        if self.closed:
            s_m = s_m % self.length_m
        lo, hi = np.searchsorted(self.s, (s_m, s_m + distance_m))
        idx = np.arange(lo, min(hi + 1, len(self.s)))
        ahead = self.s[idx] - s_m
        if self.closed and s_m + distance_m > self.length_m:
            wrap = np.arange(int(np.searchsorted(self.s, s_m + distance_m - self.length_m)) + 1)
            idx = np.concatenate([idx, wrap])
            ahead = np.concatenate([ahead, self.s[wrap] + self.length_m - s_m])
        kappa = np.abs(self.kappa[idx])
        bends = kappa > 1e-6
        if not bends.any():
            return np.inf
        v_sq = ay_max_mps2 / kappa[bends] + 2.0 * decel_mps2 * np.maximum(ahead[bends], 0.0)
        return float(np.sqrt(v_sq.min()))

    def project(self, x: float, y: float, s_hint: float | None = None,
                window_m: float = 30.0) -> tuple[float, float]:
        """(s, lateral offset, left positive) of the nearest path point.

        With s_hint only the window around it is searched, so a path that
        comes back near itself is followed, not jumped.
        """
        n = len(self.s)
        if s_hint is None:
            candidates = np.arange(n)
        elif self.closed:
            centre = int(np.searchsorted(self.s, s_hint % self.length_m))
            half = int(window_m / (self.length_m / (n - 1))) + 1
            candidates = np.arange(centre - half, centre + half) % n
        else:
            lo, hi = np.searchsorted(self.s, (s_hint - window_m, s_hint + window_m))
            lo = min(int(lo), n - 1)
            candidates = np.arange(lo, max(int(hi), lo) + 1).clip(max=n - 1)
        dx, dy = x - self.x[candidates], y - self.y[candidates]
        i = int(candidates[int(np.argmin(dx * dx + dy * dy))])
        lateral = -(x - self.x[i]) * np.sin(self.psi[i]) + (y - self.y[i]) * np.cos(self.psi[i])
        along = (x - self.x[i]) * np.cos(self.psi[i]) + (y - self.y[i]) * np.sin(self.psi[i])
        s_new = self.s[i] + along
        if self.closed:
            laps = 0.0 if s_hint is None else np.round((s_hint - s_new) / self.length_m)
            return float(s_new + laps * self.length_m), float(lateral)
        return float(s_new), float(lateral)

    def first_crossing(self, spacing_m: float = 2.0) -> tuple[float, float] | None:
        """Arc lengths (s_a, s_b) of the first self-crossing found (the smallest s_a, then
        s_b), or None.

        The path is cut into chords of about ``spacing_m``; only chords whose midpoints share
        a grid cell, or sit in neighbouring cells, can cross (a cell is as wide as the
        longest chord), so the work and memory grow with the number of chords, not its
        square: a 100 km road is a few hundred thousand pairs, not 10^9.
        """
        idx = np.unique(np.append(np.searchsorted(self.s, np.arange(0, self.length_m, spacing_m)),
                                  len(self.s) - 1))
        p = np.stack([self.x[idx], self.y[idx]], axis=1)
        a, b = p[:-1], p[1:]
        n = len(a)
        if n < 3:
            return None
        d = b - a
        cell = max(float(np.max(np.hypot(d[:, 0], d[:, 1]))), 1e-9)
        keys = np.floor((a + b) / 2 / cell).astype(np.int64)
        order = np.lexsort((keys[:, 1], keys[:, 0]))
        sorted_keys = keys[order]
        pairs_i, pairs_j = [], []
        for ox in (-1, 0, 1):
            for oy in (-1, 0, 1):
                target = keys + np.array([ox, oy])
                lo = _search_rows(sorted_keys, target, "left")
                hi = _search_rows(sorted_keys, target, "right")
                counts = hi - lo
                if not counts.any():
                    continue
                i = np.repeat(np.arange(n), counts)
                starts = np.repeat(lo, counts)
                within = np.arange(len(i)) - np.repeat(np.cumsum(counts) - counts, counts)
                pairs_i.append(i)
                pairs_j.append(order[starts + within])
        i, j = np.concatenate(pairs_i), np.concatenate(pairs_j)
        gap = np.abs(i - j)
        far = gap > 1
        if self.closed:  # the last chord joins the first
            far &= gap < n - 1
        i, j = i[far], j[far]
        # Chord i against chord j: solve a_i + t d_i = a_j + u d_j.
        cross = d[i, 0] * d[j, 1] - d[i, 1] * d[j, 0]
        diff = a[j] - a[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (diff[:, 0] * d[j, 1] - diff[:, 1] * d[j, 0]) / cross
            u = (diff[:, 0] * d[i, 1] - diff[:, 1] * d[i, 0]) / cross
        hit = (t > 0) & (t < 1) & (u > 0) & (u < 1)
        if not hit.any():
            return None
        i, j = i[hit], j[hit]
        first = np.lexsort((j, i))[0]
        return float(self.s[idx[i[first]]]), float(self.s[idx[j[first]]])


def _search_rows(sorted_keys: np.ndarray, targets: np.ndarray, side: str) -> np.ndarray:
    """np.searchsorted for rows (x, y) of int64 keys sorted lexicographically."""
    packed = sorted_keys[:, 0].astype(np.float64) * 2.0 ** 32 + sorted_keys[:, 1]
    wanted = targets[:, 0].astype(np.float64) * 2.0 ** 32 + targets[:, 1]
    return np.searchsorted(packed, wanted, side=side)
