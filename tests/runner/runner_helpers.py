"""Helpers shared by the runner's tests and ``tests/test_cli.py``."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sqlite3
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent

# The CLI in a fresh interpreter with the toy registered (run it with PYTHONPATH=HERE).
LAUNCH = (
    "import sys; from hrlkit.experiments import REGISTRY; "
    "REGISTRY['toy'] = ('toy_experiment:EXPERIMENT', 'a toy for the tests'); "
    "from hrlkit.cli import main; sys.argv[0] = 'hrlkit'; main()"
)


def toy_pythonpath() -> str:
    """PYTHONPATH for a subprocess that imports the toy and this tree's hrlkit (not another
    checkout's installed copy): this directory, then the caller's PYTHONPATH."""
    return os.pathsep.join([str(HERE), *filter(None, [os.environ.get("PYTHONPATH")])])


def cli_command(*args: str) -> list[str]:
    return [sys.executable, "-c", LAUNCH, *args]


def without_timing(run_dir: Path) -> str:
    """``summary.json`` without its ``timing`` key, canonically serialised."""
    summary = json.loads((run_dir / "summary.json").read_text())
    summary.pop("timing")
    return json.dumps(summary, sort_keys=True)


def saved_tasks(run_dir: Path) -> set[str]:
    """The ids of the tasks a run's store holds (read-only; empty while it does not exist, or
    cannot be read yet because another process is creating it)."""
    path = run_dir / "tasks.sqlite"
    if not path.exists():
        return set()
    try:
        with contextlib.closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True)) as db:
            return {row[0] for row in db.execute("SELECT task_id FROM results")}
    except sqlite3.Error:
        return set()


def edit_task(run_dir: Path, task_id: str, change: Callable[[dict[str, Any]], None]) -> None:
    """Change one task's row in a run's store (``change`` edits the columns in place); a
    ``"record"`` given as a dict is written as JSON with a matching SHA-256, as a forger would."""
    with contextlib.closing(sqlite3.connect(run_dir / "tasks.sqlite")) as db, db:
        names = ("task_id", "record", "record_sha256", "metrics")
        row = db.execute(
            f"SELECT {', '.join(names)} FROM results WHERE task_id = ?", (task_id,)
        ).fetchone()
        columns = dict(zip(names, row, strict=True))
        columns["record"] = json.loads(columns["record"])
        change(columns)
        if isinstance(columns["record"], dict):
            columns["record"] = json.dumps(columns["record"])
            columns["record_sha256"] = hashlib.sha256(columns["record"].encode()).hexdigest()
        db.execute(
            "UPDATE results SET record = ?, record_sha256 = ?, metrics = ? WHERE task_id = ?",
            (columns["record"], columns["record_sha256"], columns["metrics"], task_id),
        )


def forget_task(run_dir: Path, task_id: str) -> None:
    """Delete one task's row from a run's store, as if the run was killed before saving it."""
    with contextlib.closing(sqlite3.connect(run_dir / "tasks.sqlite")) as db, db:
        db.execute("DELETE FROM results WHERE task_id = ?", (task_id,))


def task_row(run_dir: Path, task_id: str) -> tuple[Any, ...]:
    """One task's row of a run's store, as stored (record, its SHA-256, metrics)."""
    with contextlib.closing(sqlite3.connect(run_dir / "tasks.sqlite")) as db:
        return db.execute(
            "SELECT record, record_sha256, metrics FROM results WHERE task_id = ?", (task_id,)
        ).fetchone()
