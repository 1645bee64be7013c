"""Each registered sgpo_envs task's env steps/s next to the raw MuJoCo control-step rate of the same model.

The raw rate runs ``frame_skip`` mj_step calls per control step with the same (random) controls and
nothing else; the env rate includes observations, rewards, termination and the Gymnasium wrappers.
Both are measured back to back in each of ``--rounds`` rounds and the median ratio is printed, so a
change in the machine's speed during the run (another process, clock scaling) does not skew it.

    python benchmarks/bench_tasks.py --steps 3000 --rounds 3
"""

import argparse
import time

import gymnasium as gym
import mujoco
import numpy as np

import sgpo_envs  # noqa: F401


def env_rate(env_id: str, steps: int, seed: int) -> float:
    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def raw_rate(env_id: str, steps: int, seed: int) -> float:
    unwrapped = gym.make(env_id).unwrapped
    model, data = unwrapped.model, unwrapped.data
    unwrapped.reset(seed=seed)
    low, high = model.actuator_ctrlrange.T
    controls = np.random.default_rng(seed).uniform(low, high, size=(steps, model.nu))
    floating_base = model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    start = time.perf_counter()
    for control in controls:
        data.ctrl[:] = control
        for _ in range(unwrapped.frame_skip):
            mujoco.mj_step(model, data)
        if floating_base and data.qpos[2] < 0.2:  # fallen: start again, as the env does
            mujoco.mj_resetData(model, data)
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    print(f"# {args.steps} control steps each, one core, random actions; medians of {args.rounds} back-to-back rounds")
    for env_id in sorted(k for k in gym.registry if k.startswith("sgpo_envs/")):
        rates = np.array([(env_rate(env_id, args.steps, args.seed), raw_rate(env_id, args.steps, args.seed)) for _ in range(args.rounds)])
        env_sps, raw_sps = np.median(rates, axis=0)
        ratios = rates[:, 0] / rates[:, 1]
        print(
            f"{env_id:40s} env {env_sps:8.0f} steps/s   raw MuJoCo {raw_sps:8.0f} steps/s   "
            f"ratio {np.median(ratios):.2f} (rounds {ratios.min():.2f}..{ratios.max():.2f})"
        )


if __name__ == "__main__":
    main()
