"""The ``hrlkit`` command line.

Importing this module imports only Typer (and, through ``import hrlkit``, Gymnasium and NumPy for
the env registration): pydantic, matplotlib, pyarrow, Numba and Ray are imported inside the
commands, so that ``hrlkit --help`` answers at once. ``import hrlkit`` sets the BLAS threads.
"""

from __future__ import annotations

import os
import signal
import sys
import warnings
from pathlib import Path
from typing import Annotated

import typer

from hrlkit import __version__
from hrlkit.errors import ConfigError, HrlkitError, HrlkitWarning

app = typer.Typer(
    name="hrlkit",
    help="Hierarchical reinforcement learning: run the published experiments and inspect results.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _one_blas_thread() -> None:
    """BLAS on one thread per process for the commands that compute, unless the user set a
    thread count: the runner uses the cores (one task per core), and threaded BLAS would
    oversubscribe them (a 276 × 276 solve: 8 ms instead of 0.7 ms on 2 cores) and make the last
    digits of results depend on the thread count. Worker processes inherit the variables; this
    process, whose NumPy is already loaded, is limited through threadpoolctl."""
    if any(var in os.environ for var in BLAS_THREAD_VARIABLES):
        return
    for var in BLAS_THREAD_VARIABLES:
        os.environ[var] = "1"
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"hrlkit {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Show the version.")
    ] = False,
) -> None:
    """Hierarchical reinforcement learning: run the published experiments and inspect results."""


@app.command("list")
def list_experiments() -> None:
    """List the experiments `hrlkit run NAME` takes."""
    from hrlkit.experiments import REGISTRY

    width = max((len(name) for name in REGISTRY), default=0)
    for name, (_, description) in REGISTRY.items():
        typer.echo(f"{name:<{width}}  {description}")


def _print_config_fields(name: str) -> None:
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    from hrlkit.experiments import get_experiment
    from hrlkit.runner.config import describe_type, iter_fields

    experiment = get_experiment(name)
    table = Table(title=f"{name}: {experiment.title} — config fields (--set KEY=VALUE)")
    for column in ("field", "type", "default", "description"):
        table.add_column(column, overflow="fold")
    try:
        defaults = experiment.Config().model_dump(mode="json")
    except ValueError:  # a field without a default: show what each field declares
        defaults = {}
    for key, info in iter_fields(experiment.Config):
        value: object = defaults
        for part in key.split("."):
            value = value.get(part, "required") if isinstance(value, dict) else "required"
        if not defaults and not info.is_required():
            value = info.get_default(call_default_factory=True)
        cells = (key, describe_type(info), repr(value), info.description or "")
        table.add_row(*(Text(cell) for cell in cells))  # Text: "[s]" is a unit, not markup
    Console().print(table)


# options that `run` and `sweep` share
Workers = Annotated[
    int | None, typer.Option(help="Worker processes (1 = in-process). (default: all cores)")
]
Backend = Annotated[str, typer.Option(help="local (process pool) or ray.")]
Address = Annotated[str | None, typer.Option(help="Ray cluster address (with --backend ray).")]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress output.")]


@app.command(context_settings={"help_option_names": []})
def run(
    ctx: typer.Context,
    name: Annotated[str | None, typer.Argument(help="Experiment name (see `hrlkit list`).")] = None,
    seed: Annotated[
        int | None, typer.Option(help="Run seed; every task's stream derives from it. (default 0)")
    ] = None,
    seeds: Annotated[
        int | None, typer.Option(help="Seeds per system; shorthand for --set seeds=N.")
    ] = None,
    out: Annotated[
        Path | None, typer.Option(help="Run directory. (default runs/NAME-TIMESTAMP)")
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="Override a config field: KEY=VALUE (repeatable; dotted keys)."),
    ] = None,
    config: Annotated[
        Path | None, typer.Option("--config", help="A TOML file of config fields.")
    ] = None,
    workers: Workers = None,
    backend: Backend = "local",
    address: Address = None,
    resume: Annotated[
        Path | None, typer.Option(help="Continue the run in this directory; redo missing tasks.")
    ] = None,
    quiet: Quiet = False,
    tensorboard: Annotated[
        bool, typer.Option("--tensorboard", help="Also write TensorBoard event files.")
    ] = False,
    yes: Annotated[
        bool,
        typer.Option("--yes", "-y", help="Run even a run of more than 10,000 tasks."),
    ] = False,
    show_help: Annotated[
        bool, typer.Option("--help", "-h", help="Show this message (and NAME's config fields).")
    ] = False,
) -> None:
    """Run an experiment; `hrlkit run NAME --help` lists NAME's config fields."""
    _one_blas_thread()
    if show_help:
        typer.echo(ctx.get_help())
        if name is not None:
            _print_config_fields(name)
        raise typer.Exit()
    if name is None and resume is not None:  # the directory says which experiment it is
        from hrlkit.runner.store import RunDir

        name = str(RunDir(resume).read_config()["experiment"])
    if name is None:
        raise ConfigError("missing experiment NAME; `hrlkit list` shows them all")
    if name == "sweep" and resume is None:
        raise ConfigError("make a sweep with `hrlkit sweep NAME --grid KEY=V1,V2`; `hrlkit run "
                          "sweep` only continues one (--resume DIR)")  # fmt: skip

    from hrlkit.runner.progress import make_progress
    from hrlkit.runner.run import run_experiment

    overrides = list(set_ or [])
    if seeds is not None:
        from hrlkit.runner.config import parse_override

        if any(parse_override(text)[0] == "seeds" for text in overrides):
            raise ConfigError("--seeds N and --set seeds=... both set the seeds; give one of them")
        overrides.append(f"seeds={seeds}")
    started: list[Path] = []

    def announce(path: Path) -> None:
        started.append(path)
        if not quiet:
            typer.echo(f"run directory: {path}", err=True)

    try:
        outcome = run_experiment(
            name,
            seed=seed,
            config_file=config,
            overrides=overrides,
            out=out,
            resume=resume,
            workers=workers,
            backend=backend,  # type: ignore[arg-type]  # validated by run_tasks
            address=address,
            progress=make_progress(quiet),
            tensorboard=tensorboard,
            announce=announce,
            yes=yes,
        )
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (run.Interrupted): 128 + signal
        signum = getattr(exc, "signum", signal.SIGINT)
        where = f"continue with: hrlkit run {name} --resume {started[0]}" if started else "stopped"
        typer.echo(f"interrupted; {where}", err=True)
        raise typer.Exit(128 + signum) from None
    if outcome.failed:
        for task_id, error in outcome.failed.items():
            typer.echo(f"task {task_id} failed: {error}", err=True)
        typer.echo(
            f"error: {len(outcome.failed)} task(s) failed ({', '.join(outcome.failed)}); "
            f"tracebacks in {outcome.run_dir}/tasks/*.error.json; after a fix, "
            f"`hrlkit run {name} --resume {outcome.run_dir}` reruns only those",
            err=True,
        )
        raise typer.Exit(1)
    if outcome.console:
        typer.echo(outcome.console.rstrip("\n"))
    typer.echo(f"run directory: {outcome.run_dir}")


@app.command()
def sweep(
    name: Annotated[str, typer.Argument(help="Experiment to sweep (see `hrlkit list`).")],
    grid: Annotated[
        list[str] | None,
        typer.Option("--grid", help="A swept field: KEY=V1,V2,... (repeatable; the product)."),
    ] = None,
    range_: Annotated[
        list[str] | None,
        typer.Option("--range", help="A field drawn uniformly: KEY=LO:HI (with --random N)."),
    ] = None,
    random: Annotated[
        int | None, typer.Option("--random", help="Random settings drawn from the --range box.")
    ] = None,
    seed: Annotated[
        int | None, typer.Option(help="Run seed (tasks' streams and the random draws).")
    ] = None,
    seeds: Annotated[int | None, typer.Option(help="Seeds per system and setting.")] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="A base config field: KEY=VALUE.")
    ] = None,
    config: Annotated[Path | None, typer.Option("--config", help="A TOML base config.")] = None,
    out: Annotated[
        Path | None, typer.Option(help="Run directory. (default runs/sweep-NAME-TIMESTAMP)")
    ] = None,
    workers: Workers = None,
    backend: Backend = "local",
    address: Address = None,
    resume: Annotated[
        Path | None, typer.Option(help="Continue the sweep in this directory.")
    ] = None,
    quiet: Quiet = False,
    yes: Annotated[
        bool, typer.Option("--yes", "-y", help="Run even a sweep of more than 10,000 tasks.")
    ] = False,
) -> None:
    """Run an experiment over a grid or a random sample of its config fields, as one run:
    every setting a condition, one metrics.parquet, a summary per setting, figures of each
    headline statistic over the grid."""
    _one_blas_thread()
    from hrlkit.errors import ConfigError
    from hrlkit.experiments.sweep import make_sweep
    from hrlkit.runner.progress import make_progress
    from hrlkit.runner.run import default_run_dir, run_experiment
    from hrlkit.runner.store import RunDir

    base = None
    if resume is not None:
        if grid or range_ or random is not None or set_ or config or seeds is not None:
            raise ConfigError("--resume continues a sweep as it was made; drop the other options")
        swept = RunDir(resume).read_config().get("config", {}).get("experiment")
        if swept != name:
            raise ConfigError(f"--resume {resume} is a sweep of '{swept}', not '{name}'")
    else:
        overrides = list(set_ or []) + ([f"seeds={seeds}"] if seeds is not None else [])
        base = make_sweep(name, grid=list(grid or []), ranges=list(range_ or []), random=random,
                          config_file=config, overrides=overrides, seed=seed or 0)  # fmt: skip
        if out is None:
            out = default_run_dir(f"sweep-{name}")
    try:
        outcome = run_experiment(
            "sweep",
            seed=seed,
            out=out,
            resume=resume,
            workers=workers,
            backend=backend,  # type: ignore[arg-type]  # validated by run_tasks
            address=address,
            progress=make_progress(quiet),
            base=base,
            announce=None if quiet else lambda p: typer.echo(f"run directory: {p}", err=True),
            yes=yes,
        )
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (run.Interrupted): 128 + signal
        run_dir = resume if resume is not None else out
        typer.echo(f"interrupted; continue with: hrlkit sweep {name} --resume {run_dir}", err=True)
        raise typer.Exit(128 + getattr(exc, "signum", signal.SIGINT)) from None
    if outcome.failed:
        typer.echo(
            f"error: {len(outcome.failed)} task(s) failed ({', '.join(list(outcome.failed)[:5])}"
            f"{', ...' if len(outcome.failed) > 5 else ''}); after a fix, "
            f"`hrlkit sweep {name} --resume {outcome.run_dir}` reruns only those",
            err=True,
        )
        raise typer.Exit(1)
    if outcome.console:
        typer.echo(outcome.console.rstrip("\n"))
    typer.echo(f"run directory: {outcome.run_dir}")


@app.command()
def report(run_dir: Annotated[Path, typer.Argument(help="A run directory.")]) -> None:
    """Re-draw the figures and report.html of a run from its files alone."""
    from hrlkit.runner.run import report_run

    try:
        path = report_run(run_dir)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (run.Interrupted): 128 + signal
        typer.echo(f"interrupted; draw the report again with: hrlkit report {run_dir}", err=True)
        raise typer.Exit(128 + getattr(exc, "signum", signal.SIGINT)) from None
    typer.echo(f"report: {path}")


@app.command()
def compare(
    run_dirs: Annotated[list[Path], typer.Argument(help="Two or more run directories.")],
    all_rows: Annotated[
        bool, typer.Option("--all", help="Also the headline numbers that do not differ.")
    ] = False,
) -> None:
    """Compare runs of one experiment: the config fields that differ, and the headline numbers
    side by side with their differences from the first run."""
    from rich.console import Console

    from hrlkit.runner.report import compare_table

    if len(run_dirs) < 2:
        raise ConfigError("compare needs at least two run directories, e.g. hrlkit compare A B")
    console = Console()
    for table in compare_table(run_dirs, all_rows=all_rows):
        console.print(table)


@app.command()
def bench(
    steps: Annotated[
        int | None, typer.Option(help="Steps per benchmark. (default: the benchmark's)")
    ] = None,
) -> None:
    """Speed comparisons against the baseline a user would otherwise write."""
    _one_blas_thread()
    from hrlkit.bench import main as bench_main

    bench_main(steps)


def _one_line_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: object = None,
    line: str | None = None,
) -> None:
    if issubclass(category, HrlkitWarning):
        print(f"warning: {' '.join(str(message).split())}", file=sys.stderr)
    else:
        _show_warning(message, category, filename, lineno, file, line)  # type: ignore[arg-type]


_show_warning = warnings.showwarning


def main(argv: list[str] | None = None) -> None:
    """The console script: an :class:`HrlkitError` becomes ``error: ...`` and exit status 2;
    an :class:`~hrlkit.errors.HrlkitWarning` is printed as ``warning: ...`` on one line."""
    warnings.showwarning = _one_line_warning
    try:
        app(args=argv, prog_name="hrlkit")
    except HrlkitError as exc:
        message = " ".join(str(exc).split())
        print(f"error: {message}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
