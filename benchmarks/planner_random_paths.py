"""The shared planner on an ideal kinematic base (``follow_with_unicycle``) over random paths (``random_path``, what
``PathCommands`` trains on): how many it completes, and how long they take, at each turn speed with and without
``reachable_turns``. No physics, no controller: what the planner itself can and cannot finish.

    python benchmarks/planner_random_paths.py [--paths 300] [--seed 0] [--time-limit 100] [--turn-speeds 0 0.3]
"""

import argparse
import math

import gymnasium as gym
import numpy as np

import sgpo_envs  # noqa: F401  (registers the tasks)
from sgpo_envs.planning import PlannerParams, ReferencePath, follow_with_unicycle, random_path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="sgpo_envs/Velocity-Flat-G1-Legs-v2", help="the task whose command ranges apply")
    parser.add_argument("--paths", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=100.0, help="seconds allowed per path")
    parser.add_argument("--turn-speeds", type=float, nargs="+", default=[0.0, 0.3])
    args = parser.parse_args()
    if args.paths < 1 or not (math.isfinite(args.time_limit) and args.time_limit > 0):
        parser.error("--paths must be at least 1 and --time-limit positive")
    task = gym.make(args.env).unwrapped
    rng = np.random.default_rng(args.seed)
    paths = [random_path(rng) for _ in range(args.paths)]
    print(f"{args.paths} random paths (seed {args.seed}, 2-4 legs of 0.5-2.0 m, turns up to 150 deg), {args.env}'s ranges")
    print("| turn speed (m/s) | reachable turns | completed | time to complete: median / 90th percentile (s) |")
    print("|---|---|---|---|")
    for turn_speed in args.turn_speeds:
        for reachable in (False, True):
            params = PlannerParams(turn_speed=turn_speed, reachable_turns=reachable)
            times = []
            for path in paths:
                timed = ReferencePath(path.name, path.points, args.time_limit)
                trajectory, _, planner = follow_with_unicycle(timed, task.command_low, task.command_high, task.dt, params)
                if planner.done:
                    times.append(len(trajectory) * task.dt)
            median, p90 = np.percentile(times, [50, 90]) if times else (math.nan, math.nan)
            print(f"| {turn_speed:g} | {reachable} | {len(times)} of {args.paths} | {median:.1f} / {p90:.1f} |")


if __name__ == "__main__":
    main()
