"""Figures of a sweep: each headline statistic over each swept field, from ``summary.json``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np


def _number(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def draw(summary: dict[str, Any], out: Path) -> list[Path]:
    """One figure per headline group (the part of a headline key before its last ``/``): a
    panel per axis, the statistic of every setting against the axis value, one colour per
    member of the group (e.g. per system), and the mean over settings at each distinct value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hrlkit.runner.safeio import save_png_and_svg

    settings, axes = summary["settings"], summary["axes"]
    groups: dict[str, list[str]] = {}
    for key in sorted({k for s in settings for k in s["headline"]}):
        group, _, member = key.rpartition("/")
        groups.setdefault(group or key, []).append(key)
    paths: list[Path] = []
    for group, keys in groups.items():
        fig, panels = plt.subplots(1, len(axes), figsize=(3.6 * len(axes), 3.2), squeeze=False)
        for ax, axis in zip(panels[0], axes, strict=True):
            raw = [s["values"][axis] for s in settings]
            numeric = all(_number(v) is not None for v in raw)
            labels = sorted({str(v) for v in raw}) if not numeric else []
            xs = np.array([_number(v) if numeric else labels.index(str(v)) for v in raw], float)
            for j, key in enumerate(keys):
                ys = np.array([s["headline"].get(key, math.nan) for s in settings], float)
                ok = np.isfinite(ys)
                colour = f"C{j % 10}"
                member = key.rpartition("/")[2] if "/" in key else key
                ax.scatter(xs[ok], ys[ok], s=8, alpha=0.35, color=colour, lw=0)
                grid = np.unique(xs[ok])
                if 1 < len(grid) <= 12:
                    means = [ys[ok][xs[ok] == g].mean() for g in grid]
                    ax.plot(grid, means, color=colour, lw=1.5, label=member)
                else:
                    ax.scatter([], [], color=colour, label=member)
            ax.set_xlabel(axis)
            if labels:
                ax.set_xticks(range(len(labels)), labels, rotation=20)
        panels[0][0].set_ylabel(group)
        handles, names = panels[0][0].get_legend_handles_labels()
        if len(keys) > 1:
            fig.legend(handles, names, loc="upper center", ncol=min(len(keys), 4), fontsize=8,
                       bbox_to_anchor=(0.5, 1.12), frameon=False)  # fmt: skip
        fig.suptitle(f"{summary['experiment']}: {group}", y=1.2 if len(keys) > 1 else 1.02)
        stem = "sweep_" + "".join(c if c.isalnum() or c in "._-" else "_" for c in group)
        paths += save_png_and_svg(fig, out / stem, root=out.parent, dpi=130, bbox_inches="tight")
        plt.close(fig)
    return paths
