"""The engine's compiled code survives across processes: each algorithm's copy has its own
Numba cache entry, which a later process loads instead of compiling again."""

import os
import subprocess
import sys

SCRIPT = """
import sys, numpy as np
import hrlkit
from hrlkit.experiments.animat import AnimatConfig, _agent, _env
for name in sys.argv[1:]:
    if name == "smdp":
        m = hrlkit.TabularModel.from_gymnasium("FrozenLake-v1")
        n = m.n_states
        opt = hrlkit.Option(np.ones(n, bool), np.ones(n, np.int64), np.full(n, 0.5))
        hrlkit.SMDPQLearning([opt]).learn(m, steps=500, seed=0)
    else:
        _agent(AnimatConfig(), name).learn(_env(AnimatConfig()), episodes=2, seed=0)
print("ok")
"""


def test_engine_cache_across_processes(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    for algorithms in (["hierarchical"], ["smdp", "hierarchical"], ["hierarchical_improved"],
                       ["hierarchical", "hierarchical_improved", "smdp"]):  # fmt: skip
        out = subprocess.run([sys.executable, "-c", SCRIPT, *algorithms], env=env,
                             capture_output=True, text=True)  # fmt: skip
        assert out.returncode == 0, out.stderr[-2000:]
        assert "Cannot cache" not in out.stderr
    assert list(tmp_path.rglob("*run_episodes_nql*.nbi"))
    assert list(tmp_path.rglob("*run_episodes_smdp*.nbi"))


def test_a_later_process_loads_the_engine_instead_of_compiling(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", SCRIPT, "smdp", "hierarchical"], env=env,
                             capture_output=True, text=True)  # fmt: skip
        assert out.returncode == 0, out.stderr[-2000:]
        entries = sorted(p.name for p in tmp_path.rglob("*run_episodes_*.nbc"))
    # one compiled entry per algorithm: the second process appended none
    assert len(entries) == 2, entries
