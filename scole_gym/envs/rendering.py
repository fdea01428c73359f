"""OpenGL-free rendering of the SCOLE configuration into RGB frames.

:func:`render_frame` draws one frame of the SCOLE structure (the rigid shuttle, the deformed mast,
the offset reflector, the actual and the target line of sight, and a few lines of text) into a
``(height, width, 3)`` ``uint8`` array using **numpy only** (no OpenGL, pygame or matplotlib), so
``render_mode="rgb_array"`` works on headless machines and in CI.  The projection is orthographic
along an inertial axis or the (1, 1, 1) diagonal; lines are clipped (Liang-Barsky), sampled every
half pixel and stamped for thickness; the reflector is a filled disc.  Text uses a built-in 5x7
bitmap font for digits, a-z (upper case drawn as lower case), space and ``. , = - + x : / ( ) % _
?``; other characters show as ``?``.

Deformations are tiny beside the 39.6 m mast, so the caller exaggerates them (the factor is only
printed).  :func:`show_frame` puts a frame in a matplotlib window for ``render_mode="human"``
(matplotlib, the ``plot`` extra, is imported only there).  The module keeps no state.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

__all__ = ["PALETTE", "FrameWindow", "draw_text", "render_frame", "show_frame", "text_size"]

# ---- colours ----------------------------------------------------------------------------------
PALETTE = MappingProxyType(
    {
        "background": (14, 16, 28),
        "shuttle": (150, 160, 185),
        "shuttle_nose": (240, 190, 70),  # edges of the body +x face, so the attitude reads unambiguously
        "mast": (90, 200, 255),
        "link": (60, 140, 190),  # mast tip -> reflector c.m.
        "reflector": (255, 215, 90),
        "reflector_rim": (190, 140, 40),
        "los": (80, 240, 120),
        "target": (255, 80, 90),
        "text": (235, 235, 235),
        "axes": (120, 125, 150),
    }
)
"""Colours (RGB) of the frame elements; the tests look pixels up by these values."""

VIEWS = ("x", "y", "z", "iso")

# ---- bitmap font --------------------------------------------------------------------------------
# Each glyph: 8 rows of 5 columns; rows 0-6 are the 5x7 cell, row 7 the descender (g, j, p, q, y, ,).
_GLYPH_ROWS = {
    " ": ["     "] * 8,
    "0": [" ### ", "#   #", "#  ##", "# # #", "##  #", "#   #", " ### ", "     "],
    "1": ["  #  ", " ##  ", "  #  ", "  #  ", "  #  ", "  #  ", " ### ", "     "],
    "2": [" ### ", "#   #", "    #", "   # ", "  #  ", " #   ", "#####", "     "],
    "3": ["#####", "   # ", "  #  ", "   # ", "    #", "#   #", " ### ", "     "],
    "4": ["   # ", "  ## ", " # # ", "#  # ", "#####", "   # ", "   # ", "     "],
    "5": ["#####", "#    ", "#### ", "    #", "    #", "#   #", " ### ", "     "],
    "6": ["  ## ", " #   ", "#    ", "#### ", "#   #", "#   #", " ### ", "     "],
    "7": ["#####", "    #", "   # ", "  #  ", " #   ", " #   ", " #   ", "     "],
    "8": [" ### ", "#   #", "#   #", " ### ", "#   #", "#   #", " ### ", "     "],
    "9": [" ### ", "#   #", "#   #", " ####", "    #", "   # ", " ##  ", "     "],
    "a": ["     ", "     ", " ### ", "    #", " ####", "#   #", " ####", "     "],
    "b": ["#    ", "#    ", "# ## ", "##  #", "#   #", "#   #", "#### ", "     "],
    "c": ["     ", "     ", " ### ", "#    ", "#    ", "#   #", " ### ", "     "],
    "d": ["    #", "    #", " ## #", "#  ##", "#   #", "#   #", " ####", "     "],
    "e": ["     ", "     ", " ### ", "#   #", "#####", "#    ", " ### ", "     "],
    "f": ["  ## ", " #  #", " #   ", "###  ", " #   ", " #   ", " #   ", "     "],
    "g": ["     ", "     ", " ####", "#   #", "#   #", " ####", "    #", " ### "],
    "h": ["#    ", "#    ", "# ## ", "##  #", "#   #", "#   #", "#   #", "     "],
    "i": ["  #  ", "     ", " ##  ", "  #  ", "  #  ", "  #  ", " ### ", "     "],
    "j": ["   # ", "     ", "  ## ", "   # ", "   # ", "   # ", "#  # ", " ##  "],
    "k": ["#    ", "#    ", "#  # ", "# #  ", "##   ", "# #  ", "#  # ", "     "],
    "l": [" ##  ", "  #  ", "  #  ", "  #  ", "  #  ", "  #  ", " ### ", "     "],
    "m": ["     ", "     ", "## # ", "# # #", "# # #", "#   #", "#   #", "     "],
    "n": ["     ", "     ", "# ## ", "##  #", "#   #", "#   #", "#   #", "     "],
    "o": ["     ", "     ", " ### ", "#   #", "#   #", "#   #", " ### ", "     "],
    "p": ["     ", "     ", "#### ", "#   #", "#   #", "#### ", "#    ", "#    "],
    "q": ["     ", "     ", " ## #", "#  ##", "#   #", " ####", "    #", "    #"],
    "r": ["     ", "     ", "# ## ", "##  #", "#    ", "#    ", "#    ", "     "],
    "s": ["     ", "     ", " ####", "#    ", " ### ", "    #", "#### ", "     "],
    "t": [" #   ", " #   ", "###  ", " #   ", " #   ", " #  #", "  ## ", "     "],
    "u": ["     ", "     ", "#   #", "#   #", "#   #", "#  ##", " ## #", "     "],
    "v": ["     ", "     ", "#   #", "#   #", "#   #", " # # ", "  #  ", "     "],
    "w": ["     ", "     ", "#   #", "#   #", "# # #", "# # #", " # # ", "     "],
    "x": ["     ", "     ", "#   #", " # # ", "  #  ", " # # ", "#   #", "     "],
    "y": ["     ", "     ", "#   #", "#   #", "#   #", " ####", "    #", " ### "],
    "z": ["     ", "     ", "#####", "   # ", "  #  ", " #   ", "#####", "     "],
    ".": ["     ", "     ", "     ", "     ", "     ", " ##  ", " ##  ", "     "],
    ",": ["     ", "     ", "     ", "     ", "     ", " ##  ", " ##  ", " #   "],
    "=": ["     ", "     ", "#####", "     ", "#####", "     ", "     ", "     "],
    "-": ["     ", "     ", "     ", "#####", "     ", "     ", "     ", "     "],
    "+": ["     ", "  #  ", "  #  ", "#####", "  #  ", "  #  ", "     ", "     "],
    ":": ["     ", " ##  ", " ##  ", "     ", " ##  ", " ##  ", "     ", "     "],
    "/": ["    #", "    #", "   # ", "  #  ", " #   ", "#    ", "#    ", "     "],
    "(": ["   # ", "  #  ", " #   ", " #   ", " #   ", "  #  ", "   # ", "     "],
    ")": [" #   ", "  #  ", "   # ", "   # ", "   # ", "  #  ", " #   ", "     "],
    "%": ["##   ", "##  #", "   # ", "  #  ", " #   ", "#  ##", "   ##", "     "],
    "_": ["     ", "     ", "     ", "     ", "     ", "     ", "#####", "     "],
    "?": [" ### ", "#   #", "    #", "   # ", "  #  ", "     ", "  #  ", "     "],
}
_GLYPH_INDEX = MappingProxyType({ch: i for i, ch in enumerate(_GLYPH_ROWS)})
_GLYPHS = np.array([[[c == "#" for c in row] for row in rows] for rows in _GLYPH_ROWS.values()], dtype=bool)
_GLYPHS.setflags(write=False)
_GLYPH_H, _GLYPH_W = _GLYPHS.shape[1:]
_ADVANCE = _GLYPH_W + 1  # one blank column between characters
_LINE_ADVANCE = _GLYPH_H + 2


def text_size(text: str, scale: int = 1) -> tuple[int, int]:
    """(width, height) in pixels of ``text`` drawn by :func:`draw_text` at ``scale``."""
    n = len(text)
    return (max(n * _ADVANCE - 1, 0) * scale, _GLYPH_H * scale)


def _text_mask(text: str, scale: int) -> np.ndarray:
    unknown = _GLYPH_INDEX["?"]
    idx = [_GLYPH_INDEX.get(ch, unknown) for ch in text.lower()]
    glyphs = np.zeros((len(idx), _GLYPH_H, _ADVANCE), dtype=bool)
    glyphs[:, :, :_GLYPH_W] = _GLYPHS[idx]
    mask = glyphs.transpose(1, 0, 2).reshape(_GLYPH_H, len(idx) * _ADVANCE)[:, :-1]
    if scale > 1:
        mask = np.repeat(np.repeat(mask, scale, axis=0), scale, axis=1)
    return mask


def draw_text(canvas: np.ndarray, text: str, x: int, y: int, color, scale: int = 1) -> None:
    """Draw ``text`` into ``canvas`` (H, W, 3) in place, top-left corner at pixel (x, y).

    ``scale`` is an integer pixel magnification of the 5x7 font; text is clipped at the frame edge.
    """
    if not text:
        return
    scale = max(int(scale), 1)
    mask = _text_mask(text, scale)
    h, w = canvas.shape[:2]
    x, y = int(x), int(y)
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + mask.shape[1], w), min(y + mask.shape[0], h)
    if x0 >= x1 or y0 >= y1:
        return
    sub = mask[y0 - y : y1 - y, x0 - x : x1 - x]
    canvas[y0:y1, x0:x1][sub] = color


def _darken(canvas: np.ndarray, x0: int, y0: int, x1: int, y1: int, factor: float = 0.35) -> None:
    """Dim a rectangle (a backing for text, so it stays readable over the scene)."""
    h, w = canvas.shape[:2]
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    if x0 < x1 and y0 < y1:
        region = canvas[y0:y1, x0:x1]
        region[...] = (region * factor).astype(np.uint8)


# ---- rasterization ------------------------------------------------------------------------------
def _clip_segments(p0, p1, xmin, xmax, ymin, ymax):
    """Liang-Barsky clipping of segments p0 -> p1 (K, 2): parameters t0 <= t1 of the visible part."""
    d = p1 - p0
    t0 = np.zeros(len(p0))
    t1 = np.ones(len(p0))
    visible = np.ones(len(p0), dtype=bool)
    for p, q in (
        (-d[:, 0], p0[:, 0] - xmin),
        (d[:, 0], xmax - p0[:, 0]),
        (-d[:, 1], p0[:, 1] - ymin),
        (d[:, 1], ymax - p0[:, 1]),
    ):
        parallel = p == 0
        visible &= ~(parallel & (q < 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            r = q / p
        t0 = np.where(~parallel & (p < 0), np.maximum(t0, r), t0)
        t1 = np.where(~parallel & (p > 0), np.minimum(t1, r), t1)
    visible &= t0 <= t1
    return t0, t1, visible


def _draw_segments(canvas, p0, p1, color, thickness=1, dash=None):
    """Draw segments p0[k] -> p1[k] (pixel coordinates x, y; arrays (K, 2)) in place.

    Each visible segment is sampled every half pixel and a ``thickness`` x ``thickness`` square is
    stamped at every sample.  ``dash=(on, off)`` in pixels draws a dashed line.
    """
    p0 = np.asarray(p0, dtype=float).reshape(-1, 2)
    p1 = np.asarray(p1, dtype=float).reshape(-1, 2)
    if len(p0) == 0:
        return
    h, w = canvas.shape[:2]
    thickness = max(int(thickness), 1)
    lo, hi = -((thickness - 1) // 2), thickness // 2
    t0, t1, visible = _clip_segments(p0, p1, -hi - 1.0, w - lo + 0.0, -hi - 1.0, h - lo + 0.0)
    if not visible.any():
        return
    p0, p1, t0, t1 = p0[visible], p1[visible], t0[visible], t1[visible]
    d = p1 - p0
    full_len = np.hypot(d[:, 0], d[:, 1])
    q0 = p0 + t0[:, None] * d
    q1 = p0 + t1[:, None] * d
    n = np.ceil((t1 - t0) * full_len / 0.5).astype(np.intp) + 1
    seg = np.repeat(np.arange(len(n)), n)
    k = np.arange(seg.size) - np.repeat(np.cumsum(n) - n, n)
    frac = k / np.maximum(n - 1, 1)[seg]
    pts = q0[seg] + frac[:, None] * (q1 - q0)[seg]
    if dash is not None:
        on, off = dash
        s = (t0[seg] + frac * (t1 - t0)[seg]) * full_len[seg]  # arc length from the segment's start
        pts = pts[np.mod(s, on + off) < on]
    ix = np.rint(pts[:, 0]).astype(np.intp)
    iy = np.rint(pts[:, 1]).astype(np.intp)
    ox, oy = np.meshgrid(np.arange(lo, hi + 1), np.arange(lo, hi + 1))
    xs = (ix[:, None] + ox.ravel()[None, :]).ravel()
    ys = (iy[:, None] + oy.ravel()[None, :]).ravel()
    inside = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
    canvas[ys[inside], xs[inside]] = color


def _draw_disc(canvas, cx, cy, radius, color):
    """Fill the disc of ``radius`` pixels centred on (cx, cy), in place (distance mask)."""
    h, w = canvas.shape[:2]
    x0, x1 = max(int(math.floor(cx - radius)), 0), min(int(math.ceil(cx + radius)) + 1, w)
    y0, y1 = max(int(math.floor(cy - radius)), 0), min(int(math.ceil(cy + radius)) + 1, h)
    if x0 >= x1 or y0 >= y1:
        return
    yy, xx = np.ogrid[y0:y1, x0:x1]
    mask = (xx - cx) ** 2 + (yy - cy) ** 2 <= radius**2
    canvas[y0:y1, x0:x1][mask] = color


# ---- geometry -----------------------------------------------------------------------------------
def _view_basis(view: str) -> tuple[np.ndarray, np.ndarray]:
    """Screen (right, up) unit vectors in inertial axes; right x up points toward the viewer."""
    if view == "x":  # looking along -x
        return np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    if view == "y":  # looking along -y
        return np.array([-1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    if view == "z":  # looking along -z
        return np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    if view == "iso":  # looking along -(1, 1, 1), inertial z up on the screen
        toward_viewer = np.ones(3) / math.sqrt(3.0)
        right = np.cross([0.0, 0.0, 1.0], toward_viewer)
        right /= np.linalg.norm(right)
        return right, np.cross(toward_viewer, right)
    raise ValueError(f"view must be one of {VIEWS}, got {view!r}")


def _finite_array(value, name: str, shape: tuple) -> np.ndarray:
    """``value`` as a float array of ``shape`` (None = any length); ValueError naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {value!r}") from exc
    if arr.ndim != len(shape) or any(s is not None and a != s for a, s in zip(arr.shape, shape)):
        want = "(" + ", ".join("M" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def _finite_scalar(value, name: str, allow_none: bool = False):
    if value is None and allow_none:
        return None
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x!r}")
    return x


def _box_corners(center, axes, half):
    """The 8 corners (8, 3) of the box and its 12 edges (index pairs); corner bit 0 = body +x."""
    signs = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=float) * 2 - 1
    corners = center + (signs * half) @ axes.T
    edges = [(i, i | (1 << b)) for i in range(8) for b in range(3) if not i & (1 << b)]
    return corners, np.array(edges), signs


# ---- the frame ----------------------------------------------------------------------------------
def render_frame(
    mast_points,
    reflector_center,
    los,
    target_los,
    shuttle_axes,
    shuttle_size,
    exaggeration,
    time_s=None,
    pointing_error_deg=None,
    view="x",
    width=480,
    height=480,
    scale=None,
) -> np.ndarray:
    """Render one SCOLE frame as a ``(height, width, 3)`` ``uint8`` RGB image (numpy only).

    Args:
        mast_points: (M, 3) inertial positions (m) along the deformed mast, root first (the shuttle
            box is centred on it); reflector_center: (3,) the reflector c.m. (m); both exaggerated.
        los, target_los: (3,) inertial, drawn from the root, ``|reflector - root|`` long (solid,
            dashed); a zero one is skipped.
        shuttle_axes: (3, 3) body-to-inertial; shuttle_size: (3,) the box's half-extents (m).
        exaggeration, time_s, pointing_error_deg: printed (the last two if not None).
        view: ``"x"``, ``"y"``, ``"z"`` (along that axis, viewer on the + side; screen right/up:
            +y/+z, -x/+z, +x/+y) or ``"iso"`` (along -(1, 1, 1), +z up).
        width, height: pixels (>= 8); scale: metres per pixel, None to fit this frame's scene (fix
            it for a steady animation); the view is centred between the mast root and the reflector.
    Raises ValueError naming the argument: NaN/inf, bad shape, unknown view, scale <= 0, tiny frame.
    """
    mast, reflector, los, target_los, axes, half, exaggeration, time_s, pointing_error_deg, width, height, scale = (
        _check_frame_inputs(mast_points, reflector_center, los, target_los, shuttle_axes, shuttle_size,
                            exaggeration, time_s, pointing_error_deg, width, height, scale))
    right, up = _view_basis(view)

    root = mast[0]
    los_lines = _los_lines(root, reflector, los, target_los)
    corners, edges, signs = _box_corners(root, axes, np.abs(half))

    to_px, disc_r = _projection(mast, reflector, corners, los_lines, right, up, width, height, scale)
    short = min(width, height)
    base = max(1, round(short / 160))  # 3 px at 480
    thin = max(1, base - 1)
    text_scale = max(1, round(short / 240))
    canvas = np.empty((height, width, 3), dtype=np.uint8)
    canvas[...] = PALETTE["background"]
    _draw_structure(canvas, to_px, mast, reflector, corners, edges, signs, los_lines, base, thin, disc_r)

    # Texts: top-left status, top-right legend, bottom-left view triad.
    pad = 4 * text_scale
    _draw_status(canvas, exaggeration, time_s, pointing_error_deg, text_scale, pad)
    _draw_legend(canvas, text_scale, pad)
    _draw_view_triad(canvas, view, right, up, text_scale, pad)
    return canvas


def _projection(mast, reflector, corners, los_lines, right, up, width, height, scale):
    """The projection of a frame, metres on the screen plane (``right``, ``up``) and then pixels,
    centred between the mast root and the reflector (``scale``: metres per pixel, None to fit
    the scene): ``(to_px, disc_r)``, the map of (N, 3) points to (N, 2) pixels and the radius
    (px) of the reflector's disc."""
    root = mast[0]
    center3 = 0.5 * (root + reflector)
    cu, cv = float(center3 @ right), float(center3 @ up)
    short = min(width, height)
    disc_r = max(0.03 * short, 2.0)
    if scale is None:
        scene = np.vstack([mast, reflector[None], corners] + [end[None] for end, _, _ in los_lines])
        scale = _fit_scale(scene, right, up, cu, cv, width, height, disc_r)

    def to_px(points):
        points = np.atleast_2d(points)
        x = 0.5 * width + (points @ right - cu) / scale
        y = 0.5 * height - (points @ up - cv) / scale
        return np.stack([x, y], axis=-1)

    return to_px, disc_r


def _check_frame_inputs(mast_points, reflector_center, los, target_los, shuttle_axes, shuttle_size,
                        exaggeration, time_s, pointing_error_deg, width, height, scale):
    """:func:`render_frame`'s arguments as float64 arrays and Python numbers, or ValueError."""
    mast = _finite_array(mast_points, "mast_points", (None, 3))
    if len(mast) == 0:
        raise ValueError("mast_points must hold at least one point (the mast root)")
    reflector = _finite_array(reflector_center, "reflector_center", (3,))
    los = _finite_array(los, "los", (3,))
    target_los = _finite_array(target_los, "target_los", (3,))
    axes = _finite_array(shuttle_axes, "shuttle_axes", (3, 3))
    half = _finite_array(shuttle_size, "shuttle_size", (3,))
    exaggeration = _finite_scalar(exaggeration, "exaggeration")
    time_s = _finite_scalar(time_s, "time_s", allow_none=True)
    pointing_error_deg = _finite_scalar(pointing_error_deg, "pointing_error_deg", allow_none=True)
    if isinstance(width, bool) or isinstance(height, bool) or int(width) != width or int(height) != height:
        raise ValueError(f"width and height must be integers, got {width!r}, {height!r}")
    width, height = int(width), int(height)
    if width < 8 or height < 8:
        raise ValueError(f"width and height must be at least 8 pixels, got {width} x {height}")
    if scale is not None:
        scale = _finite_scalar(scale, "scale")
        if scale <= 0:
            raise ValueError(f"scale must be > 0 metres per pixel, got {scale!r}")
    return mast, reflector, los, target_los, axes, half, exaggeration, time_s, pointing_error_deg, width, height, scale


def _los_lines(root, reflector, los, target_los):
    """``[(end point, colour name, dash)]`` of the LOS (solid) and the target LOS (dashed), drawn
    from the mast root as long as the chord to the reflector; a zero vector is left out."""
    chord = float(np.linalg.norm(reflector - root))
    lines = []
    for vec, name, dash in ((los, "los", None), (target_los, "target", (8.0, 5.0))):
        norm = float(np.linalg.norm(vec))
        if norm > 1e-12 and chord > 0:
            lines.append((root + vec / norm * chord, name, dash))
    return lines


def _fit_scale(scene, right, up, cu, cv, width, height, disc_r):
    """Metres per pixel that fit the ``scene`` points about the centre ``(cu, cv)`` with a margin."""
    du = np.max(np.abs(scene @ right - cu))
    dv = np.max(np.abs(scene @ up - cv))
    usable_w = max(0.45 * width - disc_r, 1.0)
    usable_h = max(0.45 * height - disc_r, 1.0)
    scale = max(du / usable_w, dv / usable_h)
    if not scale > 0:
        scale = 1.0
    return scale


def _draw_structure(canvas, to_px, mast, reflector, corners, edges, signs, los_lines, base, thin, disc_r):
    """The shuttle box, the mast, the reflector and the lines of sight, projected by ``to_px``."""
    # Shuttle: the projected box edges; the +x face in the nose colour.
    cpx = to_px(corners)
    nose = (signs[edges[:, 0], 0] > 0) & (signs[edges[:, 1], 0] > 0)
    _draw_segments(canvas, cpx[edges[~nose, 0]], cpx[edges[~nose, 1]], PALETTE["shuttle"], thin)
    _draw_segments(canvas, cpx[edges[nose, 0]], cpx[edges[nose, 1]], PALETTE["shuttle_nose"], thin)

    # Mast, link to the reflector, reflector disc.
    mpx = to_px(mast)
    rpx = to_px(reflector)[0]
    _draw_segments(canvas, mpx[:-1], mpx[1:], PALETTE["mast"], base)
    _draw_segments(canvas, mpx[-1], rpx, PALETTE["link"], thin)
    _draw_disc(canvas, rpx[0], rpx[1], disc_r, PALETTE["reflector_rim"])
    _draw_disc(canvas, rpx[0], rpx[1], max(disc_r - max(1.0, 0.2 * disc_r), 1.0), PALETTE["reflector"])

    # Lines of sight on top (the LOS solid, the target dashed over it).
    rootpx = mpx[0]
    for end, name, dash in los_lines:
        _draw_segments(canvas, rootpx, to_px(end)[0], PALETTE[name], thin, dash=dash)


def _draw_status(canvas, exaggeration, time_s, pointing_error_deg, text_scale, pad):
    """The top-left status lines: the exaggeration, and the time and pointing error if given."""
    line_h = _LINE_ADVANCE * text_scale
    lines = [f"deformation x{exaggeration:g}"]
    if time_s is not None:
        lines.append(f"t = {time_s:.1f} s")
    if pointing_error_deg is not None:
        lines.append(f"error {pointing_error_deg:.4g} deg")
    tw = max(text_size(s, text_scale)[0] for s in lines)
    _darken(canvas, 0, 0, tw + 2 * pad, pad + len(lines) * line_h + pad // 2)
    for i, s in enumerate(lines):
        draw_text(canvas, s, pad, pad + i * line_h, PALETTE["text"], text_scale)


def _draw_legend(canvas, text_scale, pad):
    """The top-right legend of the two line-of-sight colours."""
    width = canvas.shape[1]
    line_h = _LINE_ADVANCE * text_scale
    legend = ("los", "target")
    tw = max(text_size(name, text_scale)[0] for name in legend)
    _darken(canvas, width - tw - 2 * pad, 0, width, pad + len(legend) * line_h + pad // 2)
    for i, name in enumerate(legend):
        tw = text_size(name, text_scale)[0]
        draw_text(canvas, name, width - pad - tw, pad + i * line_h, PALETTE[name], text_scale)


def _draw_view_triad(canvas, view, right, up, text_scale, pad):
    """Inertial x, y, z directions as short labelled lines in the bottom-left corner."""
    h, w = canvas.shape[:2]
    label = f"view {view}"
    draw_text(canvas, label, pad, h - pad - _GLYPH_H * text_scale, PALETTE["axes"], text_scale)
    length = 12.0 * text_scale
    origin = np.array([pad + length + 3 * text_scale, h - 2 * pad - _GLYPH_H * text_scale - length - 6 * text_scale])
    for i, name in enumerate("xyz"):
        e = np.eye(3)[i]
        vec = np.array([e @ right, -(e @ up)])
        if np.hypot(*vec) < 0.2:  # (nearly) along the line of sight of the view
            continue
        tip = origin + length * vec
        _draw_segments(canvas, origin, tip, PALETTE["axes"], 1)
        lx, ly = origin + (length + 4 * text_scale) * vec
        draw_text(canvas, name, lx - 2.5 * text_scale, ly - 3.5 * text_scale, PALETTE["axes"], text_scale)


# ---- human display ------------------------------------------------------------------------------
@dataclass
class FrameWindow:
    """The matplotlib figure, axes and image that :func:`show_frame` draws into (keep and pass back)."""

    figure: Any
    axes: Any
    image: Any


def show_frame(frame, window=None):
    """Show ``frame`` (H, W, 3) in a matplotlib window for ``render_mode="human"``.

    Pass the returned :class:`FrameWindow` back on the next call to update the same window (a new
    one opens if ``window`` is None or its figure was closed).  matplotlib is imported here only.

    Raises RuntimeError if matplotlib is not installed, ValueError if ``frame`` is not an image.
    """
    try:
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise RuntimeError(
            "render_mode='human' needs matplotlib: pip install matplotlib "
            "(or the package's plot extra: pip install 'scole-gym[plot]')"
        ) from exc
    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[2] not in (3, 4):
        raise ValueError(f"frame must have shape (H, W, 3), got {frame.shape}")
    plt.ion()
    if window is None or not plt.fignum_exists(window.figure.number):
        fig, ax = plt.subplots()
        if fig.canvas.manager is not None:
            fig.canvas.manager.set_window_title("SCOLE")
        ax.set_axis_off()
        fig.subplots_adjust(left=0, right=1, bottom=0, top=1)
        window = FrameWindow(fig, ax, ax.imshow(frame, interpolation="nearest"))
    elif window.image.get_array().shape != frame.shape:
        window.image.remove()
        window.image = window.axes.imshow(frame, interpolation="nearest")
    else:
        window.image.set_data(frame)
    window.figure.canvas.draw_idle()
    with warnings.catch_warnings():
        # Headless (Agg) backends warn that they cannot show a window; nothing is wrong then.
        warnings.filterwarnings("ignore", message=".*non-interactive.*", category=UserWarning)
        plt.pause(0.001)
    return window
