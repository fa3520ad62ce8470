"""Is there a sequence of grid sub-goals that the bare servo follows up to standing?

A beam search over the hierarchical learner's upper-level actions (26 neighbour steps of ΔX in
X = (θm, θ1, θ2)), each executed by the lower level's servo alone (PD towards the sub-goal's
joint angles, no learned correction, no noise) until the sub-goal is reached, the robot falls
or stands, or ``--max-duration`` passes. After each depth it keeps, per (cell, lifted), the
state that came closest to standing. One process; well under a minute per 10 depths.

    .venv/bin/python scripts/standup_subgoal_search.py [--step 0.5] [--depth 16] [--hip 6 --knee 8]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from hrlkit.agents.subgoal.lower import passes_within, upper_state
from hrlkit.agents.subgoal.servo import Servo
from hrlkit.agents.subgoal.upper import STEPS, X_LOW, Grid
from hrlkit.envs.standup import StandUp, StandUpState
from hrlkit.envs.standup_control import upright_score

sys.path.insert(0, str(Path(__file__).parent))
from standup_robust_search import variant

#: (state, obs, info, path of (target, outcome, time), policy so far: upper state → action)
Node = tuple[StandUpState, np.ndarray, dict[str, Any], list[tuple[list[float], str, float]], dict]


def execute(
    env: StandUp,
    servo: Servo,
    obs: np.ndarray,
    info: dict,
    target: np.ndarray,
    args: Any,
    hold: bool = False,
) -> tuple[str, np.ndarray, dict]:
    """Run the bare servo towards ``target`` until reached / fallen / stood / timeout; with
    ``hold`` (the final goal, as ``HierarchicalConfig.final_goal_holds``) arriving does not
    end it."""
    start, X_before = info["time"], upper_state(obs, info)
    duration = 3.0 if hold else args.max_duration
    while True:
        obs, _, _, _, info = env.step(servo.torque(obs, target[1:], np.zeros(2), info["lifted"]))
        if info["fallen"]:
            return "fallen", obs, info
        if info["standing"]:
            return "stood", obs, info
        X = upper_state(obs, info)
        if not hold and passes_within(X_before, X, target, args.step / 2):
            return "reached", obs, info
        X_before = X
        if info["time"] - start >= duration - 1e-9 or info["time"] >= 3.0 - 1e-9:
            return "timeout", obs, info


def replay(env: StandUp, servo: Servo, targets: list[np.ndarray], args: Any, seed: int) -> bool:
    """Whether the sub-goal sequence ``targets``, each executed by the bare servo until reached
    (then the next; the last is held), stands from ``env``'s start for ``seed``."""
    obs, info = env.reset(seed=seed)
    grid = Grid(args.step, (args.theta_m_low, args.joint_low, args.joint_low))
    goal = grid.cell(np.array([env.theta_m_upright, 0.0, 0.0]))
    for target in targets:
        outcome, obs, info = execute(env, servo, obs, info, target, args, grid.cell(target) == goal)
        if outcome in ("stood", "fallen") or info["time"] >= 3.0 - 1e-9:
            return outcome == "stood"
    while True:
        obs, _, _, _, info = env.step(servo.torque(obs, targets[-1][1:], np.zeros(2)))
        if info["fallen"] or info["standing"] or info["time"] >= 3.0 - 1e-9:
            return bool(info["standing"])


def score(obs: np.ndarray, info: dict) -> float:
    """Lifted first, then upright and still on the foot, then time in the standing conditions."""
    lifted = info["lifted"] and not info["fallen"]
    upright = upright_score(obs, info) if lifted and info["contact"]["foot"] else 0.0
    seated = 0.0 if lifted else 0.1 * (info["theta_m"] + np.pi / 2)  # rocked further forward
    return float(lifted) + upright + 0.2 * info["standing_time"] + seated


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--step", type=float, default=0.5, help="ΔX (rad)")
    parser.add_argument("--depth", type=int, default=16, help="sub-goals per sequence")
    parser.add_argument("--max-duration", type=float, default=0.6, help="s per sub-goal")
    parser.add_argument("--hip", type=float, default=6.0, help="hip torque limit (N m)")
    parser.add_argument("--knee", type=float, default=8.0, help="knee torque limit (N m)")
    parser.add_argument("--kp", type=float, default=5.0)
    parser.add_argument("--kd", type=float, default=0.035)
    parser.add_argument("--balance", type=float, nargs=4, default=(0.0, 0.0, 0.0, 0.0))
    parser.add_argument("--toe", type=float, default=None, help="toe x (m); default the model's")
    parser.add_argument("--heel", type=float, default=None, help="heel x (m); default the model's")
    parser.add_argument("--theta-m-low", type=float, default=X_LOW[0], help="grid's lowest θm")
    parser.add_argument(
        "--joint-low", type=float, default=X_LOW[1], help="grid's lowest θ1 and θ2 (rad)"
    )
    parser.add_argument("--noise-deg", type=float, default=3.0, help="robustness check (±deg)")
    parser.add_argument("--stationary", action="store_true", help="cell → one action")
    parser.add_argument("--lifted-state", action="store_true", help="state = (cell, lifted)")
    parser.add_argument(
        "--speed-class", type=float, default=1e9, help="rad/s per speed class of the beam's key"
    )
    args = parser.parse_args()
    body = {"heel": args.heel, "toe": args.toe, "hip": args.hip, "knee": args.knee}
    env = variant(**body)
    low = (args.theta_m_low, args.joint_low, args.joint_low)
    grid, servo = Grid(args.step, low), Servo(args.kp, args.kd, balance=tuple(args.balance))
    obs, info = env.reset()
    goal = grid.cell(np.array([env.theta_m_upright, 0.0, 0.0]))
    beam: list[Node] = [(env.get_state(), obs, info, [], {})]
    t0 = time.perf_counter()
    for depth in range(1, args.depth + 1):
        best: dict[tuple[int, bool, int], tuple[float, Node]] = {}
        stood: list[list] = []
        n = 0
        for state, obs, info, path, policy in beam:
            cell = grid.cell(upper_state(obs, info))
            # a sequence a stationary policy of the upper level can follow: a state seen
            # before in the sequence takes the same action again
            ux = (cell, bool(info["lifted"])) if args.lifted_state else cell
            actions = [policy[ux]] if args.stationary and ux in policy else range(len(STEPS))
            for a in actions:
                to = grid.neighbour(cell, STEPS[a])
                if to < 0:
                    continue
                env.set_state(state)
                target = grid.centre(to)
                outcome, o2, i2 = execute(env, servo, obs, info, target, args, to == goal)
                n += 1
                p = [*path, (np.round(target, 2).tolist(), outcome, round(i2["time"], 2))]
                if outcome == "stood":
                    stood.append(p)
                elif outcome != "fallen" and i2["time"] < 3.0 - 1e-9:
                    # a coarse speed class too, so that slow states (which can still stop
                    # and balance) are not crowded out by fast ones in the same cell
                    speed = min(int(np.linalg.norm(o2[3:6]) / args.speed_class), 3)
                    key = (grid.cell(upper_state(o2, i2)), bool(i2["lifted"]), speed)
                    s = score(o2, i2)
                    if key not in best or s > best[key][0]:
                        best[key] = (s, (env.get_state(), o2, i2, p, {**policy, ux: a}))
        beam = [node for _, node in best.values()]
        top = max((s for s, _ in best.values()), default=0.0)
        print(
            f"depth {depth}: {n} transitions, beam {len(beam)}, best score {top:.3f}, "
            f"stood {len(stood)}, {time.perf_counter() - t0:.0f} s",
            flush=True,
        )
        if stood:
            noisy = variant(**body, noise_deg=args.noise_deg)
            for p in stood[:5]:
                targets = [np.array(t) for t, _, _ in p]
                n = sum(replay(noisy, servo, targets, args, 1000 + k) for k in range(100))
                print(p, f"replayed from 100 starts perturbed by ±{args.noise_deg:g}°: {n} stand")
            return
        if not beam:
            return


if __name__ == "__main__":
    main()
