"""Tests of the OpenGL-free renderer (scole_gym.envs.rendering)."""

import sys

import numpy as np
import pytest

from scole_gym.envs.rendering import PALETTE, draw_text, render_frame, show_frame, text_size

# Typical SCOLE geometry (m): mast along -z from the root at the origin, reflector off the tip.
MAST_LENGTH = 39.6
MAST = np.stack([np.zeros(50), np.zeros(50), np.linspace(0.0, -MAST_LENGTH, 50)], axis=1)
REFLECTOR = np.array([5.7, -9.9, -39.6])
LOS = REFLECTOR / np.linalg.norm(REFLECTOR)
TARGET = np.array([0.0, 0.0, -1.0])
SHUTTLE_SIZE = np.array([18.5, 11.9, 2.5])


def frame(**overrides):
    kwargs = dict(
        mast_points=MAST,
        reflector_center=REFLECTOR,
        los=LOS,
        target_los=TARGET,
        shuttle_axes=np.eye(3),
        shuttle_size=SHUTTLE_SIZE,
        exaggeration=100.0,
        time_s=12.3,
        pointing_error_deg=0.0123,
    )
    kwargs.update(overrides)
    return render_frame(**kwargs)


def pixels_of(img, name):
    """(rows, cols) of the pixels drawn exactly in PALETTE[name]."""
    return np.nonzero(np.all(img == np.array(PALETTE[name], dtype=np.uint8), axis=-1))


def scene_pixels_of(img, name, top=80):
    """Like pixels_of, leaving out the top rows (status text and the colour legend)."""
    rows, cols = pixels_of(img, name)
    keep = rows >= top
    return rows[keep], cols[keep]


@pytest.mark.parametrize("width,height", [(480, 480), (640, 360), (200, 300), (64, 48)])
@pytest.mark.parametrize("view", ["x", "y", "z", "iso"])
def test_shape_and_dtype(width, height, view):
    img = frame(width=width, height=height, view=view)
    assert img.shape == (height, width, 3)
    assert img.dtype == np.uint8


def test_frame_is_not_blank():
    img = frame(view="iso")  # in view x the near (+x, nose) face hides the others
    packed = img.astype(np.uint32)
    colours = np.unique((packed[..., 0] << 16) | (packed[..., 1] << 8) | packed[..., 2])
    assert len(colours) >= 6
    for name in ("background", "shuttle", "shuttle_nose", "mast", "reflector", "los", "target", "text"):
        assert len(pixels_of(img, name)[0]) > 0, name


def test_mast_is_a_vertical_band_in_view_x():
    img = frame(view="x")
    rows, cols = pixels_of(img, "mast")
    assert cols.max() - cols.min() <= 4  # a 3 px thick vertical line
    assert rows.max() - rows.min() > 0.5 * img.shape[0]


def test_projection_with_fixed_scale():
    # 0.1 m per pixel, view centred on the midpoint of root and reflector: (y, z) = (-4.95, -19.8).
    img = frame(view="x", scale=0.1)
    rows, cols = pixels_of(img, "mast")
    assert abs(np.median(cols) - (240 + 4.95 / 0.1)) <= 1.5
    assert abs(rows.min() - (240 - 19.8 / 0.1)) <= 3
    assert abs(rows.max() - (240 + 19.8 / 0.1)) <= 3
    rows, cols = pixels_of(img, "reflector")
    assert abs(cols.mean() - (240 - 4.95 / 0.1)) <= 1.5
    assert abs(rows.mean() - (240 + 19.8 / 0.1)) <= 1.5
    # filled disc of radius ~3 % of the frame (the inner part; a rim in another colour surrounds it)
    radius = np.sqrt(len(rows) / np.pi)
    assert 0.015 * 480 < radius < 0.035 * 480


def test_views_differ():
    frames = [frame(view=v) for v in ("x", "y", "z", "iso")]
    for i in range(len(frames)):
        for j in range(i + 1, len(frames)):
            assert not np.array_equal(frames[i], frames[j])


def test_text_changes_only_the_text_region():
    a = frame(exaggeration=10)
    b = frame(exaggeration=1000)
    diff = np.any(a != b, axis=-1)
    assert diff.any()
    rows, cols = np.nonzero(diff)
    assert rows.max() < 80 and cols.max() < 260  # top-left corner (text and its dimmed backing)
    c = frame(time_s=None, pointing_error_deg=None)
    assert np.any(a != c)


def _centroid(img, name):
    rows, cols = pixels_of(img, name)
    return np.array([rows.mean(), cols.mean()])


@pytest.mark.parametrize("shift,expected", [
    ((0.0, 2.0, 0.0), (0.0, 10.0)),  # +2 m along y: the disc 10 px right (columns go with y in view x)
    ((0.0, 0.0, -2.0), (10.0, 0.0)),  # -2 m along z: 10 px down
])
def test_a_moved_reflector_moves_its_disc_and_the_view_by_the_projection(shift, expected):
    # view x at 0.1 m per pixel, centred on the midpoint of the mast root (fixed at the origin)
    # and the reflector: moving the reflector by d moves the centre by d / 2, so on the screen the
    # reflector moves by +d / 2 / 0.1 px and the mast root (and the whole mast) by -d / 2 / 0.1 px
    before = frame(view="x", scale=0.1)
    after = frame(view="x", scale=0.1, reflector_center=REFLECTOR + np.array(shift))
    np.testing.assert_allclose(_centroid(after, "reflector") - _centroid(before, "reflector"), expected, atol=1.0)
    rows0, cols0 = pixels_of(before, "mast")
    rows1, cols1 = pixels_of(after, "mast")
    np.testing.assert_allclose([rows1.min() - rows0.min(), rows1.max() - rows0.max(), np.median(cols1) - np.median(cols0)],
                               [-expected[0], -expected[0], -expected[1]], atol=1.0)
    # a frame depends on its arguments only: the other frame drawn in between changed nothing
    assert np.array_equal(frame(view="x", scale=0.1), before)


@pytest.mark.parametrize("view,axis,tip,right", [
    # right: the sign of the bend's axis along the screen's right
    ("x", 1, 3.0, +1),  # the tip 3 m along +y: screen right in view x
    ("x", 1, -3.0, +1),  # along -y: screen left
    ("y", 0, 3.0, -1),  # along +x in view y: screen left (screen right is -x)
])
def test_a_bent_mast_is_drawn_where_its_deflection_puts_it(view, axis, tip, right):
    """The mast bent sideways, ``tip * (z / L)^2`` (root fixed, the reflector and so the view
    centre unmoved): at 0.1 m per pixel each row of the drawn mast moves sideways, in the
    deflection's direction, by the deflection at that row's height over 0.1 m (30 px at the tip)."""
    bent = MAST.copy()
    bent[:, axis] += tip * (MAST[:, 2] / -MAST_LENGTH) ** 2
    no_los = dict(los=np.zeros(3), target_los=np.zeros(3))  # nothing drawn over the mast
    straight = frame(view=view, scale=0.1, **no_los)
    drawn = frame(view=view, scale=0.1, mast_points=bent, **no_los)
    rows0, cols0 = pixels_of(straight, "mast")
    rows1, cols1 = pixels_of(drawn, "mast")
    assert abs(rows0.min() - (240 - 19.8 / 0.1)) <= 3 and abs(rows0.max() - (240 + 19.8 / 0.1)) <= 3
    inner = np.arange(rows0.min() + 4, rows0.max() - 3)  # the rows between the line's end caps
    shift = np.array([cols1[rows1 == r].mean() - cols0[rows0 == r].mean() for r in inner])
    z = -19.8 - (inner + 0.5 - 240) * 0.1  # each row's height (m): the view is centred at z = -19.8
    # (atol: pixels are whole, so a drawn line's mean column is the point's up to a pixel each way)
    np.testing.assert_allclose(shift, right * tip * (z / -MAST_LENGTH) ** 2 / 0.1, atol=1.5)
    assert np.sign(shift[-1]) == right * np.sign(tip) and abs(shift[-1]) > 25  # the tip moved its way
    assert abs(shift[0]) <= 1  # the root did not
    # the same bend along the view's own axis (depth) moves nothing on the screen
    depth = MAST.copy()
    depth[:, "xyz".index(view)] += tip * (MAST[:, 2] / -MAST_LENGTH) ** 2
    assert np.array_equal(frame(view=view, scale=0.1, mast_points=depth, **no_los), straight)


@pytest.mark.parametrize(
    "name",
    ["mast_points", "reflector_center", "los", "target_los", "shuttle_axes", "shuttle_size",
     "exaggeration", "time_s", "pointing_error_deg"],
)
def test_nan_raises_value_error_naming_the_argument(name):
    defaults = dict(
        mast_points=MAST, reflector_center=REFLECTOR, los=LOS, target_los=TARGET,
        shuttle_axes=np.eye(3), shuttle_size=SHUTTLE_SIZE, exaggeration=100.0,
        time_s=1.0, pointing_error_deg=0.1,
    )
    value = np.array(defaults[name], dtype=float)
    value.flat[value.size // 2] = np.nan
    with pytest.raises(ValueError, match=f"^{name} "):
        frame(**{name: value if value.ndim else float(value)})


@pytest.mark.parametrize(
    "overrides",
    [
        dict(mast_points=np.zeros((5, 2))),
        dict(reflector_center=np.zeros(2)),
        dict(shuttle_axes=np.eye(2)),
        dict(view="side"),
        dict(scale=0.0),
        dict(width=4),
    ],
)
def test_bad_input_raises_value_error(overrides):
    with pytest.raises(ValueError):
        frame(**overrides)


def test_zero_length_los_is_skipped():
    img = frame(los=np.zeros(3), target_los=np.zeros(3))
    for name in ("los", "target"):
        rows, cols = pixels_of(img, name)
        assert len(rows) > 0  # the legend text is still there...
        assert rows.max() < 80 and cols.min() > 480 - 120  # ...but nothing else


def test_los_direction_moves_the_los_pixels():
    a = frame(view="x", los=LOS)
    b = frame(view="x", los=np.array([0.0, 0.0, -1.0]))
    rows_a, cols_a = scene_pixels_of(a, "los")
    rows_b, cols_b = scene_pixels_of(b, "los")
    assert len(cols_a) > 50 and len(cols_b) > 50
    assert set(zip(rows_a, cols_a)) != set(zip(rows_b, cols_b))
    # toward the reflector (at -y: screen left in view x) vs straight down the mast
    assert cols_a.mean() < cols_b.mean() - 20
    assert cols_b.max() - cols_b.min() <= 3


def test_target_los_is_dashed():
    img = frame(view="x", target_los=LOS, los=np.array([0.0, 0.0, -1.0]))
    rows, cols = scene_pixels_of(img, "target")
    # along a dashed line, gaps leave rows with no target pixel
    present = np.zeros(img.shape[0], dtype=bool)
    present[rows] = True
    span = present[rows.min() : rows.max() + 1]
    assert 0.2 < span.mean() < 0.9


def test_geometry_far_outside_the_frame_is_clipped():
    """Lines kilometres off-screen are clipped to the frame before they are sampled (Liang-Barsky):
    the visible part of a segment ends on the frame's edges, one wholly outside has none."""
    from scole_gym.envs.rendering import _clip_segments

    p0 = np.array([[-1e9, 240.0], [-1e9, -1e9], [100.0, -5e8], [-1e9, -50.0]])
    p1 = np.array([[1e9, 240.0], [1e9, 1e9], [100.0, 5e8], [1e9, -50.0]])
    t0, t1, visible = _clip_segments(p0, p1, 0.0, 480.0, 0.0, 480.0)
    assert visible.tolist() == [True, True, True, False]  # the last runs above the frame
    d = p1 - p0
    q0, q1 = p0 + t0[:, None] * d, p0 + t1[:, None] * d
    want0 = np.array([[0.0, 240.0], [0.0, 0.0], [100.0, 0.0]])
    want1 = np.array([[480.0, 240.0], [480.0, 480.0], [100.0, 480.0]])
    np.testing.assert_allclose(q0[:3], want0, atol=1e-6)
    np.testing.assert_allclose(q1[:3], want1, atol=1e-6)
    img = frame(scale=1e-6)  # everything but the root region lies kilometres off-screen
    assert img.shape == (480, 480, 3)


def test_draw_text():
    canvas = np.zeros((20, 60, 3), dtype=np.uint8)
    draw_text(canvas, "x100", 1, 1, (255, 255, 255))
    w, h = text_size("x100")
    assert (w, h) == (4 * 6 - 1, 8)
    rows, cols = np.nonzero(canvas[..., 0])
    assert rows.min() >= 1 and rows.max() < 1 + h and cols.min() >= 1 and cols.max() < 1 + w
    upper = np.zeros_like(canvas)
    draw_text(upper, "X100", 1, 1, (255, 255, 255))
    assert np.array_equal(canvas, upper)  # upper case is drawn as lower case
    big = np.zeros((40, 120, 3), dtype=np.uint8)
    draw_text(big, "x100", 0, 0, (255, 255, 255), scale=2)
    assert np.count_nonzero(big[..., 0]) == 4 * np.count_nonzero(canvas[..., 0])
    clipped = np.zeros((5, 10, 3), dtype=np.uint8)
    draw_text(clipped, "deformation", -3, -2, (1, 2, 3))  # partly off the canvas: no error


def test_show_frame_with_agg():
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = frame(width=120, height=90)
    window = show_frame(first)
    try:
        assert window is not None
        again = show_frame(frame(width=120, height=90, exaggeration=5), window)
        assert again is window
        resized = show_frame(frame(width=64, height=48), window)
        assert resized is window
        assert resized.image.get_array().shape == (48, 64, 3)
    finally:
        plt.close(window.figure)


def test_show_frame_without_matplotlib(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)
    with pytest.raises(RuntimeError, match="pip install matplotlib"):
        show_frame(frame(width=32, height=32))
