"""Backends that run tasks: in-process, a local process pool, or a Ray cluster.

Every backend calls the same :func:`execute_task` on a picklable :class:`TaskSpec` and hands each
:class:`TaskOutcome` to a callback in the parent as soon as it arrives. A task's random stream
comes from ``Task.seed_sequence(run_seed)`` alone, so the results are the same whatever the
backend, the number of workers or the order tasks finish in.

Checkpoints and (``--tensorboard``) each task's event file are written by the worker into the
run directory, so on a multi-machine Ray cluster they need a filesystem shared with the driver
(without one they stay on the worker's node, at the run directory's path); results travel back
to the driver.

Tasks are submitted in a bounded window (a few per worker), so the parent's memory does not
grow with the number of tasks. A local worker that dies (killed, out of memory) breaks the
whole pool: the pool is rebuilt and the tasks it lost are run again (each at most
:data:`MAX_LOSSES` times; they resume from their checkpoints), as Ray retries its own. Pool
workers exit when the parent dies, so that no orphan keeps writing into the run directory.
"""

from __future__ import annotations

import functools
import importlib
import logging
import multiprocessing
import os
import signal
import socket
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from hrlkit.errors import ConfigError, StorageError
from hrlkit.experiments.base import Experiment, Task, TaskResult

Backend = Literal["local", "ray"]


@dataclass(frozen=True)
class TaskSpec:
    """Everything a worker needs to run one task, as plain picklable values."""

    experiment_path: str
    config: dict[str, Any]
    run_seed: int
    task: Task
    checkpoint_base: str
    run_hash: str
    run_root: str
    tensorboard: bool = False


@dataclass
class TaskOutcome:
    """A finished task: its result, or the error it raised. ``storage`` marks an error of the
    run directory (a full disk while checkpointing), not of the task: it stops the run."""

    task: Task
    result: TaskResult | None = None
    error: str | None = None
    traceback: str | None = None
    storage: bool = False


@functools.cache
def load_experiment(path: str) -> Experiment:
    """The experiment object at ``module:attribute`` (imported once per process)."""
    module, _, attribute = path.partition(":")
    return getattr(importlib.import_module(module), attribute)


def execute_task(spec: TaskSpec) -> TaskOutcome:
    """Run one task from its own Generator and checkpoint; never raises for a task's failure."""
    import numpy as np

    from hrlkit.runner.checkpoint import TaskCheckpoint
    from hrlkit.runner.tensorboard import task_events

    try:
        experiment = load_experiment(spec.experiment_path)
        config = experiment.Config.model_validate(spec.config)
        rng = np.random.default_rng(spec.task.seed_sequence(spec.run_seed))
        # --tensorboard: this process writes the task's own event file as the task reports
        with task_events(Path(spec.run_root), spec.task.task_id, spec.tensorboard) as events:
            checkpoint = TaskCheckpoint(
                Path(spec.checkpoint_base), spec.task.task_id, spec.run_hash,
                Path(spec.run_root), scalars=events,
            )  # fmt: skip
            start = time.perf_counter()
            result = experiment.run_task(config, spec.task, rng, checkpoint)
            result.timing = {**result.timing, "wall_seconds": time.perf_counter() - start}
            if events is not None:
                events.finish(result.metrics)
        return TaskOutcome(spec.task, result=result)
    except StorageError as exc:
        return TaskOutcome(spec.task, error=str(exc), storage=True)
    except Exception as exc:
        message = f"{type(exc).__name__}: {exc}".splitlines()[0]
        return TaskOutcome(spec.task, error=message, traceback=traceback.format_exc())


def _failed(spec: TaskSpec, exc: BaseException) -> TaskOutcome:
    text = "".join(traceback.format_exception(exc))
    message = f"worker failed: {type(exc).__name__}: {exc}".splitlines()[0]
    return TaskOutcome(spec.task, error=message, traceback=text)


def run_sequential(specs: Sequence[TaskSpec], on_done: Callable[[TaskOutcome], None]) -> None:
    for spec in specs:
        on_done(execute_task(spec))


#: How many times a task may be lost with a broken local pool before it counts as failed.
MAX_LOSSES = 3
#: Tasks in flight per worker (the submission window).
WINDOW_PER_WORKER = 2


def run_process_pool(
    specs: Sequence[TaskSpec], workers: int, on_done: Callable[[TaskOutcome], None]
) -> None:
    """A local pool of ``workers`` spawned processes (spawn: no inherited state, any OS)."""
    queue = deque(specs)
    losses: dict[str, int] = {}
    while queue:
        lost = _pool_round(queue, workers, on_done)
        for spec in lost:
            losses[spec.task.task_id] = losses.get(spec.task.task_id, 0) + 1
            if losses[spec.task.task_id] >= MAX_LOSSES:
                message = f"its worker died {MAX_LOSSES} times (killed, or out of memory?)"
                on_done(TaskOutcome(spec.task, error=message, traceback=message))
            else:
                queue.appendleft(spec)  # in their original order, before the rest


def _pool_round(
    queue: deque[TaskSpec], workers: int, on_done: Callable[[TaskOutcome], None]
) -> list[TaskSpec]:
    """Run tasks from ``queue`` on a new pool until it is empty or the pool breaks; return the
    tasks a broken pool lost (in their original order)."""
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=context,
        initializer=_init_worker,
        initargs=(os.getpid(),),
    )
    running: dict[Future[TaskOutcome], tuple[int, TaskSpec]] = {}
    order = 0
    broken = False
    try:
        while (queue or running) and not broken:
            while queue and len(running) < workers * WINDOW_PER_WORKER:
                try:
                    future = pool.submit(execute_task, queue[0])
                except BrokenProcessPool:
                    broken = True
                    break
                running[future] = (order, queue.popleft())
                order += 1
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in sorted(finished, key=lambda f: running[f][0]):
                try:
                    outcome = future.result()
                except BrokenProcessPool:
                    broken = True
                    continue
                running.pop(future)
                on_done(outcome)
        if broken:
            _terminate_workers(pool)
            return [spec for _, spec in sorted(running.values(), key=lambda item: item[0])]
    except BaseException:
        # Ctrl-C, SIGTERM or an error in the parent: stop the workers now rather than let them
        # finish results nobody will save; their checkpoints are atomic, so a resume picks
        # them up.
        _terminate_workers(pool)
        raise
    pool.shutdown()
    return []


def _init_worker(parent: int) -> None:
    """Workers leave Ctrl-C to the parent, which stops them (see run_process_pool), and exit
    as soon as the parent is gone (SIGKILL of the parent alone would orphan them)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _terminate_workers(pool: ProcessPoolExecutor) -> None:
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    for process in list((getattr(pool, "_processes", None) or {}).values()):  # private < 3.14
        process.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


#: Seconds to wait for a Ray cluster given by ``--address`` to answer.
RAY_CONNECT_TIMEOUT = 20.0


def _check_reachable(address: str) -> None:
    """A ConfigError within :data:`RAY_CONNECT_TIMEOUT` s if ``host:port`` does not answer
    (``ray.init`` would wait minutes); ``auto`` and ``local`` are left to Ray."""
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=RAY_CONNECT_TIMEOUT).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ConfigError(
            f"--address {address}: no Ray cluster answers there ({reason}); start one with "
            "`ray start --head` or check the address"
        ) from None


def run_ray(
    specs: Sequence[TaskSpec],
    workers: int | None,
    address: str | None,
    on_done: Callable[[TaskOutcome], None],
) -> None:
    """Ray tasks on the cluster at ``address``, or on a new local cluster of ``workers`` CPUs
    (never a cluster that happens to be registered on this machine)."""
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "--backend ray needs Ray, which is not installed; pip install 'hrlkit[ray]'"
        ) from None
    started = not ray.is_initialized()
    if started:
        main = threading.current_thread() is threading.main_thread()
        on_sigterm = signal.getsignal(signal.SIGTERM) if main else None
        try:
            if address:
                _check_reachable(address)
                ray.init(address=address, logging_level=logging.WARNING)
            else:
                ray.init(
                    address="local",
                    num_cpus=workers,
                    include_dashboard=False,
                    logging_level=logging.WARNING,
                )
        except ConnectionError as exc:
            raise ConfigError(f"--address {address}: cannot reach a Ray cluster ({exc})") from None
        finally:
            if main:  # ray.init installs its own SIGTERM handler (sys.exit); keep the runner's
                signal.signal(signal.SIGTERM, on_sigterm)
    try:
        remote = ray.remote(num_cpus=1)(execute_task)
        window = max(1, int(ray.cluster_resources().get("CPU", 1))) * WINDOW_PER_WORKER
        queue = deque(specs)
        pending: dict[Any, TaskSpec] = {}
        while queue or pending:
            while queue and len(pending) < window:
                spec = queue.popleft()
                pending[remote.remote(spec)] = spec
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                spec = pending.pop(ref)
                try:
                    outcome = ray.get(ref)
                except Exception as exc:  # the worker process died (after Ray's retries)
                    outcome = _failed(spec, exc)
                on_done(outcome)
    finally:
        if started:
            ray.shutdown()


def worker_count(workers: int | None) -> int:
    """The number of local workers ``--workers`` asks for (None: every core)."""
    return workers if workers is not None else (os.cpu_count() or 1)


def run_tasks(
    specs: Sequence[TaskSpec],
    on_done: Callable[[TaskOutcome], None],
    *,
    backend: Backend = "local",
    workers: int | None = None,
    address: str | None = None,
) -> None:
    """Run ``specs`` on ``backend``; ``workers=None`` means all cores; 1 means in-process."""
    if backend == "ray":
        run_ray(specs, workers, address, on_done)
        return
    if backend != "local":
        raise ConfigError(f"unknown --backend '{backend}'; use local or ray")
    if address is not None:
        raise ConfigError("--address is for --backend ray; drop it or add --backend ray")
    count = min(worker_count(workers), len(specs))
    if count <= 1:
        run_sequential(specs, on_done)
    else:
        run_process_pool(specs, count, on_done)
