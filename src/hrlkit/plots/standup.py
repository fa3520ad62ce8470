"""Figures of the ``standup`` experiment, drawn from its run directory alone."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pyarrow.parquet as pq

from hrlkit.runner.safeio import save_png_and_svg
from hrlkit.runner.store import RunDir

#: The foot's ends along the shank's x axis (m), as in ``envs/assets/standup.xml`` (a test
#: checks that they agree; the figures are drawn without loading MuJoCo).
HEEL, TOE = -0.06, 0.16


def _save(fig: plt.Figure, out: Path, stem: str) -> list[Path]:
    """``out/stem.png`` and ``.svg``, written inside the run directory ``out.parent``."""
    paths = save_png_and_svg(fig, out / stem, root=out.parent, dpi=120)
    plt.close(fig)
    return paths


def _smooth(y: np.ndarray, window: int) -> np.ndarray:
    kernel = np.ones(window) / window
    return np.convolve(np.pad(y, (window - 1, 0), mode="edge"), kernel, mode="valid")


def learning_curves(run_dir: Path) -> list[Path]:
    """Success rate and head height per trial: mean over seeds with a min–max band (moving
    average over 20 trials)."""
    run = RunDir(run_dir)
    table = pq.read_table(run.metrics_path).to_pydict()
    cols = {k: np.asarray(v) for k, v in table.items()}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    groups = sorted({(s, c) for s, c in zip(cols["system"], cols["condition"], strict=True)})
    for system, condition in groups:
        if system == "feasible":
            continue
        label = f"{system} {condition}"
        rows = (cols["system"] == system) & (cols["condition"] == condition)
        seeds = np.unique(cols["seed"][rows])
        for ax, column in zip(axes, ("success", "max_height"), strict=True):
            per_seed = []
            for seed in seeds:
                sel = rows & (cols["seed"] == seed)
                order = np.argsort(cols["trial"][sel])
                per_seed.append(cols[column][sel][order].astype(float))
            trials = np.arange(1, len(per_seed[0]) + 1)
            window = max(1, min(20, len(trials) // 5))
            curves = np.array([_smooth(y, window) for y in per_seed])
            line = ax.plot(trials, curves.mean(0), label=label)[0]
            ax.fill_between(trials, curves.min(0), curves.max(0), color=line.get_color(), alpha=0.2)
    axes[0].set(xlabel="trial", ylabel="success rate (moving average)", ylim=(-0.02, 1.02))
    axes[1].set(xlabel="trial", ylabel="max head height in trial (m)")
    axes[1].axhline(0.9 * 0.712, color="k", lw=0.8, ls="--", label="standing (0.9 L)")
    axes[1].legend(fontsize=7)
    fig.suptitle("StandUp learning curves: mean over seeds, band = min–max")
    fig.tight_layout()
    return _save(fig, run.figures_dir, "learning_curves")


def stick(qpos: np.ndarray) -> np.ndarray:
    """Points (toe, heel, ankle, knee, hip, head) in (x, z) for StandUp's qpos (root x, root z,
    θ0, knee, hip); link lengths as in ``envs/assets/standup.xml``."""
    x, z, pitch, knee, hip = qpos
    ankle = np.array([x, z + 0.012])
    foot = np.array([np.cos(pitch), -np.sin(pitch)])
    knee_pt = ankle + 0.2 * np.array([np.sin(pitch), np.cos(pitch)])
    thigh = pitch - knee
    hip_pt = knee_pt + 0.2 * np.array([np.sin(thigh), np.cos(thigh)])
    trunk = thigh + hip
    head = hip_pt + 0.3 * np.array([np.sin(trunk), np.cos(trunk)])
    return np.array([ankle + TOE * foot, ankle + HEEL * foot, ankle, knee_pt, hip_pt, head])


def filmstrip(run_dir: Path, prefer: str = "") -> list[Path]:
    """Stick figures of a successful stand-up over time (after Schlötzer Fig. 4.2).

    The motion of a learner's first success with its sub-goal sequence: the first seed of
    the condition ``prefer`` (``system/condition``) that stood, else of any hierarchical then
    flat condition; if no learner stood, the feasible controller's motion."""
    run = RunDir(run_dir)
    try:
        records = list(run.records())
    finally:
        run.close()
    stood = [r for r in records if r["data"].get("first_success_qpos")]
    stood.sort(
        key=lambda r: (
            f"{r['system']}/{r['condition']}" != prefer, r["system"] != "hierarchical",
            r["condition"], r["seed_index"],
        )
    )  # fmt: skip
    if stood:
        record = stood[0]
        qpos, dt = np.array(record["data"]["first_success_qpos"]), record["data"]["dt"]
        subgoals = record["data"].get("first_success_subgoals")
        title = f"First success of {record['task_id']}"
    else:
        record = next(r for r in records if r["task_id"] == "feasible/controller/seed0")
        qpos, dt = np.array(record["data"]["qpos"]), record["data"]["dt"]
        subgoals = None
        title = "No learner stood: the feasible controller (TriggeredPD fixture) instead"
    fig, ax = plt.subplots(figsize=(12, 3.2))
    frames = np.linspace(0, len(qpos) - 1, 12).astype(int)
    for i, f in enumerate(frames):
        pts = stick(qpos[f])
        pts[:, 0] += 0.35 * i - qpos[0][0]
        ax.plot(pts[:2, 0], pts[:2, 1], "k-", lw=3)
        ax.plot(pts[2:, 0], pts[2:, 1], "o-", color="C0", lw=2, ms=3)
        ax.text(pts[2, 0], -0.07, f"{f * dt:.2f} s", ha="center", fontsize=7)
    ax.axhline(0, color="0.5", lw=1)
    ax.set_aspect("equal")
    ax.set_axis_off()
    if subgoals:
        seq = " → ".join(f"({s[1]:.1f}, {s[2]:.1f})" for s in subgoals)
        title += f"\nits sub-goals' joint targets (θ1, θ2) in rad: {seq}"
    ax.set_title(title, fontsize=8)
    fig.tight_layout()
    return _save(fig, run.figures_dir, "filmstrip")
