"""The task store and the streamed outputs (issue 14, scale)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from hrlkit.experiments.base import Task, TaskResult
from hrlkit.runner import store
from hrlkit.runner.store import Results, RunDir


def _all_at_once(tasks: list[Task], results: dict[str, TaskResult], path: Path) -> None:
    """metrics.parquet as the runner wrote it before streaming: every table in memory."""
    tables = []
    for task in tasks:
        metrics = results[task.task_id].metrics
        rows = len(next(iter(metrics.values())))
        columns = {
            "system": pa.array([task.system] * rows, pa.string()),
            "condition": pa.array([task.condition] * rows, pa.string()),
            "seed": pa.array(np.full(rows, task.seed_index, dtype=np.int64)),
            **{name: pa.array(values) for name, values in metrics.items()},
        }
        tables.append(pa.table(columns))
    table = pa.concat_tables(tables, promote_options="default")
    pq.write_table(table, path, row_group_size=store.ROW_GROUP_ROWS)


@pytest.mark.parametrize(("group", "ragged"), [(1024 * 1024, False), (7, False), (3, True)])
def test_streamed_metrics_are_the_bytes_of_one_write(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, group: int, ragged: bool
) -> None:
    monkeypatch.setattr(store, "ROW_GROUP_ROWS", group)
    rng = np.random.default_rng(1)
    tasks = [Task("a" if i % 2 else "b", "c", i) for i in range(40)]
    results = {}
    for task in tasks:
        n = int(rng.integers(1, 20))
        metrics = {"x": rng.normal(size=n), "k": np.arange(n)}
        if ragged and task.seed_index % 5 == 0:  # a column only some tasks have: null elsewhere
            metrics["extra"] = np.array(["e"] * n)
        results[task.task_id] = TaskResult(metrics=metrics)
    loads: list[str] = []
    lazy = Results([t.task_id for t in tasks], lambda i: loads.append(i) or results[i])
    RunDir(tmp_path).write_metrics(tasks, lazy)
    _all_at_once(tasks, results, tmp_path / "reference.parquet")
    assert (tmp_path / "metrics.parquet").read_bytes() == (
        tmp_path / "reference.parquet"
    ).read_bytes()
    assert pq.ParquetFile(tmp_path / "metrics.parquet").metadata.num_row_groups >= (
        1 if group > 1000 else 10
    )
    # one pass (and the first task once more for its columns) when every task has the same
    # columns; else a pass for the common schema too
    assert len(loads) == len(tasks) + 1 if not ragged else len(loads) <= 3 * len(tasks) + 1


def test_results_load_on_each_lookup_and_answer_in_without_loading() -> None:
    loads: list[str] = []
    results = Results(["b", "a"], lambda i: loads.append(i) or TaskResult(metrics={}))
    assert list(results) == ["b", "a"] and len(results) == 2
    assert "a" in results and "z" not in results and loads == []
    assert results.get("z") is None and loads == []
    list(results.values())
    assert loads == ["b", "a"]
