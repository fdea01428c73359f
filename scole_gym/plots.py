"""The figures of a comparison, drawn one way for ``evaluate.py`` and a training run's final table
(``agents.report``): each controller's first episode (``EvaluationResult.episodes[0]["trace"]``),
the pointing error or vibration energy against time on a log scale, and the total commands as
fractions of their limits.  Without matplotlib (the ``plot`` extra) nothing is drawn and each
function returns None.

    from scole_gym.plots import plot_trace

    plot_trace([("lqr", result)], "pointing_error.png", "pointing_error_deg", "pointing error (deg)",
               title="OrbitSlew-v0: pointing error (first episode)", tolerance_deg=0.02)
"""

from __future__ import annotations

import numpy as np

__all__ = ["ACTUATOR_NAMES", "plot_commands", "plot_trace", "pyplot"]

#: the actuators of a command, in its order
ACTUATOR_NAMES = ("Mx", "My", "Mz", "Fx", "Fy")


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend, or None without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt


def plot_trace(rows, path, key, ylabel, floor=1e-7, title="", tolerance_deg=None, emphasize_first=False, dpi=100):
    """One trace of the first episode of each ``(label, result)`` of ``rows`` (a result of None is
    left out) against time, on a log scale (values below ``floor`` drawn at it), to ``path``;
    ``tolerance_deg``: a dashed line there; ``emphasize_first``: the first row drawn thicker.
    Returns ``path`` (None without matplotlib)."""
    plt = pyplot()
    if plt is None:
        return None
    fig, ax = plt.subplots(figsize=(9, 5))
    for i, (label, res) in enumerate(rows):
        if res is None:
            continue
        tr = res.episodes[0]["trace"]
        ax.semilogy(tr["time_s"], np.maximum(tr[key], floor), label=label, lw=2.0 if emphasize_first and i == 0 else 1.0)
    if tolerance_deg is not None:
        ax.axhline(tolerance_deg, color="k", ls="--", lw=1, label=f"{tolerance_deg} deg")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_commands(rows, path, u_max, title="", dpi=100):
    """The total commands of the first episode of each ``(label, result)`` of ``rows`` as
    fractions of the limits ``u_max`` (5,), one panel per actuator, to ``path``.  Returns
    ``path`` (None without matplotlib)."""
    plt = pyplot()
    if plt is None:
        return None
    fig, axes = plt.subplots(len(ACTUATOR_NAMES), 1, figsize=(9, 10), sharex=True)
    for label, res in rows:
        if res is None:
            continue
        tr = res.episodes[0]["trace"]
        t, cmd = tr["time_s"], tr["command"]
        if len(cmd) == 0:
            continue
        frac = cmd / u_max[None, :]
        for i, ax in enumerate(axes):
            ax.step(t, np.r_[frac[:, i], frac[-1, i]], where="post", lw=1, label=label)
    for i, ax in enumerate(axes):
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.axhline(-1.0, color="k", lw=0.8, ls="--")
        ax.set_ylim(-1.15, 1.15)
        unit = "N m" if i < 3 else "N"
        ax.set_ylabel(f"{ACTUATOR_NAMES[i]} / limit", fontsize=8)
        ax.set_title(f"{ACTUATOR_NAMES[i]} (limit {u_max[i]:.4g} {unit})", fontsize=8, loc="left")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=7, ncol=min(len(rows), 4))
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
