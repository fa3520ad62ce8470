"""Every JSON file is strict JSON: a statistic that cannot be computed is null in summary.json,
with one warning; a NaN elsewhere (a task record, a checkpoint) is a one-line error."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from runner_helpers import task_row

from hrlkit.errors import HrlkitWarning
from hrlkit.runner.run import run_experiment


def _reject(token: str) -> Any:
    raise ValueError(f"non-standard JSON constant {token}")


def test_uncomputable_statistics_are_null_with_a_warning(
    toy: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from toy_experiment import EXPERIMENT

    honest = EXPERIMENT.summarize

    def with_gaps(config: Any, results: Any) -> dict[str, Any]:
        summary = honest(config, results)
        summary["empty_mean"] = float("nan")
        summary["curve"] = [1.0, float("inf")]
        return summary

    monkeypatch.setattr(EXPERIMENT, "summarize", with_gaps)
    with pytest.warns(HrlkitWarning, match="empty_mean") as caught:
        outcome = run_experiment(toy, overrides=["seeds=1", "episodes=2"], out=tmp_path / "r",
                                 workers=1)  # fmt: skip
    assert len([w for w in caught if w.category is HrlkitWarning]) == 1
    text = (outcome.run_dir / "summary.json").read_text()
    summary = json.loads(text, parse_constant=_reject)  # a strict parser accepts it
    assert summary["empty_mean"] is None and summary["curve"] == [1.0, None]
    assert summary["not_computed"] == ["empty_mean"]
    assert (
        "Not computed (null in summary.json): empty_mean"
        in (outcome.run_dir / "report.html").read_text()
    )


def _strict_files(root: Path) -> list[Path]:
    """Every JSON file below ``root``, each parsed by a strict parser (an error if not)."""
    paths = sorted(root.rglob("*.json"))
    for path in paths:
        json.loads(path.read_text(encoding="utf-8"), parse_constant=_reject)
    return paths


def test_every_json_file_a_run_writes_is_strict(toy: str, tmp_path: Path) -> None:
    import numpy as np

    from hrlkit.runner.checkpoint import TaskCheckpoint

    done = run_experiment(toy, overrides=["seeds=1", "episodes=2"], out=tmp_path / "ok",
                          workers=1)  # fmt: skip
    names = {p.relative_to(done.run_dir).as_posix() for p in _strict_files(done.run_dir)}
    assert {"config.json", "summary.json", "outputs.json"} <= names
    record = task_row(done.run_dir, "flat/default/seed0")[0]  # a task's record, in the store
    json.loads(record, parse_constant=_reject)
    failed = run_experiment(toy, overrides=["seeds=1", "episodes=2", "fail_seed=0"],
                            out=tmp_path / "failed", workers=1)  # fmt: skip
    assert failed.failed
    assert any(p.name.endswith(".error.json") for p in _strict_files(failed.run_dir))
    checkpoint = TaskCheckpoint(tmp_path / "ck" / "task", "t", "h")
    checkpoint.progress(1, 2)
    checkpoint.save({"curve": np.array([np.nan, 1.0]), "episode": 1, "note": [0.5]})
    assert len(_strict_files(tmp_path / "ck")) == 2  # the sidecar and the progress report
    (payload,) = (tmp_path / "ck").glob("*.npz")
    with np.load(payload) as npz:  # the state's values that are not arrays
        json.loads(str(npz["__json__"]), parse_constant=_reject)
    assert np.isnan(checkpoint.load()["curve"][0])  # NaN in arrays is kept


def test_a_nan_in_a_task_record_fails_the_task_naming_the_field(
    toy: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from toy_experiment import EXPERIMENT

    honest = EXPERIMENT.run_task

    def with_nan(*args: Any, **kwargs: Any) -> Any:
        result = honest(*args, **kwargs)
        result.data["curve"] = [1.0, float("nan")]
        return result

    monkeypatch.setattr(EXPERIMENT, "run_task", with_nan)
    outcome = run_experiment(toy, overrides=["seeds=1", "episodes=2", "systems=flat"],
                             out=tmp_path / "r", workers=1)  # fmt: skip
    (message,) = outcome.failed.values()
    assert message.startswith("ValueError: data.curve[1] is nan: JSON holds no NaN")
    assert "\n" not in message
    assert not (outcome.run_dir / "tasks" / "flat__default__seed0.json").exists()
    _strict_files(outcome.run_dir)  # the error record is strict too


def test_checkpoint_state_holding_nan_outside_arrays_is_a_one_line_error(tmp_path: Path) -> None:
    from hrlkit.runner.checkpoint import TaskCheckpoint

    checkpoint = TaskCheckpoint(tmp_path / "task", "t", "h")
    with pytest.raises(ValueError, match=r"^checkpoint state: rows\.height\[0\] is inf: .*array"):
        checkpoint.save({"rows": {"height": [float("inf")]}})
    assert list(tmp_path.iterdir()) == []  # nothing written
