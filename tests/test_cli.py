"""The ``hrlkit`` command line: help, speed, errors on one line, exit codes, run/report/compare."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest

from hrlkit.cli import main

RUNNER_TESTS = Path(__file__).resolve().parent / "runner"
sys.path.insert(0, str(RUNNER_TESTS))
from runner_helpers import cli_command, toy_pythonpath  # noqa: E402

SMALL = ["--set", "episodes=4", "--set", "draws=200", "--seeds", "2"]
# Not imported by ``import hrlkit.cli`` (Gymnasium and NumPy are: ``import hrlkit`` registers the
# envs with Gymnasium).
HEAVY = ("pydantic", "matplotlib", "pyarrow", "ray", "numba", "rich", "scipy", "mujoco")


@pytest.fixture
def toy(monkeypatch: pytest.MonkeyPatch) -> None:
    from hrlkit.experiments import REGISTRY

    monkeypatch.setitem(REGISTRY, "toy", ("toy_experiment:EXPERIMENT", "a toy for the tests"))
    monkeypatch.setenv("PYTHONPATH", toy_pythonpath())


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """Run ``main`` in this process: (exit status, stdout, stderr)."""
    try:
        main(list(args))
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    out, err = capsys.readouterr()
    return code, out, err


def _seconds(*args: str) -> tuple[float, subprocess.CompletedProcess[str]]:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, *args], capture_output=True, text=True)
    return time.perf_counter() - start, done


def test_help_is_fast_and_imports_nothing_heavy() -> None:
    # Under 0.5 s on an idle machine, about 0.2 s of it Gymnasium's own import; on a loaded one,
    # within 2.5 times that import measured in the same conditions.
    times, gymnasium_times = [], []
    for _ in range(5):
        seconds, done = _seconds("-m", "hrlkit.cli", "--help")
        times.append(seconds)
        assert done.returncode == 0 and "run" in done.stdout and "compare" in done.stdout
        gymnasium_times.append(_seconds("-c", "import gymnasium")[0])
    assert min(times) < max(0.5, 2.5 * min(gymnasium_times)), (times, gymnasium_times)
    probe = f"import sys, hrlkit.cli; print([m for m in {HEAVY!r} if m in sys.modules])"
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert loaded.stdout.strip() == "[]"


def test_version_and_list(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = cli(capsys, "--version")
    assert code == 0 and out.startswith("hrlkit 0.")
    code, out, _ = cli(capsys, "list")
    # names are padded to the longest one
    assert code == 0 and out.split()[:2] == ["q-example", "Schlötzer"] and "four-rooms" in out


def test_run_help_lists_every_config_field(
    toy: None, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from toy_experiment import ToyConfig

    from hrlkit.runner.config import iter_fields

    monkeypatch.setenv("COLUMNS", "250")
    code, out, _ = cli(capsys, "run", "toy", "--help")
    assert code == 0 and "--workers" in out and "--resume" in out
    for key, info in iter_fields(ToyConfig):
        line = next(line for line in out.splitlines() if f" {key} " in line)
        assert info.description in line, key
    assert (
        "(reward units)" in out
        and "slow [s]" in out
        and "100000" in out
        and "['flat', 'hier']" in out
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "toy", "--set", "episods=3"], "did you mean 'episodes'?"),
        (["run", "toy", "--set", "episodes"], "--set expects key=value, got 'episodes'"),
        (["run", "toy", "--seeds", "0"], "invalid value 0 for config field 'seeds'"),
        (["run", "toy", "--set", "noise.scale=-1"], "allowed: float >= 0.0 and <= 10.0"),
        (["run", "toyy"], "unknown experiment 'toyy'; did you mean 'toy'?"),
        (["run", "toy", "--workers", "0"], "--workers must be >= 1"),
        (["run", "toy", "--backend", "slurm", "--workers", "1"], "unknown --backend 'slurm'"),
        (["run"], "missing experiment NAME"),
    ],
)
def test_user_errors_exit_2_with_one_line(
    toy: None, capsys: pytest.CaptureFixture[str], tmp_path: Path, args: list[str], message: str
) -> None:
    code, _, err = cli(capsys, *args, "--out", str(tmp_path / "run"), "--quiet")
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err


def test_a_real_process_prints_one_line_and_no_traceback(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": toy_pythonpath()}
    done = subprocess.run(
        cli_command("run", "toy", "--set", "noise.scal=2", "--out", str(tmp_path / "r")),
        env=env, capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        "error: unknown config field 'noise.scal' in --set noise.scal=2; did you mean "
        "'noise.scale'? `hrlkit run NAME --help` lists the fields"
    ]
    assert not (tmp_path / "r").exists()


def test_run_report_compare_and_refusals(
    toy: None, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    one, two = tmp_path / "one", tmp_path / "two"
    code, out, _ = cli(capsys, "run", "toy", *SMALL, "--out", str(one), "--workers", "1", "-q")
    assert code == 0 and out.startswith("flat: mean final return")
    assert out.rstrip().endswith(f"run directory: {one}")
    code, _, _ = cli(
        capsys, "run", "toy", *SMALL, "--seed", "1", "--out", str(two), "--workers", "1", "-q"
    )
    assert code == 0

    before = (one / "summary.json").read_bytes()
    code, _, err = cli(capsys, "run", "toy", *SMALL, "--out", str(one), "-q")
    assert code == 2 and "already holds a run" in err and f"--resume {one}" in err
    assert (one / "summary.json").read_bytes() == before

    code, _, err = cli(capsys, "run", "toy", "--resume", str(one), "--set", "episodes=5", "-q")
    assert code == 2 and "differs from the saved run in episodes" in err

    code, out, _ = cli(capsys, "report", str(one))
    assert code == 0 and "report.html" in out

    monkeypatch.setenv("COLUMNS", "200")
    code, out, _ = cli(capsys, "compare", str(one), str(two))
    assert code == 0
    row = next(line for line in out.splitlines() if "systems.flat.mean_final" in line)
    assert len(row.split("│")) >= 4  # the key and one cell per run
    assert "timing" not in out

    code, _, err = cli(capsys, "report", str(tmp_path))
    assert code == 2 and "not an hrlkit run directory" in err


def test_failed_tasks_exit_1_naming_them(toy: None, tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": toy_pythonpath()}
    run = tmp_path / "f"
    args = ["run", "toy", *SMALL, "--set", "fail_seed=0", "--out", str(run), "--workers", "1"]
    done = subprocess.run(cli_command(*args), env=env, capture_output=True, text=True)
    assert done.returncode == 1
    assert "flat/default/seed0" in done.stderr and "hier/default/seed0" in done.stderr
    assert "Traceback" not in done.stderr
    assert (run / "tasks" / "flat__default__seed0.error.json").is_file()


def test_bench_calls_the_bench_module(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    calls: list[int | None] = []
    fake = types.ModuleType("hrlkit.bench")
    fake.main = calls.append  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "hrlkit.bench", fake)
    assert cli(capsys, "bench", "--steps", "1000")[0] == 0
    assert cli(capsys, "bench")[0] == 0
    assert calls == [1000, None]


def test_the_cli_runs_blas_on_one_thread_unless_told_otherwise():
    # the threads BLAS really uses in the process, and what worker processes inherit; importing
    # hrlkit alone leaves a library user's BLAS as it is
    code = (
        "import os, sys, hrlkit.cli; from threadpoolctl import threadpool_info as info; "
        "before = os.environ.get('OPENBLAS_NUM_THREADS', 'unset'); hrlkit.cli._one_blas_thread(); "
        "print(before, max(i['num_threads'] for i in info()), os.environ['OPENBLAS_NUM_THREADS'])"
    )
    blas = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    env = {k: v for k, v in os.environ.items() if k not in blas}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.split() == ["unset", "1", "1"]
    env["OPENBLAS_NUM_THREADS"] = "2"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.split() == ["2", "2", "2"]


def test_compare_names_the_differing_config_and_the_deltas(
    toy: None, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    one, two, three = tmp_path / "one", tmp_path / "two", tmp_path / "q"
    for out, extra in ((one, []), (two, ["--set", "noise.scale=0.5"])):
        args = ["run", "toy", *SMALL, *extra, "--out", str(out), "--workers", "1", "-q"]
        assert cli(capsys, *args)[0] == 0
    monkeypatch.setenv("COLUMNS", "100")
    code, out, _ = cli(capsys, "compare", str(one), str(two))
    assert code == 0
    assert "config fields that differ" in out and "noise.scale" in out
    row = next(line for line in out.splitlines() if "systems.flat.mean_final" in line)
    first, second = (float(v) for v in re.findall(r"-?\d+\.\d+(?= |$|\s*│)", row)[:2])
    assert f"({second - first:+.4g})" in row
    assert "episodes" not in out.split("headline numbers")[0]  # equal fields are not listed
    code, _, _ = cli(capsys, "run", "q-example", "--set", "steps=50", "--out", str(three), "-q")
    code, _, err = cli(capsys, "compare", str(one), str(three))
    assert code == 2 and "runs of one experiment" in err and "is q-example" in err


def test_resume_without_a_name_reads_the_experiment_from_the_directory(
    toy: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    for argv in (["toy", *SMALL, "--out", str(out)], ["--resume", str(out)]):
        with pytest.raises(SystemExit) as done:
            main(["run", *argv, "--workers", "1", "-q"])
        assert done.value.code in (None, 0)
        (out / "metrics.parquet").unlink()
    with pytest.raises(SystemExit) as info:
        main(["run", "q-example", "--resume", str(out), "-q"])
    assert info.value.code == 2 and "is a run of 'toy'" in capsys.readouterr().err
