"""Figures of the ``ham-maze`` and ``ham-parr`` experiments, drawn from ``summary.json``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hrlkit.runner.safeio import make_dirs, save_png_and_svg


def learning_curves(
    run_dir: Path, labels: dict[str, str], colors: dict[str, str], *, gamma: float, title: str
) -> list[Path]:
    """The value of the start state under each system's greedy policy against the primitive
    steps of experience (mean ± sd over seeds; dotted: each system's optimum),
    ``figures/learning_curves.png`` and ``.svg``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = json.loads((run_dir / "summary.json").read_text())
    out = run_dir / "figures"
    make_dirs(out, root=run_dir)
    fig, ax = plt.subplots(figsize=(7.5, 4.5), dpi=150)
    optimal = summary["optimal_start_value"]
    for system, v in summary["systems"].items():
        x, y, sd = np.array(v["steps"]), np.array(v["mean_value"]), np.array(v["sd_value"])
        ax.plot(x, y, color=colors[system], lw=1.5, label=labels[system])
        ax.fill_between(x, y - sd, y + sd, color=colors[system], alpha=0.12, lw=0)
        ax.axhline(optimal[system], color=colors[system], ls=":", lw=1.0)
    ax.set_xscale("log")
    ax.set_xlabel("Primitive steps of experience")
    ax.set_ylabel("Value of the start state, greedy policy")
    ax.set_ylim(-1.0 / (1.0 - gamma) - 2, optimal["flat"] + 5)
    ax.set_title(title, fontsize=10)
    ax.legend(frameon=False, fontsize=8, loc="upper left")
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    fig.tight_layout()
    written = save_png_and_svg(fig, out / "learning_curves", root=run_dir)
    plt.close(fig)
    return written
