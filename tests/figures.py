"""Checks of the figures the scripts write: what each saved figure plots (its lines' data, read
when it is saved) and what its PNG shows (its size, not blank, the plotted lines' colours)."""

import os

import numpy as np

#: matplotlib's first default line colours (C0, C1: the first two lines of a panel), RGB in [0, 1]
LINE_COLOURS = {"C0": (0x1F / 255, 0x77 / 255, 0xB4 / 255), "C1": (0xFF / 255, 0x7F / 255, 0x0E / 255)}


def record_saved_figures(monkeypatch):
    """Make every ``Figure.savefig`` record what the figure plots before it writes the file:
    returns a dict filled as figures are saved, ``{file name: [per axes: {line label: (x, y)}]}``."""
    import matplotlib.figure

    saved = {}
    real = matplotlib.figure.Figure.savefig

    def savefig(fig, fname, *args, **kwargs):
        saved[os.path.basename(str(fname))] = [
            {line.get_label(): (np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)) for line in ax.get_lines()}
            for ax in fig.axes]
        return real(fig, fname, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    return saved


def check_png(path, shape, colours=("C0", "C1"), min_pixels=200):
    """The PNG at ``path`` is ``shape`` (rows, columns) pixels, not blank (mostly white, but with
    text, axes and lines), and shows at least ``min_pixels`` pixels of each line colour."""
    import matplotlib.image

    img = matplotlib.image.imread(path)
    assert img.shape[:2] == tuple(shape), (path, img.shape)
    rgb = img[..., :3]
    white = np.all(rgb > 0.98, axis=-1).mean()
    assert 0.5 < white < 0.99, (path, white)  # a white page with something drawn on it
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 50, path  # text and lines, antialiased
    for name in colours:
        near = np.all(np.abs(rgb - np.array(LINE_COLOURS[name])) < 0.05, axis=-1).sum()
        assert near >= min_pixels, (path, name, near)
