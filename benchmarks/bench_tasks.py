"""Each registered sgpo_envs task's env steps/s next to the raw MuJoCo control-step rate of the same model.

The raw rate replays, with nothing but MuJoCo calls, the physics of the env's own rollout: the same
controls at every control step (``frame_skip`` mj_step calls each) and, where the env reset, the
same reset state (mj_setState and mj_forward). Both rates therefore integrate the same trajectory,
and their ratio is what observations, rewards, termination checks and the Gymnasium wrappers cost.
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

INTEGRATION_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def random_actions(env: gym.Env, steps: int, seed: int) -> list[np.ndarray]:
    env.action_space.seed(seed)
    return [env.action_space.sample() for _ in range(steps)]


def env_rate(env_id: str, steps: int, seed: int) -> float:
    env = gym.make(env_id)
    env.reset(seed=seed)
    actions = random_actions(env, steps, seed)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def record_physics(env_id: str, steps: int, seed: int) -> tuple[np.ndarray, np.ndarray, dict[int, np.ndarray]]:
    """The env's rollout of ``env_rate`` as physics inputs: the initial integration state, the controls of
    each control step (steps, nu) and, by step index, the state the env reset to after that step."""
    env = gym.make(env_id)
    env.reset(seed=seed)
    model, data = env.unwrapped.model, env.unwrapped.data
    state = np.empty(mujoco.mj_stateSize(model, INTEGRATION_STATE))
    mujoco.mj_getState(model, data, state, INTEGRATION_STATE)
    initial, controls, resets = state.copy(), np.empty((steps, model.nu)), {}
    for index, action in enumerate(random_actions(env, steps, seed)):
        _, _, terminated, truncated, _ = env.step(action)
        controls[index] = data.ctrl
        if terminated or truncated:
            env.reset()
            mujoco.mj_getState(model, data, state, INTEGRATION_STATE)
            resets[index] = state.copy()
    return initial, controls, resets


def raw_rate(env_id: str, steps: int, seed: int) -> float:
    initial, controls, resets = record_physics(env_id, steps, seed)
    unwrapped = gym.make(env_id).unwrapped
    model, data, frame_skip = unwrapped.model, unwrapped.data, unwrapped.frame_skip
    mujoco.mj_setState(model, data, initial, INTEGRATION_STATE)
    mujoco.mj_forward(model, data)
    start = time.perf_counter()
    for index, control in enumerate(controls):
        data.ctrl[:] = control
        mujoco.mj_step(model, data, nstep=frame_skip)
        if index in resets:
            mujoco.mj_resetData(model, data)
            mujoco.mj_setState(model, data, resets[index], INTEGRATION_STATE)
            mujoco.mj_forward(model, data)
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
