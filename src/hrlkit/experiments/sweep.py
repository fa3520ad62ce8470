"""Sweeps: any experiment over a grid (or a random sample) of its config fields, as one run.

``hrlkit sweep NAME --grid key=v1,v2 [--grid ...] [--random N --range key=lo:hi ...]`` makes
every setting a condition of one run directory: the runner's backends, resume and
bit-for-bit guarantees hold as for any run. Setting i's tasks are the experiment's own tasks,
condition ``s{i:04d}.{condition}``, and draw the *same* random streams as the experiment's
tasks of the same system and seed (common random numbers: settings differ by their parameters,
not by their luck; a setting equal to the defaults reproduces ``hrlkit run NAME``).

``metrics.parquet`` holds every task's rows with the condition and a ``param.KEY`` column per
swept field; ``summary.json`` the headline numbers of every setting (its experiment's summary
without per-seed data, in ``settings[i].summary``), also written to
``settings/s{i:04d}/summary.json``; the figures show each headline statistic over each axis.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field, model_validator

from hrlkit.errors import ConfigError
from hrlkit.experiments.base import (
    Checkpoint,
    Experiment,
    ExperimentConfig,
    Task,
    TaskResult,
)

MAX_SETTINGS = 10_000


class SweepConfig(ExperimentConfig):
    """A sweep: an experiment, its base config, and the fields each setting changes."""

    experiment: str = Field("", description="the swept experiment [name]")
    base: dict[str, Any] = Field(
        default_factory=dict, description="its config, shared by every setting [fields]"
    )
    axes: list[str] = Field(default_factory=list, description="the swept fields [dotted keys]")
    settings: list[dict[str, Any]] = Field(
        default_factory=list, description="per setting, the swept fields' values [values]"
    )

    @model_validator(mode="after")
    def _settings_are_configs(self) -> SweepConfig:
        if not self.experiment:
            raise ValueError("no experiment: make a sweep with `hrlkit sweep NAME --grid ...`")
        if not self.settings:
            raise ValueError("no settings: give --grid key=v1,v2 or --random N --range key=lo:hi")
        from pydantic import ValidationError

        from hrlkit.experiments import REGISTRY, get_experiment

        if self.experiment not in REGISTRY or self.experiment == SweepExperiment.name:
            raise ValueError(f"'{self.experiment}' is not an experiment a sweep can run")
        inner = get_experiment(self.experiment).Config
        for i, setting in enumerate(self.settings):
            if sorted(setting) != sorted(self.axes):
                raise ValueError(f"setting {setting} does not set exactly the axes {self.axes}")
            data = json.loads(json.dumps(self.base))
            for key, value in setting.items():
                _dotted_set(data, key, value)
            try:
                inner.model_validate(data)
            except ValidationError as exc:
                first = exc.errors()[0]
                where = ".".join(str(p) for p in first["loc"])
                raise ValueError(f"setting {i} ({setting}): {where}: {first['msg']}") from None
        return self


@dataclass(frozen=True)
class SweepTask(Task):
    """A task of setting ``setting``: the experiment's task (system, ``inner`` condition, seed)
    under that setting's config; it draws the experiment task's random stream."""

    setting: int = 0
    inner: str = ""

    def seed_sequence(self, run_seed: int) -> np.random.SeedSequence:
        return Task(self.system, self.inner, self.seed_index).seed_sequence(run_seed)


def _dotted_set(data: dict[str, Any], key: str, value: Any) -> None:
    *parents, leaf = key.split(".")
    for part in parents:
        data = data.setdefault(part, {})
    data[leaf] = value


class SweepExperiment(Experiment):
    """Runs another experiment's tasks under every setting of a :class:`SweepConfig`."""

    name = "sweep"
    title = "a sweep of an experiment's config fields (made by `hrlkit sweep NAME`)"
    Config = SweepConfig

    def _inner(self, config: ExperimentConfig) -> tuple[Experiment, SweepConfig]:
        from hrlkit.experiments import get_experiment

        assert isinstance(config, SweepConfig)
        if config.experiment == self.name:
            raise ConfigError("a sweep cannot sweep a sweep; name the experiment to sweep")
        return get_experiment(config.experiment), config

    def setting_config(self, config: ExperimentConfig, i: int) -> ExperimentConfig:
        """The experiment's config under setting ``i``."""
        inner, sweep = self._inner(config)
        data = json.loads(json.dumps(sweep.base))
        for key, value in sweep.settings[i].items():
            _dotted_set(data, key, value)
        cfg = inner.Config.model_validate(data)
        assert isinstance(cfg, ExperimentConfig)
        return cfg

    def tasks(self, config: ExperimentConfig) -> list[Task]:
        inner, sweep = self._inner(config)
        out: list[Task] = []
        for i in range(len(sweep.settings)):
            for t in inner.tasks(self.setting_config(config, i)):
                condition = f"s{i:04d}.{t.condition}"
                out.append(SweepTask(t.system, condition, t.seed_index, i, t.condition))
        return out

    def run_task(
        self,
        config: ExperimentConfig,
        task: Task,
        rng: np.random.Generator,
        checkpoint: Checkpoint | None = None,
    ) -> TaskResult:
        assert isinstance(task, SweepTask)
        inner, sweep = self._inner(config)
        own = Task(task.system, task.inner, task.seed_index)
        result = inner.run_task(self.setting_config(config, task.setting), own, rng, checkpoint)
        rows = len(next(iter(result.metrics.values()))) if result.metrics else 0
        for key, value in self.shown_values(sweep, task.setting).items():
            result.metrics[f"param.{key}"] = np.full(rows, value)
        return result

    def shown_values(self, sweep: SweepConfig, i: int) -> dict[str, Any]:
        """Setting ``i``'s values as ``metrics.parquet`` and the summary show them: an input
        file by the name of the run's copy (``settings.3.map.txt``; its source path is in
        ``config.json``), which is the same in every run directory of the sweep."""
        from hrlkit.experiments import get_experiment

        files = set(get_experiment(sweep.experiment).input_keys(sweep.settings[i]))
        return {
            key: Path(value).name if key in files else value
            for key, value in sweep.settings[i].items()
        }

    def input_keys(self, config: dict[str, Any]) -> list[str]:
        """The swept experiment's input files: in the base config (``base.map``) and in each
        setting that sets one (``settings.3.map``, a sweep over ``--grid map=a.txt,b.txt``)."""
        from hrlkit.experiments import REGISTRY, get_experiment

        name = config.get("experiment")
        if not isinstance(name, str) or name not in REGISTRY or name == self.name:
            return []
        inner = get_experiment(name)
        base = config.get("base")
        keys = [f"base.{k}" for k in inner.input_keys(base)] if isinstance(base, dict) else []
        settings = config.get("settings")
        for i, setting in enumerate(settings if isinstance(settings, list) else []):
            if isinstance(setting, dict):
                keys += [f"settings.{i}.{k}" for k in inner.input_keys(setting)]
        return keys

    def prepare(self, config: ExperimentConfig) -> None:
        inner, sweep = self._inner(config)
        for i in range(len(sweep.settings)):
            inner.prepare(self.setting_config(config, i))

    def summarize(
        self, config: ExperimentConfig, results: Mapping[str, TaskResult]
    ) -> dict[str, Any]:
        """Each setting summarised by its experiment, from a view of that setting's results
        (keyed by the experiment's own task ids, still read one at a time)."""
        from hrlkit.runner.store import Results

        inner, sweep = self._inner(config)
        by_setting: dict[int, dict[str, str]] = {}
        for task in self.tasks(config):
            assert isinstance(task, SweepTask)
            own = Task(task.system, task.inner, task.seed_index)
            by_setting.setdefault(task.setting, {})[own.task_id] = task.task_id
        settings = []
        for i in range(len(sweep.settings)):
            ids = by_setting[i]
            view = Results(list(ids), lambda own_id, ids=ids: results[ids[own_id]])
            summary = inner.summarize(self.setting_config(config, i), view)
            summary.pop("per_seed", None)
            summary = json.loads(json.dumps(summary, default=_json_default))
            settings.append(
                {
                    "index": i,
                    "values": self.shown_values(sweep, i),
                    "headline": inner.headline(summary),
                    "summary": summary,
                }
            )
        return {"experiment": sweep.experiment, "axes": sweep.axes, "settings": settings}

    def headline(self, summary: dict[str, Any]) -> dict[str, float]:
        return {}

    def figures(self, config: ExperimentConfig, run_dir: Path) -> list[Path]:
        from hrlkit.plots.sweep import draw
        from hrlkit.runner.safeio import write_json

        summary = json.loads((Path(run_dir) / "summary.json").read_text(encoding="utf-8"))
        for s in summary["settings"]:
            path = Path(run_dir) / "settings" / f"s{s['index']:04d}" / "summary.json"
            write_json(path, {"values": s["values"], **s["summary"]}, root=run_dir)
        return draw(summary, Path(run_dir) / "figures")

    def console(self, summary: dict[str, Any]) -> str:
        lines = [f"sweep of {summary['experiment']} over {', '.join(summary['axes'])}: "
                 f"{len(summary['settings'])} settings"]  # fmt: skip
        keys = sorted({k for s in summary["settings"] for k in s["headline"]})
        for key in keys:
            values = [s["headline"].get(key) for s in summary["settings"]]
            finite = [v for v in values if v is not None and math.isfinite(v)]
            if finite:
                lines.append(f"  {key:<50} min {min(finite):9.3f}  max {max(finite):9.3f}")
        return "\n".join(lines)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


EXPERIMENT = SweepExperiment()


# --- building a sweep from the command line ---------------------------------------------------


def _field_info(config_cls: type, key: str, option: str) -> Any:
    from hrlkit.runner.config import _field, _is_list, _model_of

    info = _field(config_cls, key, option)
    if _model_of(info.annotation) is not None:
        raise ConfigError(f"{option}: '{key}' is a group of fields; sweep one of them")
    if _is_list(info.annotation):
        raise ConfigError(f"{option}: '{key}' is a list field; a sweep sets scalar fields")
    return info


def _axis(config_cls: type, flag: str, text: str, axes: list[str]) -> tuple[str, str, str, Any]:
    """``--grid``/``--range`` ``key=...`` → (key, the text after ``=``, the option as given,
    the field), checked: a known scalar field not swept yet."""
    from hrlkit.runner.config import parse_override

    key, raw = parse_override(text)
    option = f"{flag} {text}"
    info = _field_info(config_cls, key, option)
    if key in axes:
        raise ConfigError(f"{option}: '{key}' is swept twice; give each field once")
    return key, raw, option, info


def _checked(config_cls: type, base: dict[str, Any], key: str, value: Any, option: str) -> Any:
    """``value`` as the validated config stores it; a one-line ConfigError naming the field."""
    from hrlkit.runner.config import resolve_config

    data = json.loads(json.dumps(base))
    _dotted_set(data, key, value)
    try:
        cfg = resolve_config(config_cls, base=data)
    except ConfigError as exc:
        raise ConfigError(f"{option}: {exc}") from None
    stored: Any = cfg.model_dump(mode="json")
    for part in key.split("."):
        stored = stored[part]
    return stored


def make_sweep(
    name: str,
    *,
    grid: list[str] = (),  # type: ignore[assignment]
    ranges: list[str] = (),  # type: ignore[assignment]
    random: int | None = None,
    config_file: Path | None = None,
    overrides: list[str] = (),  # type: ignore[assignment]
    seed: int = 0,
) -> dict[str, Any]:
    """The config (JSON) of a sweep of experiment ``name``: the cartesian product of the
    ``--grid key=v1,v2,...`` axes, times ``random`` points drawn uniformly from the
    ``--range key=lo:hi`` boxes (integers for int fields) by a generator seeded from ``seed``.
    ``config_file`` and ``overrides`` (``key=value``) set the base config. Every value is
    checked against the field's type and limits first: a one-line ConfigError otherwise."""
    from hrlkit.experiments import get_experiment
    from hrlkit.runner.config import parse_value, resolve_config

    if name == SweepExperiment.name:
        raise ConfigError("a sweep cannot sweep a sweep; name the experiment to sweep")
    if seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {seed}")
    experiment = get_experiment(name)
    base_cfg = resolve_config(experiment.Config, config_file, overrides)
    base = base_cfg.model_dump(mode="json")
    if random is not None and random < 1:
        raise ConfigError(f"--random must be >= 1, got {random}")
    if ranges and random is None:
        raise ConfigError("--range needs --random N: the number of random settings to draw")
    if random is not None and not ranges:
        raise ConfigError("--random N needs at least one --range key=lo:hi to draw from")
    if not grid and not ranges:
        raise ConfigError("nothing to sweep: give --grid key=v1,v2,... or --random N --range ...")
    axes: list[str] = []
    grid_values: list[list[Any]] = []
    for text in grid:
        key, raw, option, info = _axis(experiment.Config, "--grid", text, axes)
        items = [item.strip() for item in raw.split(",") if item.strip()]
        if not items:
            raise ConfigError(f"{option}: no values; e.g. --grid {key}=v1,v2")
        values = [_checked(experiment.Config, base, key, parse_value(info, v), option)
                  for v in items]  # fmt: skip
        if len({json.dumps(v) for v in values}) != len(values):
            raise ConfigError(f"{option}: a value is given twice")
        axes.append(key)
        grid_values.append(values)
    boxes: list[tuple[str, Any, Any, bool]] = []
    for text in ranges:
        key, raw, option, info = _axis(experiment.Config, "--range", text, axes)
        lo_text, sep, hi_text = raw.partition(":")
        if not sep:
            raise ConfigError(f"{option}: expected key=lo:hi, e.g. --range {key}=0.1:0.9")
        is_int = info.annotation is int
        if info.annotation not in (int, float):
            raise ConfigError(f"{option}: '{key}' is not a number field; use --grid for it")
        lo = _checked(experiment.Config, base, key, parse_value(info, lo_text), option)
        hi = _checked(experiment.Config, base, key, parse_value(info, hi_text), option)
        if not lo < hi:
            raise ConfigError(f"{option}: the range is empty; give lo < hi")
        axes.append(key)
        boxes.append((key, lo, hi, is_int))
    points: list[dict[str, Any]] = [{}]
    if boxes:
        rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(0x5EE9,)))
        points = []
        for _ in range(random or 0):
            point = {}
            for key, lo, hi, is_int in boxes:
                if is_int:
                    value: Any = int(rng.integers(lo, hi + 1))
                else:  # four significant digits, kept inside [lo, hi]
                    value = min(max(float(f"{rng.uniform(lo, hi):.4g}"), lo), hi)
                point[key] = _checked(experiment.Config, base, key, value, f"--range {key}")
            points.append(point)
    settings = []
    for combo in itertools.product(*grid_values):
        for point in points:
            settings.append({**dict(zip(axes, combo, strict=False)), **point})
    if len(settings) > MAX_SETTINGS:
        raise ConfigError(f"{len(settings)} settings is more than {MAX_SETTINGS}; sweep fewer")
    return {"experiment": name, "base": base, "axes": axes, "settings": settings,
            "seeds": base_cfg.seeds}  # fmt: skip
