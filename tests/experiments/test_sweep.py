"""`hrlkit sweep`: settings as conditions of one run, checked input, resume, common streams."""

from __future__ import annotations

import contextlib
import json
import sqlite3

import pyarrow.parquet as pq
import pytest

from hrlkit.cli import main
from hrlkit.experiments.base import headline_numbers
from hrlkit.runner.run import run_experiment


def _cli(capsys, *argv):
    with pytest.raises(SystemExit) as info:
        main(list(argv))
    return info.value.code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--grid", "nosuch=1,2"], "unknown config field 'nosuch'"),
        (["--grid", "alpha=fast,slow"], "config field 'alpha'"),
        (["--grid", "alpha="], "--grid alpha=: no values"),
        (["--grid", "alpha=0.1,0.1"], "a value is given twice"),
        (["--grid", "alpha=0.1", "--grid", "alpha=0.2"], "swept twice"),
        (["--random", "3", "--range", "alpha=0.5:2"], "config field 'alpha'"),
        (["--random", "3", "--range", "alpha=0.5:0.2"], "the range is empty"),
        (["--random", "0", "--range", "alpha=0.1:0.5"], "--random must be >= 1"),
        (["--range", "alpha=0.1:0.5"], "--range needs --random N"),
        (["--random", "4"], "needs at least one --range"),
        ([], "nothing to sweep"),
    ],
)
def test_bad_sweeps_are_one_line_errors_and_write_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "sweep"
    code, err = _cli(capsys, "sweep", "q-example", *args, "--out", str(out), "-q")
    assert code == 2
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_a_sweep_of_a_sweep_and_of_an_unknown_experiment_are_refused(tmp_path, capsys):
    code, err = _cli(capsys, "sweep", "sweep", "--grid", "seeds=1,2", "--out", str(tmp_path / "s"))
    assert code == 2 and "cannot sweep a sweep" in err
    code, err = _cli(capsys, "sweep", "animats", "--grid", "alpha=0.1", "--out", str(tmp_path))
    assert code == 2 and "did you mean 'animat'" in err
    code, err = _cli(capsys, "run", "sweep", "--out", str(tmp_path / "r"))
    assert code == 2 and "make a sweep with `hrlkit sweep NAME" in err
    assert not (tmp_path / "r").exists()


def test_settings_are_conditions_with_the_experiments_own_streams(tmp_path, capsys):
    out = tmp_path / "sweep"
    code, _ = _cli(capsys, "sweep", "q-example", "--grid", "alpha=0.1,0.5", "--grid",
                   "epsilon=0.2,0.5", "--seeds", "2", "--out", str(out), "--workers", "1",
                   "-q")  # fmt: skip
    assert code is None or code == 0
    summary = json.loads((out / "summary.json").read_text())
    values = [s["values"] for s in summary["settings"]]
    assert values == [{"alpha": a, "epsilon": e} for a in (0.1, 0.5) for e in (0.2, 0.5)]
    table = pq.read_table(out / "metrics.parquet").to_pydict()
    assert set(table["param.alpha"]) == {0.1, 0.5}
    assert sorted(set(table["condition"]))[0] == "s0000.default"
    assert (out / "settings" / "s0003" / "summary.json").is_file()
    assert (out / "figures" / "sweep_max_abs_error.png").is_file()
    # the setting equal to the defaults (α 0.1, ε 0.5) reproduces `hrlkit run q-example`
    plain = run_experiment("q-example", overrides=["seeds=2"], out=tmp_path / "plain", workers=1)
    assert summary["settings"][1]["summary"]["q_values"] == plain.summary["q_values"]
    assert summary["settings"][0]["summary"]["q_values"] != plain.summary["q_values"]

    # a lost task is recomputed on --resume, and the run ends byte-identical
    before = (out / "metrics.parquet").read_bytes()
    with contextlib.closing(sqlite3.connect(out / "tasks.sqlite")) as db, db:
        db.execute("DELETE FROM results WHERE task_id = 'q_learning/s0002.default/seed1'")
    (out / "metrics.parquet").unlink()
    code, _ = _cli(capsys, "sweep", "q-example", "--resume", str(out), "-q", "--workers", "1")
    assert code is None or code == 0
    assert (out / "metrics.parquet").read_bytes() == before
    code, err = _cli(capsys, "sweep", "animat", "--resume", str(out), "-q")
    assert code == 2 and "is a sweep of 'q-example'" in err


def test_random_settings_are_drawn_from_the_run_seed_within_their_ranges(tmp_path):
    from hrlkit.experiments.sweep import make_sweep

    a = make_sweep("animat", grid=["discount=per_decision,per_step"],
                   ranges=["alpha=0.2:0.8", "sub_budget=5:60"], random=5, seed=3)  # fmt: skip
    b = make_sweep("animat", grid=["discount=per_decision,per_step"],
                   ranges=["alpha=0.2:0.8", "sub_budget=5:60"], random=5, seed=3)  # fmt: skip
    assert a == b and len(a["settings"]) == 10
    assert a["axes"] == ["discount", "alpha", "sub_budget"]
    for s in a["settings"]:
        assert 0.2 <= s["alpha"] <= 0.8 and isinstance(s["sub_budget"], int)
        assert 5 <= s["sub_budget"] <= 60
    c = make_sweep("animat", ranges=["alpha=0.2:0.8"], random=5, seed=4)
    assert [s["alpha"] for s in c["settings"]] != [s["alpha"] for s in a["settings"][:5]]


def test_headline_numbers_are_means_differences_and_top_level_numbers():
    summary = {
        "error": 0.5,
        "time": {"flat": {"mean": 3.0, "ci95": [1, 4]}, "hier": {"mean": 2.0}},
        "claims": {"c": {"h_vs_f": {"difference": 1.0, "verdict": "holds"}}},
        "per_seed": {"x": {"mean": 9.0}},
        "flag": True,
    }
    assert headline_numbers(summary) == {
        "error": 0.5,
        "time/flat": 3.0,
        "time/hier": 2.0,
        "claims/c/h_vs_f": 1.0,
    }
