"""A small, fast experiment for the runner's tests: a few thousand Generator draws per episode.

Importable as ``toy_experiment`` (tests/runner is put on sys.path / PYTHONPATH by the tests);
registered under the name ``toy`` by monkeypatching ``hrlkit.experiments.REGISTRY``.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hrlkit.experiments.base import (
    INPUT_FILE,
    Checkpoint,
    Experiment,
    ExperimentConfig,
    Task,
    TaskResult,
    scalar_sink,
)


def _wait_for_points(directory: Path, count: int, timeout: float = 20.0) -> None:
    """Return once the event file in ``directory`` holds ``count`` points of ``return``; a
    RuntimeError after ``timeout`` seconds."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        events = EventAccumulator(str(directory))
        events.Reload()
        if "return" in events.Tags()["scalars"] and len(events.Scalars("return")) >= count:
            return
        time.sleep(0.2)
    raise RuntimeError(f"no {count} points in {directory} while the task runs")


class Noise(BaseModel):
    model_config = ConfigDict(extra="forbid")

    scale: float = Field(
        1.0, ge=0.0, le=10.0, description="standard deviation of a draw (reward units)"
    )


class ToyConfig(ExperimentConfig):
    seeds: int = Field(3, ge=1, description="number of independent seeds per system")
    episodes: int = Field(12, ge=1, le=100_000, description="episodes per task (episodes)")
    draws: int = Field(2000, ge=1, description="random draws per episode (draws)")
    systems: list[str] = Field(["flat", "hier"], description="systems compared")
    checkpoint_every: int = Field(3, ge=1, description="episodes between checkpoints (episodes)")
    sleep: float = Field(0.0, ge=0.0, description="pause per episode, to make runs slow [s]")
    fail_seed: int = Field(-1, description="seed index whose tasks raise (-1: none)")
    offset_file: str | None = Field(
        None, json_schema_extra=INPUT_FILE, description="a file holding a number added to draws"
    )
    die_once: str | None = Field(
        None,
        description="path of a marker file: the first task of seed 0 to run kills its own "
        "process (SIGKILL) unless the file exists, creating it first",
    )
    noise: Noise = Field(default_factory=Noise)
    wait_for_events: bool = Field(
        False,
        description="with --tensorboard, before its last episode a task waits (up to 20 s) "
        "until its event file on disk holds the returns of its earlier episodes, and fails if "
        "it never does",
    )


class Toy(Experiment):
    name = "toy"
    title = "A toy experiment for the runner's tests"
    Config = ToyConfig

    def tasks(self, config: ExperimentConfig) -> list[Task]:
        assert isinstance(config, ToyConfig)
        return [Task(s, "default", i) for s in config.systems for i in range(config.seeds)]

    def run_task(
        self,
        config: ExperimentConfig,
        task: Task,
        rng: np.random.Generator,
        checkpoint: Checkpoint | None = None,
    ) -> TaskResult:
        assert isinstance(config, ToyConfig)
        if task.seed_index == config.fail_seed:
            raise RuntimeError(f"toy failure in {task.task_id}")
        offset = float(Path(config.offset_file).read_text()) if config.offset_file else 0.0
        if config.die_once and task.seed_index == 0 and not Path(config.die_once).exists():
            Path(config.die_once).touch()
            time.sleep(0.3)  # let the other worker take tasks, so that the pool loses several
            os.kill(os.getpid(), signal.SIGKILL)
        returns = np.zeros(config.episodes)
        start = 0
        state = checkpoint.load() if checkpoint is not None else None
        if state is not None:
            start = int(state["episode"])
            returns[:start] = state["returns"][:start]
            rng.bit_generator.state = state["rng"]
        scalars = scalar_sink(checkpoint)
        if scalars is not None and start:  # the event file starts afresh: restored episodes
            scalars.columns({"episode": np.arange(start), "return": returns[:start]},
                            "episodes", "episode")  # fmt: skip
        for episode in range(start, config.episodes):
            if config.wait_for_events and scalars is not None and episode == config.episodes - 1:
                _wait_for_points(Path(scalars.directory), episode)  # type: ignore[attr-defined]
            draws = rng.normal(offset, config.noise.scale, size=config.draws)
            returns[episode] = float(np.cumsum(draws).max())
            if scalars is not None:
                scalars(episode, {"return": returns[episode]}, "episodes")
            if config.sleep:
                time.sleep(config.sleep)
            if checkpoint is not None and (episode + 1) % config.checkpoint_every == 0:
                checkpoint.save(
                    {"episode": episode + 1, "returns": returns, "rng": rng.bit_generator.state}
                )
        return TaskResult(
            metrics={"episode": np.arange(config.episodes), "return": returns},
            data={"final": float(returns[-1]), "best": float(returns.max())},
            timing={"resumed_at_episode": float(start)},
        )

    def summarize(
        self, config: ExperimentConfig, results: Mapping[str, TaskResult]
    ) -> dict[str, Any]:
        assert isinstance(config, ToyConfig)
        systems: dict[str, Any] = {}
        for system in config.systems:
            finals = [r.data["final"] for k, r in results.items() if k.startswith(system + "/")]
            systems[system] = {"mean_final": float(np.mean(finals)), "n": len(finals)}
        return {"systems": systems, "episodes": config.episodes}

    def figures(self, config: ExperimentConfig, run_dir: Path) -> list[Path]:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import pyarrow.parquet as pq

        table = pq.read_table(run_dir / "metrics.parquet").to_pydict()
        paths = []
        for name, column in (("return", "return"), ("episode", "episode")):
            fig, ax = plt.subplots(figsize=(4, 3))
            ax.plot(table[column])
            path = run_dir / "figures" / f"{name}.png"
            fig.savefig(path)
            plt.close(fig)
            paths.append(path)
        return paths

    def console(self, summary: dict[str, Any]) -> str:
        return "\n".join(
            f"{s}: mean final return {v['mean_final']:.3f} over {v['n']} seeds"
            for s, v in summary["systems"].items()
        )


EXPERIMENT = Toy()
