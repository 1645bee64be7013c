"""What a robot engineer asks of "stable": velocity-task controllers under pushes, sensor noise, foot friction,
payload and the training disturbances on the five paths (``sgpo robustness``).

Every controller meets the same trials (start states, push times and directions from ``--seed``). The task is the
run's own env id built on its robot's disturbed spec (``sgpo_envs.tasks.robots.DISTURBED_ROBOTS``: the noise-free
H1 and legs-only G1 take the noise ranges and foot geoms of their disturbed versions), with the training events off
except where a measurement turns them on:

- push recovery: walk under ``PUSH_COMMAND`` for a start time drawn in ``SETTLE_RANGE_S``, then add a base velocity of
  each magnitude in each of ``directions`` directions (in the heading frame); a trial succeeds when the robot does not
  fall within ``RECOVERY_S`` and its planar speed error over the last second of that window is under
  ``RECOVERY_ERROR``. Per magnitude the success rate; the largest magnitude survived in at least 90% of the trials;
- sensor noise: tracking error and falls under ``PUSH_COMMAND`` with the observation noise scaled by each factor of
  the training ranges (0 = clean);
- friction and payload: the same with every foot's friction set to each value, and with each mass added to the base;
- paths: the five reference paths (``sgpo paths``' planner) with the training pushes and noise on.
"""

import csv
import json
import math
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

from sgpo_sb3.zoo.evaluation import Controller, unique_path
from sgpo_sb3.zoo.velocity import SETTLE_S, WINDOW_S, track_command, velocity_task

PUSH_COMMAND = (0.5, 0.0, 0.0)  # m/s forward: a steady walk every shipped controller tracks
PUSH_MAGNITUDES = (0.25, 0.5, 1.0, 1.5, 2.0)  # m/s
PUSH_DIRECTIONS = 8
SETTLE_RANGE_S = (2.0, 4.0)
RECOVERY_S = 3.0
RECOVERY_ERROR = 0.3  # m/s
NOISE_SCALES = (0.0, 1.0, 2.0, 4.0)
FRICTIONS = (0.2, 0.5, 1.0, 1.5)
PAYLOADS_KG = (0.0, 5.0, 10.0)
SURVIVED_SHARE = 0.9
SWEEP_UNITS = {"noise": "scale", "friction": "friction", "payload": "kg"}  # each sweep's row key for its value
# what the command accepts (a clear error beyond): magnitudes in m/s, scales of the training noise, friction, kg
LIMITS = {"pushes": (0.0, 5.0), "noise_scales": (0.0, 10.0), "frictions": (0.0, 3.0), "payloads": (0.0, 100.0)}


def check_values(name: str, values: Sequence[float], allow_zero: bool) -> None:
    """A ValueError naming ``--<name>`` for a value that is NaN, infinite, negative (zero where not allowed) or beyond
    its limit."""
    low, high = LIMITS[name]
    for value in values:
        if not math.isfinite(value) or value < low or value > high or (value == low and not allow_zero):
            bound = f"{'>=' if allow_zero else '>'} {low:g} and <= {high:g}"
            raise ValueError(f"--{name.replace('_', '-')} {value!r}: each value must be finite, {bound}")


def disturbed_robot(env_id: str) -> str:
    """The robot spec a velocity task's controllers are measured on: its own when it has events, else its disturbed
    version; a ValueError naming a task that has neither."""
    from sgpo_envs.tasks.robots import DISTURBED_ROBOTS, ROBOTS

    robot = gym.spec(env_id).kwargs.get("robot")
    if isinstance(robot, str) and robot in ROBOTS and ROBOTS[robot]().events:
        return robot
    if robot not in DISTURBED_ROBOTS:
        raise ValueError(
            f"{env_id} has no disturbed version to measure robustness on (robots with one: {sorted(DISTURBED_ROBOTS)})"
        )
    return DISTURBED_ROBOTS[robot]


def make_task(env_id: str, noise_scale: float = 0.0, friction: float | None = None, payload_kg: float = 0.0) -> gym.Env:
    """The task of ``env_id`` on its disturbed robot, commands held, its events off, the noise at ``noise_scale``, every
    foot's friction set to ``friction`` (None: the model's) and ``payload_kg`` on the base."""
    from sgpo_envs.tasks.events import randomize_foot_friction

    env = gym.make(env_id, resample_commands=False, robot=disturbed_robot(env_id), events=[], noise_scale=noise_scale)
    task = env.unwrapped
    if friction is not None:
        geoms = task.robot.events["foot_friction"].params["geoms"]  # type: ignore[attr-defined]
        randomize_foot_friction(task, np.random.default_rng(0), geoms, (friction, friction))
    if payload_kg:
        task.model.body_mass[task.base_id] += payload_kg  # type: ignore[attr-defined]
    return env


def _sweep_task(env_id: str, sweep: str, value: float) -> Callable[[], gym.Env]:
    """A builder of the task at one value of a sweep (``noise``, ``friction`` or ``payload``)."""
    if sweep == "noise":
        return partial(make_task, env_id, noise_scale=value)
    if sweep == "friction":
        return partial(make_task, env_id, friction=value)
    return partial(make_task, env_id, payload_kg=value)


def push_trial(controller: Controller, env: gym.Env, magnitude: float, direction: float, seed: int) -> dict[str, Any]:
    """One push trial (see the module docstring): its start time, whether the robot fell before or after the push,
    its speed error over the last second of the recovery window, and success."""
    task = velocity_task(env, "the robustness task")
    from sgpo_envs.tasks.events import apply_push

    settle_s = float(np.random.default_rng(seed).uniform(*SETTLE_RANGE_S))
    th.manual_seed(seed)
    obs, info = env.reset(seed=seed, options={"command": PUSH_COMMAND})
    settle_steps, recovery_steps, window = (round(s / task.dt) for s in (settle_s, RECOVERY_S, WINDOW_S))
    positions, fell_before, fell_after = [], False, False
    for step in range(settle_steps + recovery_steps):
        if step == settle_steps:
            yaw = float(info["base_yaw"])
            angle = yaw + direction
            apply_push(env.unwrapped, [magnitude * math.cos(angle), magnitude * math.sin(angle), 0.0])
        obs, _, terminated, truncated, info = env.step(controller(obs))
        if step >= settle_steps + recovery_steps - window - 1:
            positions.append((np.array(info["base_position"][:2]), float(info["base_yaw"])))
        if terminated or truncated:
            fell_before, fell_after = (step < settle_steps, step >= settle_steps) if terminated else (False, False)
            break
    error: float | None = None  # not measured: the robot fell
    if not (fell_before or fell_after) and len(positions) > window:
        (start, start_yaw), (end, _) = positions[0], positions[-1]
        heading = np.array([math.cos(start_yaw), math.sin(start_yaw)])
        moved = (end - start) / (window * task.dt)
        forward, lateral = moved @ heading, heading[0] * moved[1] - heading[1] * moved[0]
        error = float(math.hypot(forward - PUSH_COMMAND[0], lateral - PUSH_COMMAND[1]))
    success = error is not None and error < RECOVERY_ERROR
    return {
        "magnitude": magnitude,
        "direction_rad": direction,
        "seed": seed,
        "push_at_s": settle_s,
        "fell_before_push": fell_before,
        "fell": fell_after,
        "speed_error": error,
        "success": bool(success),
    }


def push_recovery(
    controller: Controller, env_id: str, magnitudes: Sequence[float], directions: int, trials: int, seed: int
) -> dict[str, Any]:
    """``push_trial`` for every magnitude, direction and trial (seeds ``seed + k``, the same k for every magnitude)."""
    env = make_task(env_id)
    found = []
    for magnitude in magnitudes:
        for k in range(directions * trials):
            direction = 2 * math.pi * (k % directions) / directions
            found.append(push_trial(controller, env, magnitude, direction, seed + k))
    env.close()
    rates = {str(m): float(np.mean([t["success"] for t in found if t["magnitude"] == m])) for m in magnitudes}
    survived = [m for m in sorted(magnitudes) if rates[str(m)] >= SURVIVED_SHARE]
    return {
        "command": list(PUSH_COMMAND),
        "directions": directions,
        "trials_per_direction": trials,
        "recovery_s": RECOVERY_S,
        "recovery_error": RECOVERY_ERROR,
        "success_rate": rates,
        "falls": {
            str(m): int(sum(t["fell"] or t["fell_before_push"] for t in found if t["magnitude"] == m)) for m in magnitudes
        },
        "largest_survived_90": max(survived) if survived else 0.0,
        "trials": found,
    }


def disturbed_path_kwargs(robot: str) -> dict[str, Any]:
    """The task arguments of the paths under the training disturbances on ``robot`` (``disturbed_robot``'s answer): its
    pushes and observation noise (no start-pose or friction events: a path starts where the planner expects the robot)."""
    return {"robot": robot, "events": ["push_robot"], "noise_scale": 1.0}


def tracking_under(
    controller: Controller, env_id: str, episodes: int, seed: int, make_env: Callable[[], gym.Env]
) -> dict[str, Any]:
    """Tracking error and falls under ``PUSH_COMMAND`` on the env ``make_env`` builds."""
    row = track_command(controller, env_id, PUSH_COMMAND, episodes, seed, make_env=make_env)
    return {key: row[key] for key in ("error_vel_xy", "error_vel_yaw", "falls", "episodes", "length_mean")}


def robustness(
    controllers: dict[str, Controller],
    env_id: str,
    seed: int,
    episodes: int,
    magnitudes: Sequence[float] = PUSH_MAGNITUDES,
    directions: int = PUSH_DIRECTIONS,
    trials: int = 1,
    noise_scales: Sequence[float] = NOISE_SCALES,
    frictions: Sequence[float] = FRICTIONS,
    payloads: Sequence[float] = PAYLOADS_KG,
    paths: dict[str, Any] | None = None,
    planner: Any = None,
) -> dict[str, Any]:
    """Every measurement of the module docstring for every controller, on the same trials (``planner``: the
    ``PlannerParams`` of the paths)."""
    robot = disturbed_robot(env_id)
    results: dict[str, Any] = {
        "env": env_id,
        "robot": robot,
        "seed": seed,
        "episodes": episodes,
        "settle_s": SETTLE_S,
        "controllers": {},
    }
    threads = th.get_num_threads()
    th.set_num_threads(1)
    try:
        for label, controller in controllers.items():
            entry: dict[str, Any] = {"push": push_recovery(controller, env_id, magnitudes, directions, trials, seed)}
            for key, values in (("noise", noise_scales), ("friction", frictions), ("payload", payloads)):
                entry[key] = [
                    {
                        SWEEP_UNITS[key]: value,
                        **tracking_under(controller, env_id, episodes, seed, _sweep_task(env_id, key, value)),
                    }
                    for value in values
                ]
            results["controllers"][label] = entry
        if paths:
            from sgpo_sb3.zoo.path_following import path_study, path_summaries

            disturbed = disturbed_path_kwargs(robot)
            study = path_study(controllers, env_id, paths, episodes, seed, params=planner, env_kwargs=disturbed)
            results["paths"] = {
                "env_kwargs": disturbed,
                "planner": study["planner"],
                "summary": path_summaries(study["results"]),
            }
    finally:
        th.set_num_threads(threads)
    return results


def format_robustness(results: dict[str, Any]) -> str:
    lines = [f"{results['env']} (measured on {results['robot']}), seed {results['seed']}"]
    for label, entry in results["controllers"].items():
        push = entry["push"]
        rates = ", ".join(f"{m} m/s {r:.0%}" for m, r in push["success_rate"].items())
        lines.append(f"{label}: push recovery {rates}; survives {push['largest_survived_90']} m/s in >= 90% of trials")
        for key, unit in SWEEP_UNITS.items():
            lines.append(
                f"  {key}: "
                + "; ".join(
                    f"{row[unit]:g}: |v_xy| {row['error_vel_xy']:.3f} |w_z| {row['error_vel_yaw']:.3f} falls {row['falls']}"
                    for row in entry[key]
                )
            )
    for path, per_path in results.get("paths", {}).get("summary", {}).items():
        lines.append(
            f"{path} (training pushes and noise): "
            + "; ".join(
                f"{label} {s['completed']}/{s['episodes']} done, {s['falls']} falls, {s['cross_track_mean']['mean']:.3f} m"
                for label, s in per_path.items()
            )
        )
    return "\n".join(lines)


def write_robustness(results: dict[str, Any], folder: Path) -> list[Path]:
    """``robustness.json``, ``robustness.csv`` (one row per controller and measurement) and ``push_recovery.png``
    (success rate against push magnitude, one curve per controller) in ``folder``; nothing is overwritten."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    json_path = unique_path(folder / "robustness.json")
    json_path.write_text(json.dumps(results, indent=1) + "\n")
    csv_path = unique_path(folder / "robustness.csv")
    with csv_path.open("w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(["controller", "measurement", "value", "success_rate", "error_vel_xy", "error_vel_yaw", "falls"])
        for label, entry in results["controllers"].items():
            for magnitude, rate in entry["push"]["success_rate"].items():
                writer.writerow([label, "push_m_s", magnitude, rate, "", "", entry["push"]["falls"][magnitude]])
            for key, unit in SWEEP_UNITS.items():
                for row in entry[key]:
                    writer.writerow([label, key, row[unit], "", row["error_vel_xy"], row["error_vel_yaw"], row["falls"]])
    written = [json_path, csv_path]
    from sgpo_sb3.common.extras import require

    matplotlib = require("matplotlib", "report", "sgpo robustness (its figure)")
    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    figure, axis = plt.subplots(figsize=(5.5, 3.6))
    for label, entry in results["controllers"].items():
        rates = entry["push"]["success_rate"]
        axis.plot([float(m) for m in rates], list(rates.values()), marker="o", label=label)
    axis.axhline(SURVIVED_SHARE, color="grey", linewidth=0.8, linestyle="--")
    axis.set_xlabel("push (added base velocity, m/s)")
    axis.set_ylabel("recovered")
    axis.set_ylim(-0.03, 1.03)
    axis.set_title(f"{results['env']}: push recovery")
    axis.legend(fontsize=7)
    png = unique_path(folder / "push_recovery.png")
    figure.savefig(png, dpi=110, bbox_inches="tight")
    plt.close(figure)
    return [*written, png]
