"""Final distance to the goal and success rate on a gymnasium-robotics goal task, for run folders and a uniformly
random policy, on the study's evaluation episodes (env seeds 1000.., torch seeded alike).

    python benchmarks/goal_distance.py --env FetchReachDense-v4 --run RUN [--run RUN ...] [--episodes 10]

Each run folder gives its controllers as ``sgpo paths`` reads them (ppo; genpo-zero and genpo-random; steergenpo).
The final distance is ||achieved_goal - desired_goal|| after the episode's last step (m); success is the task's
``info["is_success"]`` at that step.
"""

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch as th

import sgpo_envs  # noqa: F401  (registers gymnasium-robotics' tasks)
from sgpo_sb3.zoo.evaluation import controllers_of_run


def final_distances(controller, env_id: str, episodes: int, seed: int) -> tuple[list[float], list[float]]:
    env = gym.make(env_id)
    distances, successes = [], []
    for episode in range(episodes):
        th.manual_seed(seed + episode)
        obs, _ = env.reset(seed=seed + episode)
        done, info = False, {}
        while not done:
            obs, _, terminated, truncated, info = env.step(controller(obs))
            done = terminated or truncated
        distances.append(float(np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"])))
        successes.append(float(info.get("is_success", 0.0)))
    env.close()
    return distances, successes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="FetchReachDense-v4")
    parser.add_argument("--run", dest="runs", type=Path, action="append", default=[])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1000)
    args = parser.parse_args()
    th.set_num_threads(1)
    space, rng = gym.make(args.env).action_space, np.random.default_rng(args.seed)
    controllers = {"uniform random": lambda obs: rng.uniform(space.low, space.high).astype(space.dtype)}
    for run in args.runs:
        for label, controller in controllers_of_run(run, args.env).items():
            controllers[
                f"{label} ({run.parent.parent.name if run.parent.name in ('ppo', 'genpo', 'steergenpo') else run})"
            ] = controller
    print(
        f"{args.env}: {args.episodes} episodes (seeds {args.seed}..{args.seed + args.episodes - 1}); final distance to the "
        "goal (m), success"
    )
    for label, controller in controllers.items():
        distances, successes = final_distances(controller, args.env, args.episodes, args.seed)
        print(f"{label:<55} {np.mean(distances):.4f} ± {np.std(distances):.4f}   success {100 * np.mean(successes):5.1f}%")


if __name__ == "__main__":
    main()
