"""Text composited onto frames: anti-aliased glyphs from matplotlib's FreeType, no GL.

MuJoCo's own overlay text needs the GL context between render and read-back, which
:class:`mujoco.Renderer` does not expose, and its 3D labels are white only. Captions are
therefore rasterised once per distinct string with matplotlib's bundled DejaVu Sans (always
present where matplotlib is) and alpha-blended onto the RGB frame with numpy.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=8)
def _font(size_px: int):
    from matplotlib import font_manager, ft2font

    font = ft2font.FT2Font(font_manager.findfont("DejaVu Sans"))
    font.set_size(size_px, 72)  # at 72 dpi one point is one pixel
    return font


@lru_cache(maxsize=4096)
def text_mask(text: str, size_px: int) -> np.ndarray:
    """Coverage of ``text`` as floats in [0, 1], shape (height, width), baseline-aligned."""
    font = _font(size_px)
    font.set_text(text, 0.0)
    font.draw_glyphs_to_bitmap(antialiased=True)
    img = np.asarray(font.get_image(), dtype=np.float32) / 255.0
    # FT2Font crops to the ink; pad to a fixed line height so that lines align.
    line = int(round(size_px * 1.25))
    descent = font.get_descent() / 64.0
    top = max(0, line - int(round(descent)) - img.shape[0] - int(round(size_px * 0.05)))
    out = np.zeros((max(line, top + img.shape[0]), img.shape[1] + 2), np.float32)
    out[top : top + img.shape[0], 1 : 1 + img.shape[1]] = img
    return out


def text_size(text: str, size_px: int) -> tuple[int, int]:
    """Width and height in pixels that :func:`draw_text` will cover."""
    h, w = text_mask(text, size_px).shape
    return w, h


def draw_box(frame: np.ndarray, x: int, y: int, w: int, h: int, rgb, alpha: float) -> None:
    """Blend a filled rectangle into ``frame`` (uint8, H x W x 3) in place, clipped."""
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + w, frame.shape[1]), min(y + h, frame.shape[0])
    if x1 <= x0 or y1 <= y0:
        return
    region = frame[y0:y1, x0:x1].astype(np.float32)
    region += alpha * (np.asarray(rgb, np.float32) * 255.0 - region)
    frame[y0:y1, x0:x1] = region.astype(np.uint8)


def draw_text(
    frame: np.ndarray, text: str, x: int, y: int, size_px: int, rgb=(1, 1, 1), alpha: float = 1.0
) -> tuple[int, int]:
    """Blend ``text`` into ``frame`` with its top-left corner at (x, y); return its size."""
    mask = text_mask(text, size_px)
    h, w = mask.shape
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + w, frame.shape[1]), min(y + h, frame.shape[0])
    if x1 > x0 and y1 > y0:
        a = alpha * mask[y0 - y : y1 - y, x0 - x : x1 - x, None]
        region = frame[y0:y1, x0:x1].astype(np.float32)
        region += a * (np.asarray(rgb, np.float32) * 255.0 - region)
        frame[y0:y1, x0:x1] = region.astype(np.uint8)
    return w, h
