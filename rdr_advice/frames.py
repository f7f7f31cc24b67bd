"""Frames for the trainer: ``(h, w, 3)`` ``uint8`` images cut to what moved, shrunk, and
joined side by side into strips of the last few frames.

Nothing here draws a world: frames come from an environment (its ``rgb_array`` render, or a
world's drawing of a state from its features) through the front end that knows it; this module
only cuts, shrinks and joins them, with numpy alone, and writes them as PNG.

* :func:`as_rgb`: any frame as a contiguous ``(h, w, 3)`` ``uint8`` array;
* :func:`thumbnail`: a frame shrunk (every ``k``-th pixel) to at most a width;
* :func:`motion_box`: the box around what moved across a few frames;
* :func:`strip`: frames side by side on a white ground, a gap between them, in one image, cut to
  what moved (what a collision pause shows of the steps before the crash);
* :func:`png_bytes` / :func:`write_png`: a frame as an 8-bit RGB PNG (the one PNG writer of the
  project: zlib and struct, because the image libraries are optional extras; the worlds' own
  ``rgb_array`` frames are written with it too).
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .errors import ConfigError

__all__ = ["as_rgb", "thumbnail", "motion_box", "strip", "png_bytes", "write_png"]


def as_rgb(frame: np.ndarray) -> np.ndarray:
    """``frame`` as a contiguous ``(h, w, 3)`` ``uint8`` array (grey repeated, alpha dropped,
    other dtypes clipped to ``[0, 255]``)."""
    frame = np.asarray(frame)
    if frame.ndim == 2:
        frame = np.repeat(frame[:, :, None], 3, axis=2)
    if frame.ndim != 3 or frame.shape[2] not in (3, 4):
        raise ConfigError(f"a frame is an (h, w, 3) array, got shape {frame.shape}")
    if frame.dtype != np.uint8:
        frame = np.clip(frame, 0, 255).astype(np.uint8)
    return np.ascontiguousarray(frame[:, :, :3])


def thumbnail(frame: np.ndarray, width: int = 320) -> np.ndarray:
    """``frame`` with every ``k``-th row and column kept, ``k`` the least that makes it at most
    ``width`` pixels wide (a copy; the frame itself when it is narrow enough)."""
    frame = as_rgb(frame)
    if width < 1:
        raise ConfigError(f"a thumbnail's width is a positive int, got {width!r}")
    k = max(1, math.ceil(frame.shape[1] / width))
    return frame if k == 1 else frame[::k, ::k].copy()


def motion_box(frames: Sequence[np.ndarray], *, margin: int = 32,
               least: int = 96) -> tuple[int, int, int, int] | None:
    """The box ``(row0, row1, col0, col1)`` around every pixel that is not the same in all the
    frames (what moved), grown by ``margin`` pixels and to at least ``least`` pixels a side,
    inside the frames; ``None`` when nothing moved or the frames differ in size."""
    tiles = [as_rgb(f) for f in frames]
    if len(tiles) < 2 or any(t.shape != tiles[0].shape for t in tiles):
        return None
    first = tiles[0]
    moved = np.zeros(first.shape[:2], dtype=bool)
    for tile in tiles[1:]:
        moved |= (tile != first).any(axis=2)
    rows, cols = np.flatnonzero(moved.any(axis=1)), np.flatnonzero(moved.any(axis=0))
    if not len(rows):
        return None
    height, width = first.shape[:2]

    def span(lo: int, hi: int, size: int) -> tuple[int, int]:
        lo, hi = lo - margin, hi + 1 + margin
        short = least - (hi - lo)
        if short > 0:
            lo, hi = lo - short // 2, hi + short - short // 2
        lo, hi = max(lo, 0), min(hi, size)
        return lo, hi

    r0, r1 = span(int(rows[0]), int(rows[-1]), height)
    c0, c1 = span(int(cols[0]), int(cols[-1]), width)
    return r0, r1, c0, c1


def strip(frames: Sequence[np.ndarray], *, gap: int = 4, crop: bool = True,
          tile_width: int = 320) -> np.ndarray:
    """The frames side by side, left to right in the order given, on a white ground with
    ``gap`` white columns between them; with ``crop``, each cut to the box around what moved
    (:func:`motion_box`), and each shrunk to at most ``tile_width`` pixels wide
    (:func:`thumbnail`). Shorter tiles are aligned to the top."""
    tiles = [as_rgb(f) for f in frames]
    if not tiles:
        raise ConfigError("a strip needs at least one frame")
    box = motion_box(tiles) if crop else None
    if box is not None:
        r0, r1, c0, c1 = box
        tiles = [t[r0:r1, c0:c1] for t in tiles]
    tiles = [thumbnail(t, tile_width) for t in tiles]
    height = max(t.shape[0] for t in tiles)
    width = sum(t.shape[1] for t in tiles) + gap * (len(tiles) - 1)
    out = np.full((height, width, 3), 255, dtype=np.uint8)
    column = 0
    for tile in tiles:
        out[:tile.shape[0], column:column + tile.shape[1]] = tile
        column += tile.shape[1] + gap
    return out


def png_bytes(frame: np.ndarray, *, compression: int = 6) -> bytes:
    """An ``(h, w, 3)`` (or ``(h, w)`` grey, see :func:`as_rgb`) frame as the bytes of an 8-bit
    RGB PNG, the same bytes for the same frame; ``compression`` is zlib's level (0-9)."""
    frame = as_rgb(frame)
    height, width = frame.shape[:2]
    raw = b"".join(b"\x00" + frame[row].tobytes() for row in range(height))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    return (b"\x89PNG\r\n\x1a\n"
            + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, compression)) + chunk(b"IEND", b""))


def write_png(path: str | Path, frame: np.ndarray, *, compression: int = 6) -> None:
    """Write :func:`png_bytes` of ``frame`` to ``path``."""
    Path(path).write_bytes(png_bytes(frame, compression=compression))
