"""The success rate of a run's deterministic controllers on a task whose ``info`` says ``is_success`` (Franka lift:
the cube within 2 cm of its target), read at each episode's end; episode i reset with seed ``--seed + i``.

    python benchmarks/success_rate.py --env sgpo_envs/Lift-Cube-Franka-v0 --run RUN [--episodes 20] [--seed 6000] [--json F]
        [--checkpoint STEPS]

Run folders hold SB3 model zips (unpickled): trusted input only.
"""

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np
from result_files import add_json_flag, refuse_existing, write_figures

from sgpo_sb3.zoo.evaluation import controller_file, controllers_of_run


def success_rate(controller, env_id: str, episodes: int, seed: int) -> dict:
    env = gym.make(env_id)
    successes, returns, terms, heights = [], [], [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        done, total, info, episode_terms, height = False, 0.0, {}, {}, -np.inf
        while not done:
            obs, reward, terminated, truncated, info = env.step(controller(obs))
            total += float(reward)
            done = terminated or truncated
            for name, value in info.get("reward_terms", {}).items():
                episode_terms[name] = episode_terms.get(name, 0.0) + float(value)
            if "cube_position" in info:
                height = max(height, float(info["cube_position"][2]))
        successes.append(bool(info["is_success"]))
        returns.append(total)
        terms.append(episode_terms)
        heights.append(height)
    env.close()
    # what the return is made of (Franka: a lifting term without goal tracking is a cube thrown rather than carried)
    term_means = {name: float(np.mean([t.get(name, 0.0) for t in terms])) for name in terms[0]} if terms else {}
    figures = {"success_rate": float(np.mean(successes)), "successes": successes, "return_mean": float(np.mean(returns))}
    figures["reward_terms_mean"] = term_means
    if np.isfinite(heights).all():
        figures["highest_cube_z"] = heights
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", required=True)
    parser.add_argument("--run", type=Path, required=True)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=6000)
    parser.add_argument("--checkpoint", type=int, metavar="STEPS", help="a ppo or genpo run's checkpoint of STEPS env steps")
    add_json_flag(parser)
    args = parser.parse_args()
    refuse_existing(parser, args.json)
    if args.episodes < 1:
        parser.error(f"--episodes must be at least 1, got {args.episodes}")
    try:
        controllers = controllers_of_run(args.run, args.env, checkpoint_steps=args.checkpoint)
        model = controller_file(args.run, args.env, checkpoint_steps=args.checkpoint).name
    except (FileNotFoundError, ValueError) as error:
        parser.error(str(error))
    seeds = [args.seed, args.seed + args.episodes - 1]
    results = {"env": args.env, "run": str(args.run), "model": model, "seeds": seeds, "controllers": {}}
    for label, controller in controllers.items():
        figures = success_rate(controller, args.env, args.episodes, args.seed)
        results["controllers"][label] = figures
        print(
            f"{label}: success {figures['success_rate']:.0%} of {args.episodes} episodes, return {figures['return_mean']:.2f}"
        )
        print("  per episode, by term: " + ", ".join(f"{k} {v:.2f}" for k, v in figures["reward_terms_mean"].items()))
    write_figures(args.json, results)


if __name__ == "__main__":
    main()
