"""The hierarchical stand-up learner's upper level over a perfect or a learning lower level.

By default each sub-goal is executed by the bare servo (no noise, no actor learning: the lower
level is perfect and deterministic), so whether a seed stands measures the upper level's
search; ``--learn --noise 0.1`` gives the experiment's learning lower level instead. Prints,
per seed, the first trial that stood, how many stood and how many of the last 75. ``--set``
overrides any ``HierarchicalConfig`` field (JSON values). One process; ~10-60 s per seed at
750 trials. Seed s is ``np.random.default_rng(s)``: streams apart from the experiment's (whose
tasks derive theirs from the run seed and the task's name), so these are tuning seeds.

    .venv/bin/python scripts/standup_upper_check.py --seeds 0-7 --trials 750 --learn --noise 0.1
    .venv/bin/python scripts/standup_upper_check.py --seeds 0-11 --set subgoal_space='"X"'
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from hrlkit.agents.subgoal.actor_critic import ActorCriticConfig
from hrlkit.agents.subgoal.lower import LowerLevel
from hrlkit.agents.subgoal.servo import Servo
from hrlkit.agents.subgoal.upper import HierarchicalConfig, HierarchicalStandUp
from hrlkit.envs.standup import StandUp


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", default="0-5", help="a-b (inclusive) or a,b,c")
    parser.add_argument("--trials", type=int, default=750)
    parser.add_argument("--set", action="append", default=[], help="FIELD=JSON value")
    parser.add_argument("--noise", type=float, default=0.0, help="σ_n of the lower level")
    parser.add_argument("--learn", action="store_true", help="the actors learn (η default)")
    args = parser.parse_args()
    if "-" in args.seeds:
        a, b = (int(s) for s in args.seeds.split("-"))
        seeds = list(range(a, b + 1))
    else:
        seeds = [int(s) for s in args.seeds.split(",")]
    overrides = {k: json.loads(v) for k, v in (s.split("=", 1) for s in args.set)}
    cfg = HierarchicalConfig(**overrides)
    lower_cfg = ActorCriticConfig(noise_sigma=args.noise)
    if not args.learn:
        lower_cfg = ActorCriticConfig(noise_sigma=args.noise, eta_actor=0.0)
    firsts, keeps = [], 0
    for seed in seeds:
        agent = HierarchicalStandUp(cfg, LowerLevel(servo=Servo(kd=0.07), config=lower_cfg))
        env, rng = StandUp(), np.random.default_rng(seed)
        t0 = time.perf_counter()
        stood = [agent.trial(env, rng).success for _ in range(args.trials)]
        first = stood.index(True) + 1 if any(stood) else None
        firsts.append(first)
        kept = sum(stood[-75:])
        keeps += first is not None and kept >= 0.8 * min(75, args.trials)
        print(
            f"seed {seed}: first stood at trial {first}, stood in {sum(stood)} of "
            f"{args.trials}, {kept} of the last 75 ({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )
    n_stood = sum(f is not None for f in firsts)
    median = np.median([args.trials if f is None else f for f in firsts])
    print(
        f"{n_stood}/{len(seeds)} seeds stood (median first {median:.0f}), {keeps} of them "
        f"stand in >= 80% of the last 75; {overrides}"
    )


if __name__ == "__main__":
    main()
