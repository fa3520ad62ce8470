"""Run directories that cannot be subverted, mixed or silently corrupted (issue 14).

Each test here failed on the runner before the fix: writes followed planted links, resumed
tasks were not tied to the config or seed, input files were re-read by path, corrupt files
gave tracebacks, a kill while drawing looked finished, a dead worker failed every task.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from runner_helpers import edit_task, forget_task, saved_tasks, without_timing

from hrlkit.errors import CheckpointError, ConfigError, StorageError
from hrlkit.runner.run import default_run_dir, report_run, run_experiment
from hrlkit.runner.store import RunDir

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX links, modes, signals")

SMALL = ["seeds=2", "episodes=6", "draws=500"]


def _run(toy: str, out: Path, *extra: str, **kw: object):
    return run_experiment(toy, overrides=[*SMALL, *extra], out=out, workers=1, **kw)


def _interrupt(run: Path, task: str = "hier/default/seed1") -> None:
    """Make a finished run look like one killed before its last task and its outputs."""
    for name in ("metrics.parquet", "summary.json", "outputs.json", "report.html"):
        (run / name).unlink()
    forget_task(run, task)


def _one_line(exc: BaseException) -> str:
    message = str(exc)
    assert "\n" not in message
    return message


# -- 1. links --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "planted", ["figures/return.png", "report.html", "figures", "tasks.sqlite"]
)
def test_report_and_resume_refuse_planted_links(toy: str, tmp_path: Path, planted: str) -> None:
    run = _run(toy, tmp_path / "r").run_dir
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "bashrc").write_text("mine\n")
    target = run / planted
    if target.is_dir():
        os.rename(target, tmp_path / "moved")
        target.symlink_to(victim, target_is_directory=True)
    else:
        target.unlink()
        target.symlink_to(victim / "bashrc")
    with pytest.raises(StorageError, match=rf"{planted} is a symbolic link") as info:
        report_run(run)
    _one_line(info.value)
    with pytest.raises(StorageError, match="symbolic link"):
        run_experiment(toy, resume=run, workers=1)
    assert sorted(p.name for p in victim.iterdir()) == ["bashrc"]
    assert (victim / "bashrc").read_text() == "mine\n"


def test_a_path_in_a_sent_config_is_never_read(tmp_path: Path) -> None:
    from hrlkit.experiments.animat import AnimatConfig

    run = RunDir(tmp_path / "sent")
    run.root.mkdir()
    config = AnimatConfig(map="/etc/passwd").model_dump(mode="json")
    run.write_config({"experiment": "animat", "run_seed": 0, "config": config, "inputs": {}})
    with pytest.raises(CheckpointError, match="holds no copy") as info:
        run_experiment("animat", resume=run.root, workers=1)
    assert "root:x" not in _one_line(info.value) and "/bin/" not in str(info.value)


# -- 2. task records tied to config, task and seed --------------------------------------------


def test_an_edited_config_is_refused_on_resume(toy: str, tmp_path: Path) -> None:
    run = _run(toy, tmp_path / "r").run_dir
    _interrupt(run)
    path = run / "config.json"
    saved = json.loads(path.read_text())
    saved["config"]["noise"]["scale"] = 2.0
    path.write_text(json.dumps(saved))
    with pytest.raises(CheckpointError, match="edited after the run started") as info:
        run_experiment(toy, resume=run, workers=1)
    assert "delete" not in _one_line(info.value)
    # ... and with its hash recomputed too: the saved tasks were computed with scale 1.0
    del saved["format"], saved["config_hash"]
    RunDir(run).write_config(saved)
    with pytest.raises(CheckpointError, match="computed with another config"):
        run_experiment(toy, resume=run, workers=1)


def test_a_task_copied_over_another_is_refused(toy: str, tmp_path: Path) -> None:
    run = _run(toy, tmp_path / "r").run_dir
    _interrupt(run)
    copied: dict = {}
    edit_task(run, "flat/default/seed1", copied.update)
    edit_task(run, "flat/default/seed0", lambda row: row.update(copied, task_id=row["task_id"]))
    with pytest.raises(CheckpointError, match=r"task flat/default/seed0 in .* does not belong"):
        run_experiment(toy, resume=run, workers=1)


# -- 4. inputs by content ---------------------------------------------------------------------


def test_input_files_are_copied_hashed_and_read_from_the_copy(toy: str, tmp_path: Path) -> None:
    offset = tmp_path / "offset.txt"
    offset.write_text("0.5\n")
    reference = _run(toy, tmp_path / "ref", f"offset_file={offset}").run_dir
    run = _run(toy, tmp_path / "r", f"offset_file={offset}").run_dir
    saved = json.loads((run / "config.json").read_text())
    entry = saved["inputs"]["offset_file"]
    assert (
        entry["source"] == str(offset) and (run / "inputs" / entry["file"]).read_text() == "0.5\n"
    )
    _interrupt(run)
    offset.write_text("9\n")  # the user edits the file between the start and the resume
    run_experiment(toy, resume=run, workers=1)
    assert (run / "metrics.parquet").read_bytes() == (reference / "metrics.parquet").read_bytes()
    other = _run(toy, tmp_path / "other", f"offset_file={offset}").run_dir
    assert json.loads((other / "config.json").read_text())["config_hash"] != saved["config_hash"]
    (run / "inputs" / entry["file"]).write_text("7\n")
    with pytest.raises(CheckpointError, match="was changed after the run started"):
        report_run(run)


# -- 5. one-line errors for corrupt files -----------------------------------------------------


def _half(data: bytes) -> bytes:
    return data[: len(data) // 2]


def _flipped(data: bytes) -> bytes:
    out = bytearray(data)
    out[len(out) // 2] ^= 0x01
    return bytes(out)


def _truncate(p: Path) -> None:
    p.write_bytes(_half(p.read_bytes()))


def _flip(p: Path) -> None:
    p.write_bytes(_flipped(p.read_bytes()))


def _edit_without_digest(row: dict) -> None:
    row["record"]["data"]["mean"] = 1.0
    row["record"] = json.dumps(row["record"])  # its SHA-256 left as it was


def _raw_record(text: str):
    def change(row: dict) -> None:
        row["record"] = text
        row["record_sha256"] = hashlib.sha256(text.encode()).hexdigest()

    return change


@pytest.mark.parametrize(
    ("damage", "match"),
    [
        (lambda row: row.update(metrics=_half(row["metrics"])), "corrupt or truncated"),
        (lambda row: row.update(metrics=_flipped(row["metrics"])), "corrupt or truncated"),
        (lambda row: row.update(metrics=b""), "corrupt or truncated"),
        (lambda row: row.update(metrics="text"), "corrupt or truncated"),
        (_edit_without_digest, "record is corrupt"),
        (lambda row: row["record"].pop("data"), "lacks its columns, data or timing"),
        (_raw_record("{"), "record is not JSON"),
        (_raw_record("[]"), "is not a task record"),
    ],
)
def test_a_damaged_task_is_one_line_naming_it(toy: str, tmp_path: Path, damage, match) -> None:
    run = _run(toy, tmp_path / "r").run_dir
    _interrupt(run)
    edit_task(run, "flat/default/seed1", damage)
    with pytest.raises(CheckpointError, match=match) as info:
        run_experiment(toy, resume=run, workers=1)
    assert "flat/default/seed1" in _one_line(info.value)


def _flip_in_record(p: Path) -> None:
    """Flip a bit of flat/default/seed1's record inside the database file."""
    data = bytearray(p.read_bytes())
    data[data.index(b'"task_id": "flat/default/seed1"') + 20] ^= 0x01
    p.write_bytes(bytes(data))


def _flip_in_metrics(p: Path) -> None:
    """Flip a bit inside the last-saved task's metrics (an .npz: a zip) in the database."""
    data = bytearray(p.read_bytes())
    data[data.rindex(b"PK\x03\x04") + 60] ^= 0x01
    p.write_bytes(bytes(data))


@pytest.mark.parametrize(
    "damage", [_truncate, _flip_in_record, _flip_in_metrics, lambda p: p.write_bytes(b"x" * 4096)]
)
def test_a_damaged_store_is_one_line(toy: str, tmp_path: Path, damage) -> None:
    run = _run(toy, tmp_path / "r").run_dir
    _interrupt(run)
    damage(run / "tasks.sqlite")
    with pytest.raises((CheckpointError, StorageError)) as info:
        run_experiment(toy, resume=run, workers=1)
    message = _one_line(info.value)
    assert ("tasks.sqlite" in message and "corrupt" in message) or "differs" in message


def test_a_run_directory_of_the_previous_format_is_one_line(toy: str, tmp_path: Path) -> None:
    run = _run(toy, tmp_path / "r").run_dir
    saved = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**saved, "format": "hrlkit-run/2"}))
    with pytest.raises(CheckpointError, match=r"hrlkit-run/2.*another hrlkit version") as info:
        report_run(run)
    _one_line(info.value)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda c: c.pop("experiment"), "no 'experiment' name"),
        (lambda c: c.pop("run_seed"), "'run_seed' None, not an integer"),
        (lambda c: c.update(run_seed="0"), "'run_seed' '0', not an integer"),
        (lambda c: c.update(run_seed=-1), "'run_seed' -1, not an integer >= 0"),
    ],
)
def test_a_damaged_config_is_one_line_and_never_advises_deleting(
    toy: str, tmp_path: Path, edit, match
) -> None:
    run = _run(toy, tmp_path / "r").run_dir
    saved = json.loads((run / "config.json").read_text())
    edit(saved)
    (run / "config.json").write_text(json.dumps(saved))
    for call in (lambda: run_experiment(toy, resume=run, workers=1), lambda: report_run(run)):
        with pytest.raises(CheckpointError, match=match) as info:
            call()
        assert "delete" not in _one_line(info.value) and "restore" in str(info.value)
    (run / "config.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="unreadable or corrupt") as info:
        report_run(run)
    assert "delete" not in _one_line(info.value)
    source, target = str(info.value).split("(cp ")[1].split(")")[0].split(" ")
    Path(target).write_bytes(Path(source).read_bytes())  # the advice given
    report_run(run)


def test_a_truncated_metrics_file_is_one_line_in_report(toy: str, tmp_path: Path) -> None:
    run = _run(toy, tmp_path / "r").run_dir
    _truncate(run / "metrics.parquet")
    with pytest.raises(CheckpointError, match=r"metrics\.parquet is missing, corrupt") as info:
        report_run(run)
    assert "--resume" in _one_line(info.value)
    run_experiment(toy, resume=run, workers=1)  # rebuilt from the saved tasks
    report_run(run)


def test_a_dangling_link_as_out_is_one_line(toy: str, tmp_path: Path) -> None:
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    with pytest.raises(ConfigError, match="symbolic link to nothing"):
        _run(toy, tmp_path / "dangling")


def test_a_full_disk_stops_the_run_without_failing_a_task(
    toy: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hrlkit.runner.store import TaskStore

    reference = _run(toy, tmp_path / "ref").run_dir
    real_put, calls = TaskStore.put, []

    def put(self, task_id: str, record: str, metrics: bytes) -> None:
        calls.append(task_id)
        if len(calls) == 3:  # two tasks fit; then the database may not grow: SQLITE_FULL
            pages = self._db.execute("PRAGMA page_count").fetchone()[0]
            self._db.execute(f"PRAGMA max_page_count = {pages}")
        real_put(self, task_id, record, metrics + bytes(8192) if len(calls) >= 3 else metrics)

    monkeypatch.setattr(TaskStore, "put", put)
    with pytest.raises(StorageError, match="no space left on the device") as info:
        _run(toy, tmp_path / "r")
    assert "--resume" in _one_line(info.value)
    assert len(saved_tasks(tmp_path / "r")) == 2
    monkeypatch.setattr(TaskStore, "put", real_put)
    run = tmp_path / "r"
    assert not list((run / "tasks").glob("*.error.json"))
    run_experiment(toy, resume=run, workers=1)
    assert (run / "metrics.parquet").read_bytes() == (reference / "metrics.parquet").read_bytes()


def test_a_full_disk_while_checkpointing_stops_the_run(
    toy: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hrlkit.runner.checkpoint import TaskCheckpoint

    def full(self, state):
        raise StorageError(f"no space left on the device to write {self.sidecar}; free some space")

    monkeypatch.setattr(TaskCheckpoint, "save", full)
    with pytest.raises(StorageError, match=r"no space left .* then continue with --resume"):
        _run(toy, tmp_path / "r")
    assert not list((tmp_path / "r" / "tasks").glob("*"))


# -- 6. durability ----------------------------------------------------------------------------


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="names fds through /proc")
def test_task_files_and_their_directory_are_fsynced(
    toy: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real_fsync, synced = os.fsync, set()

    def fsync(fd: int) -> None:
        synced.add(Path(os.readlink(f"/proc/self/fd/{fd}")))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    run = _run(toy, tmp_path / "r").run_dir.resolve()
    # a file is fsynced under its temporary name .<name>.<random>.tmp, then renamed over <name>;
    # then its directory is fsynced
    files = {p.parent / p.name[1:].rsplit(".", 2)[0] for p in synced if p.suffix == ".tmp"}
    assert {run / "metrics.parquet", run / "summary.json", run / "config.json"} <= files
    assert {run, run / "checkpoints"} <= synced
    # tasks are committed to the store, which SQLite fsyncs itself: WAL, synchronous=FULL
    store = RunDir(run).store
    try:
        assert store._db.execute("PRAGMA journal_mode").fetchone() == ("wal",)
        assert store._db.execute("PRAGMA synchronous").fetchone() == (2,)  # FULL
    finally:
        store.close()


def test_stale_temporaries_are_removed_on_resume(toy: str, tmp_path: Path) -> None:
    run = _run(toy, tmp_path / "r").run_dir
    _interrupt(run)
    stale = run / "checkpoints" / ".hier__default__seed1.npz.0123456789ab.tmp"
    stale.write_bytes(b"PK")
    run_experiment(toy, resume=run, workers=1)
    assert not stale.exists()


def test_a_kill_while_drawing_leaves_an_unfinished_run(
    toy: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from toy_experiment import Toy

    from hrlkit.runner.report import compare_table

    def killed(self, config, run_dir):
        raise KeyboardInterrupt

    reference = _run(toy, tmp_path / "ref").run_dir
    with monkeypatch.context() as patch:
        patch.setattr(Toy, "figures", killed)
        with pytest.raises(KeyboardInterrupt):
            _run(toy, tmp_path / "r")
    run = tmp_path / "r"
    assert (run / "summary.json").exists() and not (run / "report.html").exists()
    with pytest.raises(CheckpointError, match="unfinished run"):
        compare_table([reference, run])
    outcome = run_experiment(toy, resume=run, workers=1)
    assert outcome.summary is not None and (run / "report.html").exists()
    compare_table([reference, run])
    assert without_timing(run) == without_timing(reference)


# -- 7. a dead local worker -------------------------------------------------------------------


def test_a_dead_worker_is_replaced_and_its_tasks_rerun(toy: str, tmp_path: Path) -> None:
    settings = ["seeds=4", "episodes=6", "draws=500"]
    reference = run_experiment(toy, overrides=settings, out=tmp_path / "ref", workers=1)
    marker = tmp_path / "died"
    outcome = run_experiment(
        toy, overrides=[*settings, f"die_once={marker}"], out=tmp_path / "r", workers=2
    )
    assert marker.exists() and outcome.failed == {}
    assert (outcome.run_dir / "metrics.parquet").read_bytes() == (
        reference.run_dir / "metrics.parquet"
    ).read_bytes()


# -- small ------------------------------------------------------------------------------------


def test_files_follow_the_umask(toy: str, tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        run = _run(toy, tmp_path / "r").run_dir
    finally:
        os.umask(old)
    for path in (run / "config.json", run / "tasks.sqlite"):
        assert path.stat().st_mode & 0o777 == 0o644


def test_runs_started_in_the_same_second_get_distinct_directories(tmp_path: Path) -> None:
    first, second = default_run_dir("toy", tmp_path), default_run_dir("toy", tmp_path)
    assert first != second and first.is_dir() and second.is_dir()


def test_tensorboard_paths_stay_inside(tmp_path: Path) -> None:
    pytest.importorskip("tensorboard")
    from hrlkit.runner.tensorboard import write_task_events

    (tmp_path / "tb").mkdir()
    directory = write_task_events(tmp_path / "tb", "../../x/seed0", {"r": np.arange(3.0)})
    assert directory.resolve().is_relative_to((tmp_path / "tb").resolve())


def test_tasks_are_submitted_in_a_bounded_window(
    toy: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from concurrent.futures import ProcessPoolExecutor

    from hrlkit.runner import execute

    submitted, finished, most = [0], [0], [0]
    real_submit = ProcessPoolExecutor.submit

    def submit(self, fn, *args, **kwargs):
        submitted[0] += 1
        most[0] = max(most[0], submitted[0] - finished[0])
        return real_submit(self, fn, *args, **kwargs)

    real_round = execute._pool_round

    def counting_round(queue, workers, on_done):
        def done(outcome):
            finished[0] += 1
            on_done(outcome)

        return real_round(queue, workers, done)

    monkeypatch.setattr(ProcessPoolExecutor, "submit", submit)
    monkeypatch.setattr(execute, "_pool_round", counting_round)
    outcome = run_experiment(
        toy, overrides=["seeds=15", "episodes=2", "draws=10"], out=tmp_path / "r", workers=2
    )
    assert outcome.summary is not None and submitted[0] == 30
    assert most[0] == 2 * execute.WINDOW_PER_WORKER


def test_compare_refuses_a_fifo_config_instead_of_blocking(toy: str, tmp_path: Path) -> None:
    from hrlkit.runner.report import compare_table

    run = _run(toy, tmp_path / "r").run_dir
    other = _run(toy, tmp_path / "o").run_dir
    (run / "config.json").unlink()
    os.mkfifo(run / "config.json")
    with pytest.raises(CheckpointError, match="is not a regular file"):
        compare_table([other, run])


def test_an_invalid_sent_config_is_one_line_in_report(toy: str, tmp_path: Path) -> None:
    run = _run(toy, tmp_path / "r").run_dir
    saved = json.loads((run / "config.json").read_text())
    saved["config"]["episodes"] = "many"
    del saved["format"], saved["config_hash"]
    RunDir(run).write_config(saved)  # hash recomputed: only validation can catch it
    with pytest.raises(ConfigError, match="'episodes'") as info:
        report_run(run)
    _one_line(info.value)


def test_a_sweeps_input_files_are_copied_and_read_from_the_copy(toy: str, tmp_path: Path) -> None:
    from hrlkit.experiments.sweep import make_sweep

    offset, other = tmp_path / "offset.txt", tmp_path / "other.txt"
    offset.write_text("0.5\n")
    other.write_text("2\n")
    grid = ["noise.scale=1.0,2.0", f"offset_file={offset},{other}"]
    sweep = make_sweep(toy, grid=grid, overrides=[*SMALL, f"offset_file={offset}"])
    reference = run_experiment("sweep", base=sweep, out=tmp_path / "ref", workers=1).run_dir
    run = run_experiment("sweep", base=sweep, out=tmp_path / "r", workers=1).run_dir
    inputs = json.loads((run / "config.json").read_text())["inputs"]
    assert sorted(inputs) == ["base.offset_file", *(f"settings.{i}.offset_file" for i in range(4))]
    assert {inputs[f"settings.{i}.offset_file"]["source"] for i in range(4)} == {
        str(offset),
        str(other),
    }
    for name in ("metrics.parquet", "summary.json", "outputs.json", "report.html"):
        (run / name).unlink()
    forget_task(run, "flat/s0000.default/seed1")
    forget_task(run, "hier/s0003.default/seed0")
    offset.write_text("9\n")  # edited after the sweep started: the resumed sweep uses the copy
    other.write_text("9\n")
    run_experiment("sweep", resume=run, workers=1)
    assert (run / "metrics.parquet").read_bytes() == (reference / "metrics.parquet").read_bytes()
    assert without_timing(run) == without_timing(reference)
    edited = run_experiment("sweep", base=sweep, out=tmp_path / "edited", workers=1).run_dir
    assert (edited / "metrics.parquet").read_bytes() != (reference / "metrics.parquet").read_bytes()
