"""The runner's fault battery: kills, corruptions, links, concurrent writers, a dead worker, a
full disk, SIGTERM and a lost Ray node against real ``hrlkit run`` / ``hrlkit report``
processes.

Every scenario runs the CLI (on the runner tests' toy experiment, ``tests/runner``) in fresh
interpreters and checks what a user would: the exit status, a one-line message without a
traceback, that no file outside the run directory changed, and that a resumed run ends
byte-identical (``metrics.parquet``; ``summary.json`` outside ``timing``) to a run that never
stopped. It prints a Markdown table (the README's runner section holds one) and exits 1 if a
scenario failed. The full-disk scenario mounts a small tmpfs and needs root (else "skipped").

    PYTHONPATH=src python scripts/fault_battery.py [--only WORD] [--keep DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TOY = ROOT / "tests" / "runner"
LAUNCH = (
    "import sys; from hrlkit.experiments import REGISTRY; "
    "REGISTRY['toy'] = ('toy_experiment:EXPERIMENT', 'a toy for the tests'); "
    "from hrlkit.cli import main; sys.argv[0] = 'hrlkit'; main()"
)
SETTINGS = ["seeds=2", "episodes=30", "draws=500", "sleep=0.03", "checkpoint_every=3"]
ENV = {
    **os.environ,
    "PYTHONPATH": os.pathsep.join([str(TOY), str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]),
}


class Failed(AssertionError):
    pass


def check(condition: bool, what: str) -> None:
    if not condition:
        raise Failed(what)


def hrlkit(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-c", LAUNCH, *args], env=ENV, text=True, start_new_session=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip


def run_cli(*args: str, timeout: float = 180) -> tuple[int, str]:
    process = hrlkit(*args)
    _, err = process.communicate(timeout=timeout)
    return process.returncode, err


def toy_args(*extra: str) -> list[str]:
    return ["run", "toy", *(a for s in (*SETTINGS, *extra) for a in ("--set", s)), "--quiet"]


def one_line_error(code: int, err: str, expect: str) -> str:
    lines = err.strip().splitlines()
    check(code == 2, f"exit {code}, not 2: {err.strip()[-300:]}")
    check(len(lines) == 1 and lines[0].startswith("error: "), f"not one line: {err[-300:]}")
    check("Traceback" not in err, "a traceback")
    check(expect in lines[0], f"message lacks {expect!r}: {lines[0]}")
    check("delete" not in lines[0].lower() or "config.json" not in lines[0], "advises deleting")
    return lines[0].removeprefix("error: ")


def summary_without_timing(run: Path) -> str:
    summary = json.loads((run / "summary.json").read_text())
    summary.pop("timing")
    return json.dumps(summary, sort_keys=True)


def same_as_reference(run: Path, reference: Path) -> None:
    check((run / "metrics.parquet").read_bytes() == (reference / "metrics.parquet").read_bytes(),
          "metrics.parquet differs from the reference")  # fmt: skip
    check(summary_without_timing(run) == summary_without_timing(reference), "summary differs")
    check(not (run / ".unfinished").exists(), "still marked unfinished")


def wait_until(predicate: Callable[[], bool], process: subprocess.Popen[str], what: str) -> None:
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        if predicate():
            return
        if process.poll() is not None:
            raise Failed(f"the run ended before {what}")
        time.sleep(0.01)
    raise Failed(f"timed out waiting for {what}")


def has_checkpoint(run: Path) -> bool:
    return any(not p.name.endswith(".progress.json") for p in (run / "checkpoints").glob("*.json"))


def store_rows(run: Path) -> list[tuple[str, str]]:
    """(task id, record) of every task in a run's store (read-only; none while it is missing
    or still being created)."""
    path = run / "tasks.sqlite"
    if not path.exists():
        return []
    try:
        with contextlib.closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True)) as db:
            return list(db.execute("SELECT task_id, record FROM results"))
    except sqlite3.Error:
        return []


def done_tasks(run: Path) -> int:
    return len(store_rows(run))


def edit_row(run: Path, task_id: str, change: Callable[[dict], None], digest: bool) -> None:
    """Edit one task's row of the store (``change`` gets record (a dict) and metrics); with
    ``digest`` the record's SHA-256 is recomputed, as a forger would."""
    with contextlib.closing(sqlite3.connect(run / "tasks.sqlite")) as db, db:
        record, old, metrics = db.execute(
            "SELECT record, record_sha256, metrics FROM results WHERE task_id = ?", (task_id,)
        ).fetchone()
        row = {"record": json.loads(record), "metrics": metrics}
        change(row)
        text = json.dumps(row["record"])
        new = hashlib.sha256(text.encode()).hexdigest() if digest else old
        db.execute(
            "UPDATE results SET record = ?, record_sha256 = ?, metrics = ? WHERE task_id = ?",
            (text, new, row["metrics"], task_id),
        )


def kill_group(process: subprocess.Popen[str]) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)
    process.communicate()


def children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(stat.parent.name))
        except (OSError, ValueError, IndexError):
            continue
    return out


class Battery:
    def __init__(self, work: Path) -> None:
        self.work = work
        self.rows: list[tuple[str, str, str, bool]] = []
        self.reference = work / "reference"
        code, err = run_cli(*toy_args(), "--out", str(self.reference), "--workers", "2")
        check(code == 0, f"the reference run failed: {err}")

    def fresh(self, name: str, workers: str = "2") -> Path:
        """A finished run, copied from the reference's settings (run anew, not copied)."""
        run = self.work / name
        code, err = run_cli(*toy_args(), "--out", str(run), "--workers", workers)
        check(code == 0, err)
        return run

    def scenario(self, name: str, expected: str, body: Callable[[], str]) -> None:
        try:
            observed, ok = body(), True
        except Failed as exc:
            observed, ok = f"FAILED: {exc}", False
        except Skipped as exc:
            observed, ok = f"skipped: {exc}", True
        self.rows.append((name, expected, observed, ok))
        print(f"{'ok  ' if ok else 'FAIL'} {name}: {observed}", file=sys.stderr, flush=True)

    # -- kills --------------------------------------------------------------------------------

    def kill_at(self, stage: str, when: Callable[[Path], bool], twice: bool = False) -> str:
        run = self.work / f"kill-{stage}"
        for attempt in range(2 if twice else 1):
            args = ["--out", str(run)] if attempt == 0 else ["--resume", str(run)]
            process = hrlkit(*toy_args(), *args, "--workers", "2")
            try:
                wait_until(lambda: when(run), process, stage)
            finally:
                kill_group(process)
        code, err = run_cli(*toy_args(), "--resume", str(run), "--workers", "2")
        check(code == 0, f"resume exit {code}: {err[-300:]}")
        same_as_reference(run, self.reference)
        return "resume exit 0, byte-identical"

    # -- corruptions ----------------------------------------------------------------------

    def corrupt(self, name: str, damage: Callable[[Path], None], command: str, expect: str) -> str:
        run = self.fresh(f"corrupt-{name}")
        damage(run)
        args = ["report", str(run)] if command == "report" else [
            *toy_args(), "--resume", str(run), "--workers", "1"]  # fmt: skip
        code, err = run_cli(*args)
        return one_line_error(code, err, expect)

    # -- links ----------------------------------------------------------------------------

    def planted_link(self, name: str, command: str) -> str:
        run = self.fresh(f"link-{name.replace('/', '-')}", workers="1")
        victim = self.work / f"victim-{name.replace('/', '-')}"
        victim.mkdir()
        (victim / "bashrc").write_text("echo mine\n")
        target = run / name
        if target.is_dir() or name == "tensorboard":
            shutil.rmtree(target, ignore_errors=True)
            target.symlink_to(victim, target_is_directory=True)
        else:
            target.unlink(missing_ok=True)
            target.symlink_to(victim / "bashrc")
        args = ["report", str(run)] if command == "report" else [
            *toy_args(), "--resume", str(run), "--workers", "1"]  # fmt: skip
        code, err = run_cli(*args)
        message = one_line_error(code, err, "symbolic link")
        check(sorted(p.name for p in victim.iterdir()) == ["bashrc"], "a file was added outside")
        check((victim / "bashrc").read_text() == "echo mine\n", "the link's target was written")
        return f"exit 2, target untouched: {message[:70]}…"


class Skipped(Exception):
    pass


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", help="run only scenarios whose name contains this")
    parser.add_argument("--keep", type=Path, help="work in this directory and keep it")
    args = parser.parse_args()
    work = args.keep or Path(tempfile.mkdtemp(prefix="hrlkit-faults-"))
    work.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    b = Battery(work)

    def only(name: str) -> bool:
        return args.only is None or args.only in name

    kills = {
        "a task checkpointed": has_checkpoint,
        "first task saved": lambda r: done_tasks(r) >= 1,
        "three tasks saved": lambda r: done_tasks(r) >= 3,
        "outputs being written": lambda r: (r / ".unfinished").exists(),
        "figures being drawn": lambda r: (r / "outputs.json").exists(),
    }
    for stage, when in kills.items():
        if only(f"SIGKILL {stage}"):
            b.scenario(f"SIGKILL of the process group, {stage}", "resume: identical",
                       lambda s=stage, w=when: b.kill_at(s.replace(" ", "-"), w))  # fmt: skip
    if only("SIGKILL twice"):
        b.scenario("SIGKILL twice (run, then its resume)", "resume: identical",
                   lambda: b.kill_at("twice", has_checkpoint, twice=True))  # fmt: skip

    def flip(path: Path) -> None:
        data = bytearray(path.read_bytes())
        data[len(data) // 2] ^= 0x01
        path.write_bytes(bytes(data))

    def truncate(path: Path) -> None:
        path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])

    def edit_config(change: Callable[[dict], None]) -> Callable[[Path], None]:
        def damage(run: Path) -> None:
            saved = json.loads((run / "config.json").read_text())
            change(saved)
            (run / "config.json").write_text(json.dumps(saved))

        return damage

    task = "flat/default/seed1"

    def copy_row(run: Path) -> None:
        record = dict(store_rows(run))[task]
        with contextlib.closing(sqlite3.connect(run / "tasks.sqlite")) as db, db:
            row = db.execute("SELECT record_sha256, metrics FROM results WHERE task_id = ?",
                             (task,)).fetchone()  # fmt: skip
            db.execute("UPDATE results SET record = ?, record_sha256 = ?, metrics = ? "
                       "WHERE task_id = 'flat/default/seed0'", (record, *row))  # fmt: skip

    def flip_in_file(run: Path) -> None:
        path = run / "tasks.sqlite"
        data = bytearray(path.read_bytes())
        data[data.index(f'"task_id": "{task}"'.encode()) + 20] ^= 0x01
        path.write_bytes(bytes(data))

    def half(data: bytes) -> bytes:
        return data[: len(data) // 2]

    def flipped(data: bytes) -> bytes:
        out = bytearray(data)
        out[len(out) // 2] ^= 0x01
        return bytes(out)

    # fmt: off
    corruptions: list[tuple[str, Callable[[Path], None], str, str]] = [
        ("task metrics truncated", lambda r: edit_row(
            r, task, lambda row: row.update(metrics=half(row["metrics"])), True),
         "resume", "corrupt"),
        ("task metrics bit flipped", lambda r: edit_row(
            r, task, lambda row: row.update(metrics=flipped(row["metrics"])), True),
         "resume", "corrupt"),
        ("task metrics empty", lambda r: edit_row(
            r, task, lambda row: row.update(metrics=b""), True), "resume", "corrupt"),
        ("task record edited", lambda r: edit_row(
            r, task, lambda row: row["record"]["timing"].update(seconds=1.0), False),
         "resume", "record is corrupt"),
        ("task record without data (digest forged)", lambda r: edit_row(
            r, task, lambda row: row["record"].pop("data"), True), "resume", "lacks"),
        ("task of seed 1 copied over seed 0", copy_row, "resume", "does not belong"),
        ("tasks.sqlite bit flipped in a record", flip_in_file, "resume", "record is corrupt"),
        ("tasks.sqlite truncated", lambda r: truncate(r / "tasks.sqlite"), "resume", "corrupt"),
        ("tasks.sqlite overwritten", lambda r: (r / "tasks.sqlite").write_bytes(b"x" * 8192),
         "resume", "corrupt"),
        ("config.json edited (noise.scale)",
         edit_config(lambda c: c["config"]["noise"].update(scale=2.0)), "resume", "edited"),
        ("config.json truncated", lambda r: truncate(r / "config.json"), "report", "restore"),
        ("config.json without experiment", edit_config(lambda c: c.pop("experiment")),
         "report", "no 'experiment'"),
        ("config.json run_seed -1", edit_config(lambda c: c.update(run_seed=-1)), "resume",
         "not an integer >= 0"),
        ("config.json run_seed \"0\"", edit_config(lambda c: c.update(run_seed="0")), "report",
         "not an integer"),
        ("metrics.parquet truncated", lambda r: truncate(r / "metrics.parquet"), "report",
         "metrics.parquet is missing, corrupt"),
        ("metrics.parquet bit flipped", lambda r: flip(r / "metrics.parquet"), "report",
         "metrics.parquet is missing, corrupt"),
        ("summary.json edited", lambda r: flip(r / "summary.json"), "report", "summary.json"),
        ("config.json a FIFO",
         lambda r: ((r / "config.json").unlink(), os.mkfifo(r / "config.json")), "report",
         "not a regular file"),
    ]
    # fmt: on
    for name, damage, command, expect in corruptions:
        if only(name):
            slug = name.split(" (")[0].replace(" ", "-").replace('"', "")
            b.scenario(
                f"{name} ({command})",
                "one-line error, exit 2",
                lambda n=slug, d=damage, c=command, e=expect: b.corrupt(n, d, c, e),
            )

    def checkpoint_flip() -> str:
        run = b.work / "corrupt-checkpoint"
        process = hrlkit(*toy_args(), "--out", str(run), "--workers", "1")
        try:
            wait_until(lambda: has_checkpoint(run), process, "a checkpoint")
        finally:
            kill_group(process)
        payload = next(p for p in (run / "checkpoints").glob("*.npz"))
        flip(payload)
        code, err = run_cli(*toy_args(), "--resume", str(run), "--workers", "1")
        check(code == 1 and "Traceback" not in err, f"exit {code}: {err[-300:]}")
        check("corrupt or truncated (SHA-256 mismatch)" in err, err[-300:])
        return "exit 1: that task failed, 'corrupt or truncated (SHA-256 mismatch)'"

    if only("checkpoint"):
        b.scenario("checkpoint payload bit flipped (resume)", "the task fails, never reused",
                   checkpoint_flip)  # fmt: skip

    def input_edited() -> str:
        source = b.work / "offset.txt"
        source.write_text("0.25\n")
        ref = b.work / "input-ref"
        code, err = run_cli(*toy_args(f"offset_file={source}"), "--out", str(ref), "--workers", "1")
        check(code == 0, err)
        run = b.work / "input-run"
        process = hrlkit(*toy_args(f"offset_file={source}"), "--out", str(run), "--workers", "1")
        try:
            wait_until(lambda: done_tasks(run) >= 1, process, "a task")
        finally:
            kill_group(process)
        source.write_text("5\n")
        code, err = run_cli(*toy_args(), "--resume", str(run), "--workers", "1")
        check(code == 0, err)
        same_as_reference(run, ref)
        copy = next((run / "inputs").iterdir())
        copy.write_text("6\n")
        code, err = run_cli("report", str(run))
        one_line_error(code, err, "was changed after the run started")
        return "resume read the copy (identical); an edited copy: exit 2"

    if only("input"):
        b.scenario("input file edited between start and resume", "the run's copy is used",
                   input_edited)  # fmt: skip

    for name, command in [("report.html", "report"), ("figures/return.png", "report"),
                          ("figures", "report"), ("tasks.sqlite", "resume"),
                          ("checkpoints", "resume"), ("tensorboard", "resume"),
                          ("config.json", "report")]:  # fmt: skip
        if only(f"link {name}"):
            b.scenario(f"link {name} → outside ({command})", "refused, target untouched",
                       lambda n=name, c=command: b.planted_link(n, c))  # fmt: skip

    def concurrent() -> str:
        run = b.work / "concurrent"
        first = hrlkit(*toy_args(), "--out", str(run), "--seed", "0", "--workers", "1")
        second = hrlkit(*toy_args(), "--out", str(run), "--seed", "1", "--workers", "1")
        (_, err1), (_, err2) = first.communicate(timeout=180), second.communicate(timeout=180)
        codes = sorted([first.returncode, second.returncode])
        check(codes == [0, 2], f"exit statuses {codes}: {err1[-200:]} {err2[-200:]}")
        loser = err1 if first.returncode else err2
        check("in use by another hrlkit process (pid" in loser
              or "already holds a run" in loser, loser)  # fmt: skip
        seeds = {json.loads(record)["run_seed"] for _, record in store_rows(run)}
        check(len(seeds) == 1, f"tasks of seeds {seeds} mixed")
        return f"one exit 0, one exit 2 ({loser.strip()[7:60]}…); one seed"

    def resume_twice() -> str:
        run = b.work / "resume-twice"
        first = hrlkit(*toy_args(), "--out", str(run), "--workers", "1")
        try:
            wait_until(lambda: has_checkpoint(run), first, "a checkpoint")
            code, err = run_cli(*toy_args(), "--resume", str(run), "--workers", "1")
            one_line_error(code, err, f"(pid {first.pid})")
        finally:
            kill_group(first)
        code, err = run_cli(*toy_args(), "--resume", str(run), "--workers", "1")
        check(code == 0 and f"left by pid {first.pid}" in err, err[-300:])
        same_as_reference(run, b.reference)
        return "second refused naming the pid; dead holder's lock taken over, identical"

    if only("concurrent"):
        b.scenario("two new runs, same --out, seeds 0 and 1", "one refused", concurrent)
        b.scenario("--resume while the run is alive, then after its SIGKILL", "refused; taken over",
                   resume_twice)  # fmt: skip

    def dead_worker() -> str:
        run = b.work / "dead-worker"
        process = hrlkit(*toy_args("seeds=4"), "--out", str(run), "--workers", "2")
        wait_until(lambda: has_checkpoint(run), process, "a checkpoint")
        workers = children(process.pid)
        check(bool(workers), "no pool workers")
        os.kill(max(workers), signal.SIGKILL)
        _, err = process.communicate(timeout=180)
        check(process.returncode == 0, f"exit {process.returncode}: {err[-300:]}")
        ref = b.work / "dead-worker-ref"
        code, err = run_cli(*toy_args("seeds=4"), "--out", str(ref), "--workers", "1")
        check(code == 0, err)
        same_as_reference(run, ref)
        return "pool rebuilt, lost tasks rerun; exit 0, identical to --workers 1"

    if only("worker"):
        b.scenario("SIGKILL of one pool worker", "no task fails", dead_worker)

    def full_disk() -> str:
        if os.geteuid() != 0 or not shutil.which("mount"):
            raise Skipped("needs root to mount a tmpfs")
        mount = b.work / "small-disk"
        mount.mkdir()
        if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)],
                          capture_output=True).returncode:  # fmt: skip
            raise Skipped("mount -t tmpfs failed")
        try:
            filler = mount / "filler"
            filler.write_bytes(b"\0" * (2 * 1024 * 1024 - 110 * 1024))
            run = mount / "run"
            settings = ("episodes=3000", "sleep=0", "draws=50", "checkpoint_every=1000")
            code, err = run_cli(*toy_args(*settings), "--out", str(run), "--workers", "1")
            message = one_line_error(code, err, "no space left on the device")
            check("--resume" in message, message)
            check(not list((run / "tasks").glob("*.error.json")), "a task was marked failed")
            filler.unlink()
            code, err = run_cli(*toy_args(*settings), "--resume", str(run), "--workers", "1")
            check(code == 0, err)
            ref = b.work / "full-disk-ref"
            code, err = run_cli(*toy_args(*settings), "--out", str(ref), "--workers", "1")
            same_as_reference(run, ref)
            return "exit 2, one line, no task FAILED; after freeing space resume identical"
        finally:
            subprocess.run(["umount", str(mount)], capture_output=True)

    if only("disk"):
        b.scenario("disk full while saving tasks", "one line; nothing marked failed", full_disk)

    def sigterm() -> str:
        run = b.work / "sigterm"
        process = hrlkit(*toy_args(), "--out", str(run), "--workers", "2")
        wait_until(lambda: has_checkpoint(run), process, "a checkpoint")
        workers = children(process.pid)
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=60)
        check(process.returncode == 143, f"exit {process.returncode}: {err[-300:]}")
        check(f"--resume {run}" in err, err)
        deadline = time.monotonic() + 10
        while any(Path(f"/proc/{w}").exists() for w in workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        alive = [w for w in workers if Path(f"/proc/{w}").exists()]
        check(not alive, f"orphaned workers {alive}")
        code, err = run_cli(*toy_args(), "--resume", str(run), "--workers", "2")
        check(code == 0, err)
        same_as_reference(run, b.reference)
        return "exit 143 with the resume hint, workers gone; resume identical"

    if only("SIGTERM"):
        b.scenario("SIGTERM to the leader", "stops like Ctrl-C", sigterm)

    def ray_node() -> str:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise Skipped("Ray is not installed") from None
        test = "tests/runner/test_run.py::test_a_ray_node_lost_mid_run_costs_no_result"
        done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-m", "slow", test],
                              cwd=ROOT, env=ENV, capture_output=True, text=True)  # fmt: skip
        check(done.returncode == 0, done.stdout[-500:])
        return "a task lost with its node reran from its checkpoint; identical to --workers 1"

    if only("Ray"):
        b.scenario("Ray node removed mid-run (3-node ray.cluster_utils.Cluster)",
                   "no task fails", ray_node)  # fmt: skip

    print("| scenario | expected | observed | |\n|---|---|---|---|")
    for name, expected, observed, ok in b.rows:
        text = observed.replace(str(b.work), "…")
        cell = (text if len(text) <= 110 else text[:107] + "…").replace("|", "\\|")
        print(f"| {name} | {expected} | {cell} | {'pass' if ok else '**FAIL**'} |")
    failed = sum(not ok for *_, ok in b.rows)
    print(f"\n{len(b.rows) - failed}/{len(b.rows)} passed in {time.monotonic() - start:.0f} s",
          file=sys.stderr)  # fmt: skip
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
