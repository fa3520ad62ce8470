"""The run directory: what a run writes, where, and how it is read back.

::

    DIR/config.json              resolved config, experiment, run seed, config hash, inputs,
                                 versions, git revision
    DIR/.config.json.orig        the same bytes: what to restore a damaged config.json from
    DIR/inputs/<field><suffix>   a copy of every input file the config names (``map=FILE``),
                                 hashed into the config hash; resume and report read the copy
    DIR/tasks/<task>.npz         one finished task's metrics columns (allow_pickle=False)
    DIR/tasks/<task>.json        its data and timing, the config hash, its task id and seed and
                                 the SHA-256 of the .npz; written last, so it marks the task done
    DIR/tasks/<task>.error.json  a task that raised: task id, seed, traceback
    DIR/checkpoints/<task>.*     a running task's last checkpoint (removed when it finishes)
    DIR/metrics.parquet          all tasks stacked in task order, plus system, condition, seed
    DIR/summary.json             Experiment.summarize(...) plus "timing" (everything not
                                 reproducible lives under that key)
    DIR/outputs.json             SHA-256 of metrics.parquet and summary.json
    DIR/figures/                 Experiment.figures(...)
    DIR/report.html              one self-contained page
    DIR/tensorboard/<task>/      event files, with --tensorboard
    DIR/.lock                    the exclusive lock of the process running or reporting it
    DIR/.unfinished              present while the outputs, figures and report are written

``<task>`` is the task id with ``/`` replaced by ``__``. Every file is written by
:mod:`hrlkit.runner.safeio` (atomic, fsynced, never through a link). Nothing here is a pickle:
a run directory someone sends you cannot execute code when you resume it or render its report.
Every saved task is checked against the run's config hash, its own id and seed and its
payload's digest before it is used. Every JSON file is strict JSON
(:func:`~hrlkit.runner.safeio.dumps_json`): a task whose data or timing holds a NaN or ±inf
fails with a one-line error naming the field.
"""

from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import re
import stat
from pathlib import Path
from typing import Any

import numpy as np

from hrlkit.errors import CheckpointError
from hrlkit.experiments.base import Task, TaskResult
from hrlkit.runner.safeio import dumps_json, write_bytes, write_stream, write_text

RUN_FORMAT = "hrlkit-run/2"
TASK_FORMAT = "hrlkit-task/1"


def sha256_file(path: Path) -> str:
    """The SHA-256 of a file's bytes (read in blocks)."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def task_file_stem(task_id: str) -> str:
    """A file name for a task id: ``/`` becomes ``__``, other unsafe characters and a leading
    dot ``_`` (so no part is ``.`` or ``..``, and none is hidden)."""
    return re.sub(r"^\.", "_", re.sub(r"[^A-Za-z0-9._-]", "_", task_id.replace("/", "__")))


def read_json(path: Path, what: str, fix: str) -> Any:
    """A JSON file; a one-line CheckpointError ending with ``fix`` if it is unreadable, a link
    or not a regular file (a FIFO would block). Its contents never enter the message."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise CheckpointError(f"{what} {path} is not a regular file; {fix}")
            return json.loads(f.read().decode("utf-8"))
    except FileNotFoundError:
        raise CheckpointError(f"{what} {path} is missing; {fix}") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise CheckpointError(f"{what} {path} is a symbolic link; {fix}") from None
        raise CheckpointError(f"{what} {path} cannot be read ({exc.strerror}); {fix}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(
            f"{what} {path} is unreadable or corrupt ({type(exc).__name__}); {fix}"
        ) from None


def run_hash(
    experiment: str, config: dict[str, Any], run_seed: int, inputs: dict[str, str] | None = None
) -> str:
    """SHA-256 of what determines a task's results: experiment, config, run seed and the
    SHA-256 of each input file (by config field)."""
    text = json.dumps(
        {"experiment": experiment, "config": config, "run_seed": run_seed, "inputs": inputs or {}},
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()


class RunDir:
    """Paths and readers/writers of one run directory."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.config_path = self.root / "config.json"
        self.config_backup_path = self.root / ".config.json.orig"
        self.inputs_dir = self.root / "inputs"
        self.tasks_dir = self.root / "tasks"
        self.checkpoints_dir = self.root / "checkpoints"
        self.figures_dir = self.root / "figures"
        self.metrics_path = self.root / "metrics.parquet"
        self.summary_path = self.root / "summary.json"
        self.outputs_path = self.root / "outputs.json"
        self.report_path = self.root / "report.html"
        self.tensorboard_dir = self.root / "tensorboard"
        self.unfinished_path = self.root / ".unfinished"

    def is_run(self) -> bool:
        """Does the directory hold a ``config.json`` (even a broken one, or a link)?"""
        return os.path.lexists(self.config_path)

    def read_config(self) -> dict[str, Any]:
        """The saved ``config.json``, checked; a one-line CheckpointError if it is no run's.

        A corrupt or edited config is never answered with advice to delete anything: the
        task results beside it are intact and are reused once the config matches them again.
        """
        if not self.is_run():
            raise CheckpointError(
                f"{self.root} is not an hrlkit run directory (no config.json); "
                "give the directory `hrlkit run` printed"
            )
        keep = (
            f"hrlkit changed nothing; restore the copy made when the run started "
            f"(cp {self.config_backup_path} {self.config_path}): the task results are kept and "
            "are reused once config.json matches them"
            if self.config_backup_path.is_file() and not self.config_backup_path.is_symlink()
            else "hrlkit changed nothing; restore config.json from a backup of this run (its "
            "task results are kept and are reused once config.json matches them)"
        )
        saved = read_json(self.config_path, "run config", keep)
        if not isinstance(saved, dict) or saved.get("format") != RUN_FORMAT:
            found = saved.get("format") if isinstance(saved, dict) else None
            raise CheckpointError(
                f"{self.config_path} is not an {RUN_FORMAT} run config (format {found!r}); "
                + ("it was made by another hrlkit version" if found else keep)
            )
        seed: Any = saved.get("run_seed")  # checked below
        problems = [
            *(["no 'experiment' name"] if not isinstance(saved.get("experiment"), str) else []),
            *(["no 'config' table"] if not isinstance(saved.get("config"), dict) else []),
            *(
                [f"'run_seed' {seed!r}, not an integer >= 0"]
                if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0
                else []
            ),
            *(["no 'config_hash'"] if not isinstance(saved.get("config_hash"), str) else []),
            *(["a malformed 'inputs' table"] if not _valid_inputs(saved.get("inputs")) else []),
        ]
        if problems:
            raise CheckpointError(f"{self.config_path} has {'; '.join(problems)}; {keep}")
        digest = run_hash(saved["experiment"], saved["config"], seed, self.input_digests(saved))
        if digest != saved["config_hash"]:
            raise CheckpointError(
                f"{self.config_path} was edited after the run started (its config hash no longer "
                "matches); the saved tasks were computed with the original values: restore them"
            )
        return saved

    def write_config(self, record: dict[str, Any]) -> None:
        """Write ``config.json`` with its config hash (``record`` holds experiment, run_seed,
        config and inputs)."""
        digest = run_hash(
            record["experiment"], record["config"], record["run_seed"], self.input_digests(record)
        )
        text = dumps_json({"format": RUN_FORMAT, **record, "config_hash": digest})
        write_text(self.config_backup_path, text, root=self.root)
        write_text(self.config_path, text, root=self.root)

    # -- input files -------------------------------------------------------------------------

    @staticmethod
    def input_digests(saved: dict[str, Any]) -> dict[str, str]:
        """{config field: SHA-256} of the input files recorded in a run config."""
        return {key: entry["sha256"] for key, entry in (saved.get("inputs") or {}).items()}

    def input_path(self, entry: dict[str, Any]) -> Path:
        return self.inputs_dir / entry["file"]

    def check_inputs(self, saved: dict[str, Any]) -> None:
        """Every input copy is present and has the SHA-256 recorded when the run started."""
        for key, entry in (saved.get("inputs") or {}).items():
            path = self.input_path(entry)
            try:
                digest = sha256_file(path)
            except OSError as exc:
                raise CheckpointError(
                    f"{path}, the run's copy of its input file {key}={entry['source']}, cannot be "
                    f"read ({exc.strerror}); restore it from a backup of this run"
                ) from None
            if digest != entry["sha256"]:
                raise CheckpointError(
                    f"{path}, the run's copy of its input file {key}={entry['source']}, was "
                    "changed after the run started (SHA-256 differs); restore the original"
                )

    # -- tasks -------------------------------------------------------------------------------

    def _task_paths(self, task_id: str) -> tuple[Path, Path, Path]:
        stem = task_file_stem(task_id)
        return (
            self.tasks_dir / f"{stem}.npz",
            self.tasks_dir / f"{stem}.json",
            self.tasks_dir / f"{stem}.error.json",
        )

    def has_result(self, task_id: str) -> bool:
        return self._task_paths(task_id)[1].is_file()

    def save_result(self, task: Task, run_seed: int, digest: str, result: TaskResult) -> None:
        """Save a finished task: metrics first, then the JSON that marks it done.

        A ValueError if the result is malformed (the task's failure); a StorageError if it
        cannot be written (the run's: the disk is full, a link is in the way).
        """
        metrics_path, record_path, error_path = self._task_paths(task.task_id)
        columns = {name: np.asarray(values) for name, values in result.metrics.items()}
        lengths = {len(v) for v in columns.values() if v.ndim == 1}
        if any(v.ndim != 1 for v in columns.values()) or len(lengths) > 1:
            shapes = {k: v.shape for k, v in columns.items()}
            raise ValueError(
                f"task {task.task_id}: metrics must be equal-length 1-D columns, got {shapes}"
            )
        if any(v.dtype == object for v in columns.values()):
            raise ValueError(f"task {task.task_id}: metrics columns must be numeric or text arrays")
        buffer = io.BytesIO()
        np.savez(buffer, allow_pickle=False, **columns)
        payload = buffer.getvalue()
        record = {
            "format": TASK_FORMAT,
            "task_id": task.task_id,
            "system": task.system,
            "condition": task.condition,
            "seed_index": task.seed_index,
            "run_seed": run_seed,
            "config_hash": digest,
            "metrics_sha256": hashlib.sha256(payload).hexdigest(),
            "columns": list(columns),
            "data": result.data,
            "timing": result.timing,
        }
        text = dumps_json(record)  # a result that is not JSON fails here, before any write
        write_bytes(metrics_path, payload, root=self.root)
        write_text(record_path, text, root=self.root)
        error_path.unlink(missing_ok=True)

    def load_result(self, task: Task, digest: str | None = None) -> TaskResult:
        """A saved task result, checked against the config hash ``digest`` (None: this run's
        ``config.json``'s), the task's id and seed and the metrics' SHA-256; a one-line
        CheckpointError naming the file if any differ."""
        if digest is None:
            digest = self.read_config()["config_hash"]
        metrics_path, record_path, _ = self._task_paths(task.task_id)
        redo = (
            f"remove {record_path.name} and {metrics_path.name} from {self.tasks_dir} "
            "and resume to recompute this one task"
        )
        record = read_json(record_path, "task result", redo)
        expected = {
            "format": TASK_FORMAT,
            "task_id": task.task_id,
            "system": task.system,
            "condition": task.condition,
            "seed_index": task.seed_index,
        }
        if not isinstance(record, dict):
            raise CheckpointError(f"{record_path} is not a task record; {redo}")
        for key, value in expected.items():
            if record.get(key) != value:
                raise CheckpointError(
                    f"{record_path} does not belong to task {task.task_id} of this run ({key} is "
                    f"{record.get(key)!r}, not {value!r}); {redo}"
                )
        if record.get("config_hash") != digest:
            raise CheckpointError(
                f"{record_path} was computed with another config, seed or input files than this "
                f"run's config.json; {redo}"
            )
        if not isinstance(record.get("columns"), list) or not all(
            isinstance(record.get(k), dict) for k in ("data", "timing")
        ):
            raise CheckpointError(f"{record_path} lacks its columns, data or timing; {redo}")
        try:
            payload = metrics_path.read_bytes()
        except OSError as exc:
            raise CheckpointError(
                f"metrics of task {task.task_id} ({metrics_path}) cannot be read "
                f"({exc.strerror}); {redo}"
            ) from None
        if hashlib.sha256(payload).hexdigest() != record.get("metrics_sha256"):
            raise CheckpointError(
                f"metrics of task {task.task_id} ({metrics_path}) are corrupt or truncated "
                f"(SHA-256 differs from {record_path.name}); {redo}"
            )
        with np.load(io.BytesIO(payload), allow_pickle=False) as npz:
            metrics = {name: npz[name] for name in record["columns"]}
        return TaskResult(metrics=metrics, data=record["data"], timing=record["timing"])

    def save_error(self, task: Task, run_seed: int, message: str, traceback_text: str) -> Path:
        _, _, error_path = self._task_paths(task.task_id)
        record = {
            "task_id": task.task_id,
            "system": task.system,
            "condition": task.condition,
            "seed_index": task.seed_index,
            "run_seed": run_seed,
            "error": message,
            "traceback": traceback_text,
        }
        write_text(error_path, dumps_json(record), root=self.root)
        return error_path

    def checkpoint_base(self, task_id: str) -> Path:
        return self.checkpoints_dir / task_file_stem(task_id)

    # -- the stacked outputs -----------------------------------------------------------------

    def write_metrics(self, tasks: list[Task], results: dict[str, TaskResult]) -> None:
        """``metrics.parquet``: every task's rows, in task order, with system/condition/seed."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        tables = []
        for task in tasks:
            metrics = results[task.task_id].metrics
            rows = len(next(iter(metrics.values()))) if metrics else 0
            columns: dict[str, Any] = {
                "system": pa.array([task.system] * rows, pa.string()),
                "condition": pa.array([task.condition] * rows, pa.string()),
                "seed": pa.array(np.full(rows, task.seed_index, dtype=np.int64)),
            }
            for name, values in metrics.items():
                if name in columns:
                    raise ValueError(f"metrics column '{name}' is reserved for the runner")
                columns[name] = pa.array(values)
            tables.append(pa.table(columns))
        table = pa.concat_tables(tables, promote_options="default") if tables else pa.table({})
        write_stream(self.metrics_path, lambda f: pq.write_table(table, f), root=self.root)

    def write_summary(self, summary: dict[str, Any]) -> None:
        """``summary.json``, then ``outputs.json`` vouching for it and ``metrics.parquet``."""
        write_text(self.summary_path, dumps_json(summary), root=self.root)
        digests = {p.name: sha256_file(p) for p in (self.metrics_path, self.summary_path)}
        write_text(self.outputs_path, dumps_json(digests), root=self.root)

    def check_outputs(self) -> None:
        """``metrics.parquet`` and ``summary.json`` are the files ``outputs.json`` vouches for."""
        resume = f"rebuild them from the saved tasks with --resume {self.root}"
        digests = read_json(self.outputs_path, "output digests", resume)
        for path in (self.metrics_path, self.summary_path):
            try:
                ok = isinstance(digests, dict) and sha256_file(path) == digests.get(path.name)
            except OSError:
                ok = False
            if not ok:
                raise CheckpointError(f"{path} is missing, corrupt or truncated; {resume}")

    def mark_unfinished(self) -> None:
        text = "this run has not written its report yet\n"
        write_text(self.unfinished_path, text, root=self.root)

    def mark_finished(self) -> None:
        self.unfinished_path.unlink(missing_ok=True)

    def read_summary(self, drawing: bool = False) -> dict[str, Any]:
        """``summary.json`` of a finished run, or of one ``drawing`` its figures (its digest
        checked)."""
        if (self.unfinished_path.exists() and not drawing) or not self.summary_path.is_file():
            name = self.read_config()["experiment"]
            raise CheckpointError(
                f"{self.root} is an unfinished run (no report yet); "
                f"finish it with `hrlkit run {name} --resume {self.root}`"
            )
        self.check_outputs()
        return read_json(self.summary_path, "summary", f"resume with --resume {self.root}")


def _valid_inputs(inputs: Any) -> bool:
    if inputs is None:
        return True
    return isinstance(inputs, dict) and all(
        isinstance(entry, dict)
        and isinstance(entry.get("sha256"), str)
        and isinstance(entry.get("source"), str)
        and isinstance(entry.get("file"), str)
        and entry["file"] == task_file_stem(entry["file"])
        for entry in inputs.values()
    )
