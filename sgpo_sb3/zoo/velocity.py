"""Command tracking on the velocity tasks: hold a command, measure what the base does.

For the walking experiments and for a planner that drives ``set_command``: every episode starts from
``reset(seed=seed + i, options={"command": command})`` with commands held fixed, and the base velocity
is measured from the base position and yaw the task reports in ``info`` (heading frame, per policy step).
The tracking errors ``error_vel_xy`` (mean ``||v_xy - v_cmd_xy||``, m/s) and ``error_vel_yaw`` (mean ``|w_z - w_cmd|``,
rad/s) average the velocities over windows of ``WINDOW_S`` (the base's displacement and yaw change per window,
so a gait's sway does not count as error) and leave out each episode's first ``SETTLE_S`` seconds, the start
from standing; ``*_step`` are the same errors per policy step (mjlab's metric, sway included).
``COMMAND_GRID`` is the fixed set of commands every shipped controller is measured on.
"""

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol, cast

import gymnasium as gym
import numpy as np

import sgpo_envs  # noqa: F401  (registers the project's tasks for gym.make)
from sgpo_sb3.zoo.evaluation import Controller, unique_path

SETTLE_S = 1.0
WINDOW_S = 1.0
# turning in place both ways, walking turns both ways, straight at two speeds, standing
COMMAND_GRID = (
    (0.0, 0.0, 0.8),
    (0.0, 0.0, -0.8),
    (0.5, 0.0, 0.5),
    (0.5, 0.0, -0.5),
    (0.5, 0.0, 0.0),
    (1.0, 0.0, 0.0),
    (0.0, 0.0, 0.0),
)


class VelocityTask(Protocol):
    """The command protocol of the velocity tasks (sgpo_envs' legged tasks, mjlab's through MjlabEnv)."""

    dt: float
    command_low: np.ndarray  # (3,) lowest (v_x, v_y, w_z)
    command_high: np.ndarray

    def set_command(self, v_x: float, v_y: float, w_z: float) -> np.ndarray: ...


def velocity_task(env: gym.Env, env_id: str) -> VelocityTask:
    """The unwrapped task of ``env`` as a velocity task; a ValueError naming ``env_id`` when it takes no commands."""
    task = env.unwrapped
    if not all(hasattr(task, name) for name in ("dt", "set_command", "command_low", "command_high")):
        raise ValueError(f"{env_id} is not a velocity task (it takes no velocity commands)")
    return cast(VelocityTask, task)


def velocity_task_env(env_id: str, time_limit_s: float | None = None, **kwargs) -> gym.Env:
    """``gym.make(env_id)`` of a velocity task with its commands held (set from outside: ``reset(options=...)`` or
    ``set_command``), its episodes ``time_limit_s`` long if given; a ValueError naming any other env."""
    probe = gym.make(env_id)
    task = velocity_task(probe, env_id)
    probe.close()
    if time_limit_s is not None:
        kwargs["max_episode_steps"] = math.ceil(time_limit_s / task.dt)
    return gym.make(env_id, resample_commands=False, **kwargs)


def track_command(
    controller: Controller,
    env_id: str,
    command: tuple[float, float, float],
    episodes: int,
    seed: int,
    make_env: "Callable[[], gym.Env] | None" = None,
) -> dict[str, Any]:
    """Return, length, falls and the base's mean heading-frame velocity (v_forward, v_lateral, w_z) under a held command.

    :param make_env: builds the task (commands held); by default ``velocity_task_env(env_id)``
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    env = velocity_task_env(env_id) if make_env is None else make_env()
    dt = velocity_task(env, env_id).dt
    settle_steps, window = round(SETTLE_S / dt), round(WINDOW_S / dt)
    returns, lengths, falls, velocities, step_errors, window_errors = [], [], 0, [], [], []
    for episode in range(episodes):
        obs, info = env.reset(seed=seed + episode, options={"command": command})
        total, steps, done, episode_velocities = 0.0, 0, False, []
        while not done:
            previous_position, previous_yaw = info["base_position"], info["base_yaw"]
            obs, reward, terminated, truncated, info = env.step(controller(obs))
            heading = np.array([np.cos(previous_yaw), np.sin(previous_yaw)])
            step_xy = info["base_position"][:2] - previous_position[:2]
            yaw_step = np.angle(np.exp(1j * (info["base_yaw"] - previous_yaw)))  # wrapped to (-pi, pi]
            velocity = [step_xy @ heading / dt, (heading[0] * step_xy[1] - heading[1] * step_xy[0]) / dt, yaw_step / dt]
            episode_velocities.append(velocity)
            total, steps, done = total + float(reward), steps + 1, terminated or truncated
        velocities += episode_velocities
        settled = np.array(episode_velocities[settle_steps:]).reshape(-1, 3)
        step_errors.append(_errors(settled, command))
        n_windows = len(settled) // window
        window_errors.append(_errors(settled[: n_windows * window].reshape(n_windows, window, 3).mean(axis=1), command))
        returns.append(total)
        lengths.append(steps)
        falls += int(terminated)
    env.close()
    v_forward, v_lateral, yaw_rate = np.mean(velocities, axis=0)
    all_steps, all_windows = np.concatenate(step_errors), np.concatenate(window_errors)
    error_xy, error_yaw = all_windows.mean(axis=0) if len(all_windows) else (float("nan"), float("nan"))
    step_xy, step_yaw = all_steps.mean(axis=0) if len(all_steps) else (float("nan"), float("nan"))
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
        "error_vel_xy": float(error_xy),
        "error_vel_yaw": float(error_yaw),
        "error_vel_xy_step": float(step_xy),
        "error_vel_yaw_step": float(step_yaw),
        "window_s": WINDOW_S,
        "settle_s": SETTLE_S,
    }


def _errors(velocities: np.ndarray, command: tuple[float, float, float]) -> np.ndarray:
    """(n, 2): ``||v_xy - v_cmd_xy||`` and ``|w_z - w_cmd|`` of (n, 3) velocities (v_forward, v_lateral, w_z)."""
    return np.stack(
        [np.hypot(velocities[:, 0] - command[0], velocities[:, 1] - command[1]), np.abs(velocities[:, 2] - command[2])], axis=1
    )


def track_grid(controller: Controller, env_id: str, episodes: int, seed: int) -> dict:
    """``track_command`` on every command of ``COMMAND_GRID`` (the same episode seeds for each), with the worst errors."""
    rows = [track_command(controller, env_id, command, episodes, seed) for command in COMMAND_GRID]
    return {
        "grid": rows,
        "episodes_per_command": episodes,
        "seeds": [seed, seed + episodes - 1],
        "max_error_vel_xy": max(row["error_vel_xy"] for row in rows),
        "max_error_vel_yaw": max(row["error_vel_yaw"] for row in rows),
        "falls": sum(row["falls"] for row in rows),
    }


def format_grid(results: dict, title: str) -> str:
    lines = [title, "command (v_x, v_y, w_z)   v_fwd    w_z   |v_xy err|  |w_z err|  falls"]
    for row in results["grid"]:
        c = row["command"]
        lines.append(
            f"({c[0]:4.1f}, {c[1]:4.1f}, {c[2]:4.1f})        {row['forward_velocity']:6.3f} {row['yaw_rate']:6.3f}"
            f"   {row['error_vel_xy']:8.3f}   {row['error_vel_yaw']:8.3f}  {row['falls']}/{row['episodes']}"
        )
    lines.append(
        f"worst: |v_xy err| {results['max_error_vel_xy']:.3f} m/s, |w_z err| {results['max_error_vel_yaw']:.3f} rad/s, falls "
        f"{results['falls']}"
    )
    return "\n".join(lines)


def format_tracking(results: dict[str, Any], title: str) -> str:
    c = results["command"]
    return "\n".join(
        [
            title,
            f"command (v_x, v_y, w_z) = ({c[0]:.2f}, {c[1]:.2f}, {c[2]:.2f})",
            f"return {results['return_mean']:.2f} +/- {results['return_std']:.2f}, length {results['length_mean']:.1f} steps, "
            f"falls {results['falls']}/{results['episodes']}",
            f"base velocity: forward {results['forward_velocity']:.3f} m/s, lateral {results['lateral_velocity']:.3f} m/s, "
            f"yaw rate {results['yaw_rate']:.3f} rad/s (heading frame, mean over all steps)",
            f"tracking error ({WINDOW_S:.0f} s windows, after {SETTLE_S:.0f} s): |v_xy| {results['error_vel_xy']:.3f} m/s, "
            f"|w_z| {results['error_vel_yaw']:.3f} rad/s",
        ]
    )


def write_tracking(results: dict, folder: Path, name: str = "command_tracking.json") -> Path:
    """``name`` in ``folder`` (``_2``, ``_3``, ... if taken: nothing is overwritten)."""
    path = unique_path(Path(folder) / name)
    path.write_text(json.dumps(results, indent=2) + "\n")
    return path
