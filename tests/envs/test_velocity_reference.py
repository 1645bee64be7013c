"""The velocity tasks against a recorded reference: observations, rewards and every weighted term.

The reference (``tests/data/velocity_reference.npz``) holds seeded rollouts of every robot, with random
actions, falls and resets, command resampling and a held command. A change that is meant to leave the
tasks as they are (a refactor, a speed-up) must reproduce it to 1e-12; a change that is meant to alter a
task records it anew, stated in the commit; a new task records its own rollouts, the others' kept as they are:

    python tests/envs/test_velocity_reference.py --record [ENV_ID ...]
"""

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import sgpo_envs  # noqa: F401  (registers the tasks)
from sgpo_envs.tasks import LEGGED_VELOCITY_TASKS

REFERENCE = Path(__file__).parents[1] / "data" / "velocity_reference.npz"
STEPS = 600  # past the 500-step command resampling
HELD_COMMAND_AT = 450  # from this step on the command is held (set_command, as a planner does)


def rollout(env_id: str, steps: int = STEPS, seed: int = 0) -> dict[str, np.ndarray]:
    """Observations (steps + 1, obs_dim), rewards, terminations and the weighted terms (steps, n_terms)."""
    env = gym.make(env_id)
    task = env.unwrapped
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    observations, rewards, terminated_flags, terms = [obs], [], [], []
    names = None
    for step in range(steps):
        if step == HELD_COMMAND_AT:
            task.resample_commands = False
            obs = task.set_command(*(0.5 * (task.command_low + task.command_high)))
            observations[-1] = obs
        action = rng.uniform(-0.6, 0.6, size=env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        names = names or sorted(info["reward_terms"])
        rewards.append(reward)
        terminated_flags.append(terminated or truncated)
        terms.append([info["reward_terms"][name] for name in names])
        if terminated or truncated:
            obs, _ = env.reset(seed=seed + step + 1)
        observations.append(obs)
    env.close()
    return {
        "observations": np.array(observations),
        "rewards": np.array(rewards),
        "done": np.array(terminated_flags),
        "terms": np.array(terms),
        "term_names": np.array(names),
    }


@pytest.mark.parametrize("env_id", sorted(LEGGED_VELOCITY_TASKS))
def test_velocity_task_matches_recorded_reference(env_id):
    recorded = np.load(REFERENCE)
    key = env_id.replace("/", "_")
    now = rollout(env_id)
    assert now["term_names"].tolist() == recorded[f"{key}/term_names"].tolist()
    assert np.array_equal(now["done"], recorded[f"{key}/done"])
    for name in ("observations", "rewards", "terms"):
        np.testing.assert_allclose(now[name], recorded[f"{key}/{name}"], rtol=0, atol=1e-12, err_msg=f"{env_id}: {name}")


def record(env_ids: list[str]) -> None:
    """Record the rollouts of ``env_ids`` (every task when empty), keeping the other tasks' recorded ones."""
    unknown = sorted(set(env_ids) - set(LEGGED_VELOCITY_TASKS))
    if unknown:
        raise SystemExit(f"not velocity tasks: {unknown}")
    arrays = dict(np.load(REFERENCE)) if env_ids and REFERENCE.exists() else {}
    for env_id in sorted(env_ids or LEGGED_VELOCITY_TASKS):
        arrays.update({f"{env_id.replace('/', '_')}/{name}": value for name, value in rollout(env_id).items()})
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **arrays)
    falls = {key.split("/")[0]: int(value.sum()) for key, value in arrays.items() if key.endswith("/done")}
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size / 1e3:.0f} kB); episode ends per task: {falls}")


if __name__ == "__main__" and sys.argv[1:2] == ["--record"]:
    record(sys.argv[2:])
