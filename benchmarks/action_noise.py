"""What a task pays an untrained Gaussian policy: episodes of actions a ~ N(0, std^2 I), clipped to the action
space, for a few stds, with the episode return, its length and the mean per-step value of each reward term the
task reports in ``info`` (``reward_*``).

    python benchmarks/action_noise.py --env Ant-v5 --std 1.0 0.7 0.5 0.0 [--episodes 10] [--seed 5000]

A PPO run starts near such a policy (its initial action std is ``exp(log_std_init)``); where the noise alone costs
more per step than staying alive pays, an early fall scores best and a run can settle there.
"""

import argparse
from collections import defaultdict

import gymnasium as gym
import numpy as np


def noise_episodes(env_id: str, std: float, episodes: int, seed: int) -> dict[str, float]:
    """Mean over ``episodes`` of the return, the length and each ``reward_*`` term's per-step mean."""
    env = gym.make(env_id)
    rng = np.random.default_rng(seed)
    space = env.action_space
    if not isinstance(space, gym.spaces.Box):
        raise ValueError(f"{env_id}: action noise needs a Box action space, not {space}")
    low, high = space.low, space.high
    totals: dict[str, list[float]] = defaultdict(list)
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        ret, steps, done = 0.0, 0, False
        terms: dict[str, float] = defaultdict(float)
        while not done:
            action = np.clip(std * rng.standard_normal(space.shape), low, high)
            _, reward, terminated, truncated, info = env.step(action)
            ret, steps, done = ret + float(reward), steps + 1, terminated or truncated
            for key, value in info.items():
                if key.startswith("reward_"):
                    terms[key] += float(value)
        totals["return"].append(ret)
        totals["length"].append(steps)
        for key, value in terms.items():
            totals[key + " per step"].append(value / steps)
    env.close()
    return {key: float(np.mean(values)) for key, values in totals.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="Ant-v5")
    parser.add_argument("--std", type=float, nargs="+", default=[1.0, 0.7, 0.5, 0.0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=5000, help="env seed of the first episode (and of the noise)")
    args = parser.parse_args()
    if args.episodes < 1 or any(std < 0 for std in args.std):
        parser.error("--episodes must be at least 1 and every --std at least 0")
    rows = {std: noise_episodes(args.env, std, args.episodes, args.seed) for std in args.std}
    columns = list(next(iter(rows.values())))
    print(f"{args.env}, {args.episodes} episodes per std, env seeds {args.seed}..{args.seed + args.episodes - 1}")
    print("| action std | " + " | ".join(columns) + " |")
    print("|---|" + "---|" * len(columns))
    for std, row in rows.items():
        print(f"| {std:g} | " + " | ".join(f"{row.get(column, float('nan')):.2f}" for column in columns) + " |")


if __name__ == "__main__":
    main()
