"""Command tracking on the velocity tasks: hold a command, measure what the base does.

For the walking experiments and for a planner that drives ``set_command``: every episode starts from
``reset(seed=seed + i, options={"command": command})`` with commands held fixed, and the base velocity
is measured from the base position and yaw the task reports in ``info`` (heading frame, per policy step).
"""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import sgpo_envs  # noqa: F401  (registers the project's tasks for gym.make)

from sgpo_sb3.zoo.evaluation import Controller, unique_path


def track_command(controller: Controller, env_id: str, command: tuple[float, float, float], episodes: int, seed: int) -> dict[str, float]:
    """Return, length, falls and the base's mean heading-frame velocity (v_forward, v_lateral, w_z) under a held command."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    env = gym.make(env_id, resample_commands=False)
    dt = env.unwrapped.dt
    returns, lengths, falls, velocities = [], [], 0, []
    for episode in range(episodes):
        obs, info = env.reset(seed=seed + episode, options={"command": command})
        total, steps, done = 0.0, 0, False
        while not done:
            previous_position, previous_yaw = info["base_position"], info["base_yaw"]
            obs, reward, terminated, truncated, info = env.step(controller(obs))
            heading = np.array([np.cos(previous_yaw), np.sin(previous_yaw)])
            step_xy = info["base_position"][:2] - previous_position[:2]
            yaw_step = np.angle(np.exp(1j * (info["base_yaw"] - previous_yaw)))  # wrapped to (-pi, pi]
            velocities.append([step_xy @ heading / dt, (heading[0] * step_xy[1] - heading[1] * step_xy[0]) / dt, yaw_step / dt])
            total, steps, done = total + float(reward), steps + 1, terminated or truncated
        returns.append(total)
        lengths.append(steps)
        falls += int(terminated)
    env.close()
    v_forward, v_lateral, yaw_rate = np.mean(velocities, axis=0)
    return {
        "command": list(command),
        "return_mean": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "length_mean": float(np.mean(lengths)),
        "falls": falls,
        "episodes": episodes,
        "forward_velocity": float(v_forward),
        "lateral_velocity": float(v_lateral),
        "yaw_rate": float(yaw_rate),
    }


def format_tracking(results: dict[str, float], title: str) -> str:
    c = results["command"]
    return "\n".join(
        [
            title,
            f"command (v_x, v_y, w_z) = ({c[0]:.2f}, {c[1]:.2f}, {c[2]:.2f})",
            f"return {results['return_mean']:.2f} +/- {results['return_std']:.2f}, length {results['length_mean']:.1f} steps, "
            f"falls {results['falls']}/{results['episodes']}",
            f"base velocity: forward {results['forward_velocity']:.3f} m/s, lateral {results['lateral_velocity']:.3f} m/s, "
            f"yaw rate {results['yaw_rate']:.3f} rad/s (heading frame, mean over all steps)",
        ]
    )


def write_tracking(results: dict[str, float], folder: Path) -> Path:
    """``command_tracking.json`` in ``folder`` (``_2``, ``_3``, ... if taken: nothing is overwritten)."""
    path = unique_path(Path(folder) / "command_tracking.json")
    path.write_text(json.dumps(results, indent=2) + "\n")
    return path
