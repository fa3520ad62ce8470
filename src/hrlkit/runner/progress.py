"""Progress over tasks: a rich bar on a terminal, plain lines otherwise, nothing when quiet.

Running tasks report how far they are through their checkpoint object (a small JSON file beside
their checkpoint, so it works for every backend); the displays read those files and show each
running task's share done. All progress goes to stderr, so stdout carries only the results.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, TextIO

if TYPE_CHECKING:
    from rich.progress import TaskID

PROGRESS_SUFFIX = ".progress.json"  # beside a task's checkpoint, see TaskCheckpoint.progress


def running_tasks(directory: Path | None) -> dict[str, tuple[int, int]]:
    """{task file stem: (done, total)} of the tasks that reported progress in ``directory``."""
    out: dict[str, tuple[int, int]] = {}
    if directory is None or not directory.is_dir():
        return out
    for path in sorted(directory.glob("*" + PROGRESS_SUFFIX)):
        try:
            report = json.loads(path.read_text())
            out[path.name.removesuffix(PROGRESS_SUFFIX)] = (int(report["done"]),
                                                            int(report["total"]))  # fmt: skip
        except (OSError, ValueError, KeyError, TypeError):
            continue  # being replaced, or removed as the task finished
    return out


class TaskProgress(Protocol):
    def start(self, total: int, done: int, watch: Path | None = None) -> None: ...

    def advance(self, task_id: str, ok: bool, seconds: float) -> None: ...

    def close(self) -> None: ...


class QuietProgress:
    """Shows nothing (``--quiet``)."""

    def start(self, total: int, done: int, watch: Path | None = None) -> None:
        pass

    def advance(self, task_id: str, ok: bool, seconds: float) -> None:
        pass

    def close(self) -> None:
        pass


class PlainProgress:
    """One line per finished task, at most every ``interval`` seconds; failures always shown."""

    def __init__(self, stream: TextIO, interval: float = 2.0) -> None:
        self.stream = stream
        self.interval = interval
        self.total = self.done = self.failed = 0
        self._last = -float("inf")
        self._start = time.monotonic()
        self._watch: Path | None = None

    def start(self, total: int, done: int, watch: Path | None = None) -> None:
        self.total, self.done, self._watch = total, done, watch
        self._start = time.monotonic()
        resumed = f" ({done} already done)" if done else ""
        self._line(f"{total} tasks{resumed}")

    def advance(self, task_id: str, ok: bool, seconds: float) -> None:
        self.done += 1
        self.failed += not ok
        now = time.monotonic()
        if not ok or self.done == self.total or now - self._last >= self.interval:
            status = "done" if ok else "FAILED"
            failed = f", {self.failed} failed" if self.failed else ""
            elapsed = now - self._start
            running = ", ".join(
                f"{name} {done / max(total, 1):.0%}"
                for name, (done, total) in running_tasks(self._watch).items()
            )
            self._line(
                f"[{self.done}/{self.total}] {task_id} {status} in {seconds:.1f}s "
                f"({elapsed:.0f}s elapsed{failed})" + (f"; running: {running}" if running else "")
            )
            self._last = now

    def close(self) -> None:
        self.stream.flush()

    def _line(self, text: str) -> None:
        print(text, file=self.stream, flush=True)


class RichProgress:
    """A rich progress bar over tasks, with elapsed time and an estimate of what remains."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._progress = Progress(
            TextColumn("[bold]tasks"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            TextColumn("{task.description}"),
            console=Console(stderr=True),
            transient=False,
        )
        self._bar: TaskID | None = None
        self.failed = 0
        self._running: dict[str, TaskID] = {}
        self._stop = threading.Event()
        self._watcher: threading.Thread | None = None

    def start(self, total: int, done: int, watch: Path | None = None) -> None:
        self._progress.start()
        self._bar = self._progress.add_task("", total=total, completed=done)
        if watch is not None:
            self._watcher = threading.Thread(target=self._watch, args=(watch,), daemon=True)
            self._watcher.start()

    def _watch(self, directory: Path) -> None:
        """A bar per running task that reports progress, updated twice a second."""
        while not self._stop.wait(0.5):
            reports = running_tasks(directory)
            for name, (done, total) in reports.items():
                if name not in self._running:
                    self._running[name] = self._progress.add_task(name, total=total)
                self._progress.update(self._running[name], completed=done, total=total)
            for name in [n for n in self._running if n not in reports]:
                self._progress.remove_task(self._running.pop(name))

    def advance(self, task_id: str, ok: bool, seconds: float) -> None:
        assert self._bar is not None
        if not ok:
            self.failed += 1
            self._progress.console.print(f"[red]task {task_id} failed")
        failed = f"[red]{self.failed} failed[/] " if self.failed else ""
        self._progress.update(self._bar, advance=1, description=f"{failed}{task_id}")

    def close(self) -> None:
        self._stop.set()
        if self._watcher is not None:
            self._watcher.join()
        self._progress.stop()


def make_progress(quiet: bool, stream: TextIO | None = None) -> TaskProgress:
    """The right progress display for ``stream`` (stderr by default)."""
    stream = sys.stderr if stream is None else stream
    if quiet:
        return QuietProgress()
    if stream.isatty():
        return RichProgress()
    return PlainProgress(stream)
