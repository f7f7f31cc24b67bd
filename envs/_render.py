"""Drawing for the environments: numpy rasterisation, a PNG writer and the pygame window.

Frames are ``(height, width, 3)`` ``uint8`` arrays drawn with numpy alone, so ``rgb_array``
rendering (and the domestic robot's image observation) needs no pygame. Only
:class:`HumanWindow`, used by ``render_mode="human"``, imports pygame, and only when it first
shows a frame.

Pixel coordinates are ``(column, row)`` floats with row 0 at the top; a pixel ``(c, r)`` is
covered when its centre ``(c + 0.5, r + 0.5)`` lies inside the shape. :class:`View` maps world
coordinates (``x`` to the right, ``y`` up, metres) to pixels.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rdr_advice import frames
from rdr_advice.errors import ConfigError
from rdr_advice.extras import require

__all__ = [
    "View",
    "fill_rect",
    "fill_polygon",
    "fill_circle",
    "draw_segment",
    "draw_polyline",
    "disc_offsets",
    "write_png",
    "HumanWindow",
]

Color = tuple[int, int, int]


class View:
    """The map from a world rectangle ``[x0, x1] x [y0, y1]`` to an image of ``width x height``
    pixels (``scale`` pixels per metre; ``y`` grows upwards in the world, downwards in rows)."""

    def __init__(self, x0: float, y0: float, x1: float, y1: float, scale: float) -> None:
        self.x0, self.y0, self.x1, self.y1 = float(x0), float(y0), float(x1), float(y1)
        self.scale = float(scale)
        self.width = int(round((self.x1 - self.x0) * self.scale))
        self.height = int(round((self.y1 - self.y0) * self.scale))

    def px(self, x: float, y: float) -> tuple[float, float]:
        """The pixel coordinates ``(column, row)`` of the world point ``(x, y)``."""
        return (x - self.x0) * self.scale, (self.y1 - y) * self.scale

    def pts(self, points: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
        return [self.px(x, y) for x, y in points]

    def blank(self, color: Color) -> np.ndarray:
        frame = np.empty((self.height, self.width, 3), dtype=np.uint8)
        frame[:, :] = color
        return frame


def _window(img: np.ndarray, c0: float, r0: float, c1: float, r1: float):
    """Integer pixel bounds (clipped to the image) of the box ``[c0, c1] x [r0, r1]`` and the
    pixel-centre grids inside it; ``None`` when the box misses the image."""
    h, w = img.shape[:2]
    ci0, ci1 = max(int(math.floor(c0)), 0), min(int(math.ceil(c1)), w)
    ri0, ri1 = max(int(math.floor(r0)), 0), min(int(math.ceil(r1)), h)
    if ci0 >= ci1 or ri0 >= ri1:
        return None
    cols = np.arange(ci0, ci1, dtype=np.float64) + 0.5
    rows = np.arange(ri0, ri1, dtype=np.float64) + 0.5
    return ci0, ci1, ri0, ri1, cols[None, :], rows[:, None]


def fill_rect(img: np.ndarray, c0: float, r0: float, c1: float, r1: float, color: Color) -> None:
    """Fill the axis-aligned pixel box between corners ``(c0, r0)`` and ``(c1, r1)``."""
    lo_c, hi_c = sorted((c0, c1))
    lo_r, hi_r = sorted((r0, r1))
    h, w = img.shape[:2]
    ci0, ci1 = max(int(round(lo_c)), 0), min(int(round(hi_c)), w)
    ri0, ri1 = max(int(round(lo_r)), 0), min(int(round(hi_r)), h)
    if ci0 < ci1 and ri0 < ri1:
        img[ri0:ri1, ci0:ci1] = color


def fill_polygon(img: np.ndarray, points: Sequence[tuple[float, float]], color: Color) -> None:
    """Fill a simple polygon given by its pixel vertices (even-odd rule)."""
    pts = np.asarray(points, dtype=np.float64)
    win = _window(img, pts[:, 0].min(), pts[:, 1].min(), pts[:, 0].max(), pts[:, 1].max())
    if win is None:
        return
    ci0, ci1, ri0, ri1, cx, cy = win
    inside = np.zeros((ri1 - ri0, ci1 - ci0), dtype=bool)
    nxt = np.roll(pts, -1, axis=0)
    for (xa, ya), (xb, yb) in zip(pts, nxt):
        if ya == yb:
            continue
        crosses = (ya > cy) != (yb > cy)
        x_cross = xa + (cy - ya) * (xb - xa) / (yb - ya)
        inside ^= crosses & (cx < x_cross)
    img[ri0:ri1, ci0:ci1][inside] = color


def fill_circle(img: np.ndarray, c: float, r: float, radius: float, color: Color) -> None:
    """Fill the disc of ``radius`` pixels centred at pixel ``(c, r)``."""
    win = _window(img, c - radius, r - radius, c + radius, r + radius)
    if win is None:
        return
    ci0, ci1, ri0, ri1, cx, cy = win
    inside = (cx - c) ** 2 + (cy - r) ** 2 <= radius * radius
    img[ri0:ri1, ci0:ci1][inside] = color


def draw_segment(img: np.ndarray, a: tuple[float, float], b: tuple[float, float], width: float,
                 color: Color) -> None:
    """Draw the segment ``a``-``b`` as a band ``width`` pixels wide with round ends."""
    half = max(width, 1.0) / 2.0
    (ac, ar), (bc, br) = a, b
    win = _window(img, min(ac, bc) - half, min(ar, br) - half, max(ac, bc) + half,
                  max(ar, br) + half)
    if win is None:
        return
    ci0, ci1, ri0, ri1, cx, cy = win
    dc, dr = bc - ac, br - ar
    length2 = dc * dc + dr * dr
    if length2 == 0.0:
        t = 0.0
    else:
        t = np.clip(((cx - ac) * dc + (cy - ar) * dr) / length2, 0.0, 1.0)
    dist2 = (cx - (ac + t * dc)) ** 2 + (cy - (ar + t * dr)) ** 2
    img[ri0:ri1, ci0:ci1][dist2 <= half * half] = color


def draw_polyline(img: np.ndarray, points: Sequence[tuple[float, float]], width: float,
                  color: Color) -> None:
    """Draw consecutive segments through ``points``."""
    for a, b in zip(points[:-1], points[1:]):
        draw_segment(img, a, b, width, color)


def disc_offsets(radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Row and column offsets of the pixels of a disc of ``radius`` pixels around a pixel, for
    drawing a small moving disc by fancy indexing."""
    reach = int(math.ceil(radius))
    dr, dc = np.mgrid[-reach:reach + 1, -reach:reach + 1]
    keep = dr * dr + dc * dc <= radius * radius
    return dr[keep].astype(np.intp), dc[keep].astype(np.intp)


def write_png(path: str | Path, frame: np.ndarray) -> None:
    """Write an ``(h, w, 3)`` ``uint8`` frame as an 8-bit RGB PNG (deterministic bytes)."""
    frame = np.ascontiguousarray(frame)
    if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
        raise ConfigError(f"write_png expects an (h, w, 3) uint8 frame, got {frame.dtype} "
                         f"{frame.shape}")
    frames.write_png(path, frame, compression=9)


class HumanWindow:
    """A pygame window that shows frames at ``fps``; pygame is imported on the first frame.

    Used only by ``render_mode="human"``: no other mode creates one.
    """

    def __init__(self, title: str, fps: float) -> None:
        self.title = title
        self.fps = fps
        self._pygame = None
        self._screen = None
        self._clock = None

    def show(self, frame: np.ndarray) -> None:
        if self._screen is None:
            os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
            pygame = require("pygame", extra="window", purpose="render_mode='human'")
            self._pygame = pygame
            pygame.display.init()
            self._screen = pygame.display.set_mode((frame.shape[1], frame.shape[0]))
            pygame.display.set_caption(self.title)
            self._clock = pygame.time.Clock()
        pygame = self._pygame
        surface = pygame.surfarray.make_surface(np.ascontiguousarray(frame.swapaxes(0, 1)))
        self._screen.blit(surface, (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.fps)

    @property
    def is_open(self) -> bool:
        return self._screen is not None

    def close(self) -> None:
        if self._screen is not None:
            self._pygame.display.quit()
            self._screen = None
            self._clock = None
