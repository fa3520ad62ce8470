"""The docs' examples run and learn, and the docs' links resolve."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import hrlkit
from hrlkit.core.model import TabularModel
from hrlkit.core.protocol import Agent
from hrlkit.envs.four_rooms import HALLWAYS, FourRoomsEnv, state_of
from hrlkit.errors import ConfigError

DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_the_engine_guides_example_learns_its_subgoals_and_the_task():
    spec = importlib.util.spec_from_file_location("subgoal_q", DOCS / "examples" / "subgoal_q.py")
    example = importlib.util.module_from_spec(spec)
    sys.modules["subgoal_q"] = example  # Numba finds the hooks' module by name
    spec.loader.exec_module(example)
    env = FourRoomsEnv(goal="G2")
    m = env.model()
    goals = [state_of(*cell) for cell in HALLWAYS.values()] + [env.goal_state]
    Q_root, Q_sub, result = example.learn(m, goals, steps=500_000, seed=0)
    assert result.steps == 500_000 and result.terminated.mean() > 0.9
    # the goal controller against value iteration on its own task (−1 per step until there)
    g = goals[-1]
    task = TabularModel(m.next_state, m.prob, np.full(m.reward.shape, -1.0), m.next_state == g,
                        m.n_outcomes, m.initial)  # fmt: skip
    Q_task = hrlkit.value_iteration(task, 0.95)
    V = Q_task.max(axis=1)
    relative = np.abs(Q_sub[-1].max(axis=1) - V) / np.maximum(np.abs(V), 1.0)
    assert np.median(np.delete(relative, g)) < 0.1
    chosen = Q_task[np.arange(m.n_states), Q_sub[-1].argmax(axis=1)]
    assert np.mean(chosen >= V - 0.5) > 0.9  # near-optimal greedy actions almost everywhere
    # the root has learned to reach the goal: its (ε-greedy) value of the start is well above
    # nothing and below V*
    s0 = int(np.argmax(m.initial))
    v_star = hrlkit.value_iteration(m, 0.95).max(axis=1)[s0]
    assert 0.5 * v_star < Q_root[s0].max() < v_star + 1e-9
    assert "examples/subgoal_q.py" in (DOCS / "engine.md").read_text()


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, DOCS / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # Numba finds the hooks' module by name
    spec.loader.exec_module(module)
    return module


def test_the_protocol_guides_example_is_an_hrlkit_learner():
    _load("subgoal_q")
    SubgoalQ = _load("subgoal_agent").SubgoalQ
    env = FourRoomsEnv(goal="G2")
    m = env.model()
    goals = [state_of(*cell) for cell in HALLWAYS.values()] + [env.goal_state]
    agent = SubgoalQ(goals)
    assert isinstance(agent, Agent)
    with pytest.raises(ConfigError, match=r"learn\(\)"):
        agent.greedy_policy()
    for bad in ({"seed": -1}, {"steps": 0, "seed": 0}, {"seed": 0, "steps": None}):
        with pytest.raises(ConfigError):
            agent.learn(m, **{"steps": 10, **bad})
    with pytest.raises(ConfigError, match="alpha"):
        SubgoalQ(goals, alpha=0)
    first = agent.learn(m, 200_000, seed=0)
    again = SubgoalQ(goals).learn(m, 200_000, seed=0)
    assert np.array_equal(first.returns, again.returns)
    assert agent.greedy_policy().shape == (m.n_states,)
    Q_root = agent.Q_root.copy()
    scores = agent.evaluate(m, 20, seed=1, max_steps=500)
    assert np.array_equal(agent.Q_root, Q_root)  # evaluation learns nothing
    assert np.array_equal(scores.returns, agent.evaluate(m, 20, seed=1, max_steps=500).returns)
    assert scores.episodes == 20 and scores.terminated.all()  # the greedy policy reaches the goal
    continued = agent.learn(m, 1_000, seed=2, reset=False)
    fresh = SubgoalQ(goals).learn(m, 1_000, seed=2)
    assert continued.steps == fresh.steps == 1_000
    assert not np.array_equal(continued.lengths, fresh.lengths)  # it went on from what it knew


ROOT = DOCS.parent
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)")


def _anchors(markdown: str) -> set[str]:
    """The anchors of a page's headings, as MkDocs' toc (and GitHub) make them."""
    found = set()
    for line in markdown.split("\n"):
        if line.startswith("#"):
            title = re.sub(r"[`*]", "", line.lstrip("#").strip()).lower()
            found.add(re.sub(r"[\s]+", "-", re.sub(r"[^\w\s-]", "", title)))
    return found


def _pages() -> list[Path]:
    return [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]


@pytest.mark.parametrize("page", _pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page: Path):
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)  # not in code blocks
    for target in LINK.findall(text):
        if re.match(r"[a-z]+:", target):
            continue  # an absolute URL
        path, _, anchor = target.partition("#")
        resolved = (page.parent / path).resolve() if path else page
        assert resolved.is_file(), f"{page.name}: the link {target} names no file"
        assert path or anchor, f"{page.name}: an empty link"
        if anchor and resolved.suffix == ".md":
            assert anchor in _anchors(resolved.read_text()), f"{page.name}: no #{anchor}"


def test_the_docs_experiments_table_is_the_readme_s():
    def rows(text: str) -> list[str]:
        return [line for line in text.split("\n") if line.startswith("| [`")]

    readme = rows((ROOT / "README.md").read_text().replace("docs/experiments/", ""))
    assert readme and readme == rows((DOCS / "experiments" / "index.md").read_text())


def test_the_sites_copies_of_the_readmes_snippet_are_the_readmes():
    def snippet(path: Path) -> str:
        return path.read_text().split("```python\n", 1)[1].split("```", 1)[0]

    readme = snippet(ROOT / "README.md")
    assert snippet(DOCS / "index.md") == readme and snippet(DOCS / "library.md") == readme


def test_every_name_hrlkit_exports_is_on_an_api_page():
    pages = {p: p.read_text() for p in (DOCS / "api").glob("*.md")}
    documented = {m for text in pages.values() for m in re.findall(r"^::: ([\w.]+)", text, re.M)}
    index = pages[DOCS / "api" / "index.md"]
    for name, module in hrlkit._EXPORTS.items():
        where = f"{module}.{name}"
        assert any(where == d or where.startswith(d + ".") for d in documented), where
        assert f"`{name}`" in index, f"{name} is not listed in docs/api/index.md"


def test_the_readmes_library_in_ten_lines_runs():
    block = (ROOT / "README.md").read_text().split("```python\n", 1)[1].split("```", 1)[0]
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)
    assert namespace["agent"].greedy_policy().shape == (500,)
