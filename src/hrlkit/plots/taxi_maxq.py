"""Figures of the ``taxi-maxq`` experiment (Dietterich 2000, Figures 7-8): the experiment
computes the learning curves from ``metrics.parquet`` and passes them here."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hrlkit.plots.taxi import curve_with_band, style_curve_axes, thousands
from hrlkit.runner.safeio import save_png_and_svg


def learning_curves(
    run_dir: Path,
    name: str,
    systems: list[tuple[str, str, np.ndarray, np.ndarray, float | None]],
    *,
    xmax: float,
    title: str,
) -> list[Path]:
    """Mean reward per trial against primitive steps, one curve ± 95% CI per system given as
    (label, colour, grid, curves with one row per run, steps to converge or None: a dotted
    line), ``figures/NAME.png`` and ``.svg``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9.0, 4.2), dpi=150)
    means = []
    for label, color, grid, curves, at in systems:
        means.append(curve_with_band(ax, grid, curves, color, label))
        if at is not None:
            ax.axvline(at, color=color, ls=":", lw=1.0)
    ax.set_xlim(0, xmax)
    ax.axhline(0, color="0.8", lw=0.6, zorder=0)
    ax.set_xlabel("Primitive actions")
    ax.set_ylabel("Mean reward per trial")
    ax.set_title(title, fontsize=11)
    thousands(ax)
    style_curve_axes(ax, means, "steps to converge")
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    fig.tight_layout()
    written = save_png_and_svg(fig, run_dir / "figures" / name, root=run_dir)
    plt.close(fig)
    return written
