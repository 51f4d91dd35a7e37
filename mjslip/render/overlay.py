"""The frame's overlays: text, the heads-up display and the sideslip strip (see
``mjslip.render``)."""

from __future__ import annotations

import functools
import math

import numpy as np

from mjslip.render.scene import STRIP_WINDOW_S, mu_colour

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
