import json

import numpy as np
import pytest

from hrlkit.errors import ConfigError
from hrlkit.experiments import get_experiment
from hrlkit.experiments.animat import SYSTEMS, AnimatConfig, _time_to_criterion
from hrlkit.runner.run import run_experiment

SMALL = ["seeds=2", "trials=220", "c_trial=100", "barrier_trial=150"]


def test_end_to_end_small(tmp_path):
    out = run_experiment("animat", overrides=SMALL, out=tmp_path / "run", workers=1)
    summary, run_dir = out.summary, out.run_dir
    for key in ("goal_c_learning_time", "barrier_recovery_time", "global_performance_150_350"):
        assert set(summary[key]) == set(SYSTEMS)
        for system in SYSTEMS:
            assert set(summary[key][system]) >= {"mean", "ci95", "reached"}
    assert set(summary["emergence"]) >= {"A", "B", "C", "door"}
    assert (run_dir / "features.csv").read_text().startswith("system,seed,feature")
    for fig in (
        "fig3_structure",
        "fig4_5_7_paths",
        "fig8_behaviour_performance",
        "fig9_new_goal",
        "fig10_global_performance",
    ):
        assert (run_dir / "figures" / f"{fig}.png").is_file()
        assert (run_dir / "figures" / f"{fig}.svg").is_file()
    again = json.loads((run_dir / "summary.json").read_text())
    again.pop("timing")
    summary.pop("timing")
    assert again == summary
    assert get_experiment("animat").console(summary).count("\n") > 5


def test_same_seed_same_results_and_features(tmp_path):
    a = run_experiment("animat", overrides=[*SMALL, "seeds=1"], out=tmp_path / "a", workers=1)
    b = run_experiment("animat", overrides=[*SMALL, "seeds=1"], out=tmp_path / "b", workers=1)
    assert (a.run_dir / "features.csv").read_bytes() == (b.run_dir / "features.csv").read_bytes()
    assert (a.run_dir / "metrics.parquet").read_bytes() == (
        b.run_dir / "metrics.parquet"
    ).read_bytes()


def test_criterion_counts_only_post_event_trials_and_never_means_remaining():
    cfg = AnimatConfig(window=2, trials=10, c_trial=2, barrier_trial=7)
    m = {
        "trial": np.arange(10),
        "steps": np.array([1, 1, 9, 9, 9, 3, 3, 9, 9, 9.0]),
        "optimal": np.full(10, 2.0),
    }
    assert _time_to_criterion(cfg, m, 2, np.ones(10, bool)) == (5.0, True)
    assert _time_to_criterion(cfg, m, 7, np.ones(10, bool)) == (3.0, False)


def test_missing_map_file():
    exp = get_experiment("animat")
    cfg = AnimatConfig(map="/nonexistent/map.txt", seeds=1)
    with pytest.raises(ConfigError, match="no such file"):
        exp.run_task(cfg, exp.tasks(cfg)[0], np.random.default_rng(0))


def test_a_map_of_ones_own_is_drawn_without_the_papers_schedule(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hrlkit.plots.animat import _events

    mine = tmp_path / "map.txt"
    mine.write_text("S...A\n.....\n")
    for cfg, lines in ((AnimatConfig(), 2), (AnimatConfig(map=str(mine)), 0)):
        fig, ax = plt.subplots()
        _events(ax, cfg)
        assert len(ax.lines) == lines and len(ax.texts) == lines
        plt.close(fig)


def test_the_figures_colour_every_role():
    from hrlkit.experiments.animat import ROLES
    from hrlkit.plots.animat import ROLE_COLOURS

    assert tuple(ROLE_COLOURS) == ROLES


def test_structure_graph_layers_do_not_overlap():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hrlkit.plots.animat import _draw_structure

    feats = [{"behaviour": f"Q{5 + i}", "role": r, "criterion": c} for i, (r, c) in
             enumerate([("A", "gradient"), ("B", "gradient")] + [(f"({i},0)", "occurrence")
                                                                  for i in range(8)])]  # fmt: skip
    edges = {"-1,0": 5, "-1,1": 3, **{f"0,{i}": 2 for i in range(2, 10)}, "1,4": 1}
    fig, ax = plt.subplots(figsize=(10, 3.4))
    _draw_structure(ax, feats, {"trial": 40, "n": 10, "edges": edges})
    fig.canvas.draw()
    boxes = [t.get_window_extent() for t in ax.texts]
    assert len(boxes) == 11
    for i, a in enumerate(boxes):
        assert not any(a.overlaps(b) for b in boxes[i + 1 :]), ax.texts[i].get_text()
    assert len(ax.patches) == len(edges)  # one arrow per invocation edge
    plt.close(fig)


@pytest.mark.slow
def test_improved_hierarchy_learns_goal_c_and_recovers_faster_than_flat(tmp_path):
    """Claims (c) and (d) for the improved system, over 12 seeds of the paper's schedule: it
    learns goal C and recovers from the barrier faster than the paper's flat system."""
    out = run_experiment(
        "animat",
        overrides=["seeds=12", "systems=hierarchical_improved,flat"],
        out=tmp_path / "run",
        workers=2,
    )
    s = out.summary
    for key in ("goal_c_learning_time", "barrier_recovery_time"):
        improved, flat = s[key]["hierarchical_improved"], s[key]["flat"]
        assert improved["ci95"][1] < flat["ci95"][0], key
    assert (
        s["global_performance_150_350"]["hierarchical_improved"]["mean"]
        > (s["global_performance_150_350"]["flat"]["mean"])
    )
