"""TensorBoard event files of each task's learning curve, written live (``--tensorboard``).

Each task writes its own run, ``DIR/tensorboard/<system>/<condition>/seed<i>``, from the
process that runs it (a pool worker, a Ray worker, or the runner itself with ``--workers 1``),
with tensorboardX's ``EventsWriter`` (the file writer under its ``SummaryWriter``; neither
TensorFlow nor PyTorch needed): no writer is shared between processes. The runner hands the
task a :class:`TaskEvents` as its checkpoint's ``scalars`` (see
:func:`hrlkit.experiments.base.scalar_sink`); the task reports each point of its curve as it
makes it, ``scalars(step, {name: value}, x="trials")``, and each point reaches the disk within
:data:`FLUSH_SECONDS`, so ``tensorboard --logdir DIR/tensorboard`` shows the curves while the run
goes on. Each point is one event holding all its values, written in the task's own thread:
``SummaryWriter`` makes one event per value and passes each through a bounded multiprocessing
queue to a writer thread, which made ``animat``'s tasks 40-80% slower. Without
``--tensorboard`` the sink is None and a task does no work for it.

The x axis is the experiment's: trials (animat, standup), primitive env steps (taxi-maxq,
taxi-hexq, peng-traces, q-example, ham-maze, ham-parr) or episodes (four-rooms); the event file
says which in its text ``x_axis``. A task that reports no point (an experiment without live
reporting) has its numeric metrics columns written when it finishes, over env steps where the
metrics say how long each episode was (:func:`x_axis`), else over the row index.

A task's event directory is removed whenever the task starts, so a task run again (on resume,
or after its worker died) never leaves duplicate points; a task resumed from its checkpoint
reports again the points its checkpoint restored. Non-finite values are not written.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from hrlkit.errors import ConfigError
from hrlkit.runner.safeio import make_dirs, remove_tree
from hrlkit.runner.store import task_file_stem

#: seconds between flushes of a task's event file (tensorboardX's writer thread)
FLUSH_SECONDS = 2
#: per-episode step counts, in the order they are looked for, and the cumulative one
_LENGTHS = ("length", "steps")
_CUMULATIVE = "step_end"


def check_available() -> None:
    """A ConfigError telling how to install tensorboardX, if it is missing."""
    try:
        import tensorboardX  # noqa: F401
    except ImportError:
        raise ConfigError(
            "--tensorboard needs tensorboardX, which is not installed; "
            "pip install 'hrlkit[tensorboard]'"
        ) from None


def x_axis(metrics: Mapping[str, np.ndarray]) -> tuple[np.ndarray, str]:
    """The step of each metrics row and what it counts: env steps at the end of each episode,
    or the row index (episodes / trials) where the metrics do not say."""
    if _CUMULATIVE in metrics:
        return np.asarray(metrics[_CUMULATIVE], dtype=np.int64), "env steps"
    for name in _LENGTHS:
        if name in metrics and np.asarray(metrics[name]).dtype.kind in "iu":
            return np.cumsum(np.asarray(metrics[name], dtype=np.int64)), "env steps"
    rows = len(next(iter(metrics.values()))) if metrics else 0
    return np.arange(rows), "episodes"


def event_dir(root: Path, task_id: str) -> Path:
    """The event directory of task ``task_id`` below ``root`` (``DIR/tensorboard``)."""
    return root.joinpath(*(task_file_stem(part) for part in task_id.split("/")))


class TaskEvents:
    """One task's live event file: call it with each point of the task's curve.

    Creating it removes what an earlier attempt of the task wrote (through
    :func:`~hrlkit.runner.safeio.remove_tree`, never following a link), then starts a new
    event file; points are flushed to it at most :data:`FLUSH_SECONDS` after they come (a
    timer thread flushes the last ones); :meth:`close` flushes and closes it.
    """

    def __init__(self, root: Path, task_id: str, run_root: Path | None = None) -> None:
        """``root``: the runs' directory (``DIR/tensorboard``), inside ``run_root`` (default:
        ``root`` itself), below which no link is followed."""
        from tensorboardX.event_file_writer import EventsWriter
        from tensorboardX.proto.event_pb2 import Event

        run_root = Path(run_root) if run_root is not None else Path(root)
        self.directory = event_dir(Path(root), task_id)
        remove_tree(self.directory, root=run_root)
        make_dirs(self.directory, root=run_root)
        self._event = Event
        self._writer = EventsWriter(str(self.directory / "events"))
        self._lock = threading.Lock()
        self._flushed = time.monotonic()
        self._timer: threading.Timer | None = None
        self._closed = False
        self.points = 0
        self._unit: str | None = None

    def __call__(self, step: int, values: Mapping[str, Any], x: str) -> None:
        """Write ``values`` (name → number) at ``step``, which counts ``x`` (``"trials"``,
        ``"env steps"``, ``"episodes"``); NaN and ±inf are skipped."""
        if self._unit is None:
            from tensorboardX.summary import text

            self._unit = x
            self._write(
                self._event(wall_time=time.time(), step=0, summary=text("x_axis", f"step = {x}"))
            )
        event = self._event(wall_time=time.time(), step=int(step))
        add = event.summary.value.add
        for name, value in values.items():
            number = float(value)
            if math.isfinite(number):
                add(tag=name, simple_value=number)
        self._write(event)
        self.points += 1

    def _write(self, event: Any) -> None:
        with self._lock:
            self._writer.write_event(event)
            if time.monotonic() - self._flushed >= FLUSH_SECONDS:
                self._flush_locked()
            elif self._timer is None:  # the points of a quiet spell reach the disk too
                wait = FLUSH_SECONDS - (time.monotonic() - self._flushed)
                self._timer = threading.Timer(max(wait, 0.0), self._flush)
                self._timer.daemon = True
                self._timer.start()

    def _flush_locked(self) -> None:
        self._writer.flush()
        self._flushed = time.monotonic()

    def _flush(self) -> None:
        with self._lock:
            self._timer = None
            if not self._closed:
                self._flush_locked()

    def columns(self, metrics: Mapping[str, Any], x: str, step: str | None = None) -> None:
        """Report every row of ``metrics``' numeric columns at once: at the values of column
        ``step`` (not itself written), or at :func:`x_axis`'s steps if ``step`` is None."""
        if step is None:
            steps, _ = x_axis(metrics)
        else:
            steps = np.asarray(metrics[step])
        numeric = {
            name: np.asarray(column, dtype=np.float64)
            for name, column in metrics.items()
            if name != step and np.asarray(column).dtype.kind in "biuf"
        }
        for i, at in enumerate(steps.tolist()):
            self(at, {name: column[i] for name, column in numeric.items()}, x)

    def finish(self, metrics: Mapping[str, Any]) -> None:
        """At the end of the task: write its metrics columns if it reported no point."""
        if self.points == 0:
            self.columns(metrics, x_axis(metrics)[1])

    def close(self) -> None:
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None
            if not self._closed:
                self._closed = True
                self._writer.close()


@contextmanager
def task_events(run_root: Path, task_id: str, enabled: bool) -> Iterator[TaskEvents | None]:
    """The live event file of one task of the run in ``run_root`` (None if not ``enabled``),
    closed when the block ends, however it ends."""
    if not enabled:
        yield None
        return
    events = TaskEvents(Path(run_root) / "tensorboard", task_id, run_root=Path(run_root))
    try:
        yield events
    finally:
        events.close()


def write_task_events(root: Path, task_id: str, metrics: dict[str, np.ndarray]) -> Path:
    """Write one finished task's numeric metrics columns at once (replacing what the task
    wrote before); return its event directory."""
    events = TaskEvents(root, task_id)
    try:
        events.finish(metrics)
    finally:
        events.close()
    return events.directory
