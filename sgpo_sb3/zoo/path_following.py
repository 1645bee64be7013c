"""Closed-loop path following on the velocity tasks (the paper's Fig. 3, measured): ``sgpo paths``.

Every controller follows every path from the same start states: episode i resets the env with seed
``seed + i`` (the task's own start perturbation) and seeds torch alike (the GenPO-random latents), and
the one shared :class:`~sgpo_envs.planning.PathPlanner` turns the base pose into the velocity command
the policy sees at each control step. The path is laid out from the base's start pose.

Metrics per episode: mean and max cross-track error (m, distance to the path at the planner's progress),
progress along the path within the time limit (%), mean absolute heading error to the path tangent (rad),
fall (the task terminated), action jitter (mean ||a_t - a_{t-1}||^2), the actions' variance (per joint about its
mean, summed over joints), the part of it above 5 Hz and that part's share of the power, time to complete (s).
Repeatability: the spread (std) of the mean cross-track error over episodes.
"""

import csv
import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

import sgpo_envs  # noqa: F401  (registers the project's tasks)
from sgpo_envs.planning import PathFrame, PathPlanner, PlannerParams, ReferencePath
from sgpo_sb3.common.extras import require
from sgpo_sb3.zoo.evaluation import Controller, unique_path
from sgpo_sb3.zoo.velocity import velocity_task, velocity_task_env

HIGH_FREQUENCY_HZ = 5.0
MARKER_EVERY_S = 2.0
VIDEO_SIZE = (320, 240)  # width, height of a recorded episode
VIDEO_EVERY = 2  # one frame per two control steps: 25 fps at the tasks' 50 Hz
TRAJECTORY_EVERY = 5  # the stored base trajectory: every fifth pose (10 Hz) and the last
METRICS = (
    "cross_track_mean",
    "cross_track_max",
    "progress_pct",
    "heading_error_mean",
    "jitter",
    "action_variance",
    "variance_above_5hz",
    "power_above_5hz",
    "time_s",
)


def velocity_env(env_id: str, time_limit_s: float, render: bool = False, **env_kwargs: Any) -> gym.Env:
    """The task with commands held (the planner sets them) and the path's time limit as its episode length;
    ``render``: rgb_array frames of VIDEO_SIZE (headless with MUJOCO_GL=egl); ``env_kwargs`` go to the task."""
    video = dict(render_mode="rgb_array", width=VIDEO_SIZE[0], height=VIDEO_SIZE[1]) if render else {}
    return velocity_task_env(env_id, time_limit_s, **video, **env_kwargs)


def power_above(actions: np.ndarray, dt: float, frequency: float = HIGH_FREQUENCY_HZ) -> float:
    """Share of the actions' power (per joint, mean removed, summed) above ``frequency`` Hz: (T, d) -> [0, 1]."""
    if len(actions) < 4:
        return 0.0
    spectrum = np.abs(np.fft.rfft(actions - actions.mean(axis=0), axis=0)) ** 2
    frequencies = np.fft.rfftfreq(len(actions), dt)
    total = spectrum[frequencies > 0].sum()
    return float(spectrum[frequencies > frequency].sum() / total) if total > 0 else 0.0


def variance_above(actions: np.ndarray, dt: float, frequency: float = 0.0) -> float:
    """Per-step variance of the actions' part above ``frequency`` Hz (per joint about its mean, summed over joints):
    (T, d) -> action units squared. ``frequency=0`` gives the whole variance; a fast oscillation of small amplitude
    can carry most of a weak signal's power and still add little variance."""
    if len(actions) < 4:
        return 0.0
    spectrum = np.fft.rfft(actions - actions.mean(axis=0), axis=0)
    spectrum[np.fft.rfftfreq(len(actions), dt) <= frequency] = 0
    part = np.fft.irfft(spectrum, n=len(actions), axis=0)
    return float(np.mean(np.sum(part**2, axis=1)))


def follow_path(
    controller: Controller,
    env: gym.Env,
    path: ReferencePath,
    seed: int,
    params: PlannerParams | None = None,
    frames: list | None = None,
) -> dict[str, Any]:
    """One episode of ``controller`` on ``path`` with the shared planner: metrics and the base trajectory (path frame).

    :param env: the velocity task made by ``velocity_env`` for this path's time limit
    :param frames: if given (and ``env`` renders), every VIDEO_EVERY-th frame is appended to it
    """
    task = velocity_task(env, env.spec.id if env.spec else type(env.unwrapped).__name__)
    th.manual_seed(seed)
    _, info = env.reset(seed=seed, options={"command": (0.0, 0.0, 0.0)})
    frame = PathFrame.at_start(info)
    planner = PathPlanner(path, task.command_low, task.command_high, params or PlannerParams())
    poses, actions, cross_track, heading, fell = [], [], [], [], False
    while True:
        xy, yaw = frame.pose(info)
        command = planner.update(xy, yaw)
        poses.append([float(xy[0]), float(xy[1]), yaw])
        cross_track.append(planner.cross_track)
        heading.append(abs(planner.heading_error))
        if frames is not None and len(poses) % VIDEO_EVERY == 1:
            frames.append(env.render())
        if planner.done:
            break
        action = np.asarray(controller(task.set_command(*command)))
        actions.append(action)
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            fell = bool(terminated)
            break
    taken = np.array(actions)
    jumps = np.sum(np.diff(taken, axis=0) ** 2, axis=1) if len(taken) > 1 else np.zeros(1)
    return {
        "seed": seed,
        "completed": planner.done,
        "fell": fell,
        "cross_track_mean": float(np.mean(cross_track)),
        "cross_track_max": float(np.max(cross_track)),
        "progress_pct": 100.0 if planner.done else 100.0 * planner.progress / path.length,
        "heading_error_mean": float(np.mean(heading)),
        "jitter": float(np.mean(jumps)),
        "action_variance": variance_above(taken, task.dt),
        "variance_above_5hz": variance_above(taken, task.dt, HIGH_FREQUENCY_HZ),
        "power_above_5hz": power_above(taken, task.dt),
        "time_s": len(actions) * task.dt,
        "trajectory": stored_trajectory(poses),
        "trajectory_dt_s": task.dt * TRAJECTORY_EVERY,
    }


def stored_trajectory(poses: list[list[float]]) -> list[list[float]]:
    """Every TRAJECTORY_EVERY-th pose and the last, rounded to 0.1 mm / 1e-4 rad (what the JSON keeps)."""
    kept = poses[::TRAJECTORY_EVERY] + ([poses[-1]] if (len(poses) - 1) % TRAJECTORY_EVERY else [])
    return [[round(v, 4) for v in pose] for pose in kept]


def summarize_episodes(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    figures: dict[str, Any] = {
        m: {"mean": float(np.mean([e[m] for e in episodes])), "std": float(np.std([e[m] for e in episodes]))} for m in METRICS
    }
    figures["falls"] = int(sum(e["fell"] for e in episodes))
    figures["completed"] = int(sum(e["completed"] for e in episodes))
    figures["episodes"] = len(episodes)
    figures["repeatability_m"] = figures["cross_track_mean"]["std"]
    return figures


def path_study(
    controllers: dict[str, Controller],
    env_id: str,
    paths: dict[str, ReferencePath],
    episodes: int,
    seed: int,
    record: Path | None = None,
    params: PlannerParams | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Every controller on every path, ``episodes`` each from the same start states, with one planner (``params``).

    :param env_kwargs: arguments of the task (e.g. the disturbed robot, its events and noise scale), recorded

    :param record: a folder: the first episode of every controller on every path is also written there as a video
        (``<path>_<controller>.mp4``, never overwriting)
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    params = params or PlannerParams()
    planner = {
        key: round(math.degrees(value), 3) if key in ("turn_in_place", "align_tolerance") else value
        for key, value in vars(params).items()
    }
    results: dict[str, Any] = {
        "env": env_id,
        "planner": {"type": "pure pursuit on the base pose (sgpo_envs.planning.PathPlanner), angles in degrees", **planner},
        "paths": {name: p.to_json() for name, p in paths.items()},
        "episodes": episodes,
        "seeds": [seed, seed + episodes - 1],
        "env_kwargs": dict(env_kwargs or {}),
        "results": {},
    }
    threads = th.get_num_threads()
    th.set_num_threads(1)
    try:
        for path_name, path in paths.items():
            # one env per path, reset per episode
            env = velocity_env(env_id, path.time_limit_s, render=record is not None, **(env_kwargs or {}))
            for label, controller in controllers.items():
                frames: list[np.ndarray] | None = [] if record is not None else None
                runs = [
                    follow_path(controller, env, path, seed + i, params, frames if i == 0 else None) for i in range(episodes)
                ]
                entry = {"summary": summarize_episodes(runs), "episodes": runs}
                if frames and record is not None:
                    video = unique_path(Path(record) / f"{path_name}_{label}.mp4".replace(" ", "_"))
                    entry["video"] = str(write_video(frames, video, fps=1.0 / (velocity_task(env, env_id).dt * VIDEO_EVERY)))
                results["results"].setdefault(path_name, {})[label] = entry
            env.close()
    finally:
        th.set_num_threads(threads)
    return results


def write_video(frames: list[np.ndarray], path: Path, fps: float) -> Path:
    """An mp4 of rgb frames (imageio's ffmpeg: the binary its wheel ships)."""
    imageio = require("imageio", "video", "sgpo paths --record")
    require("imageio_ffmpeg", "video", "sgpo paths --record")

    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(path, frames, fps=fps, macro_block_size=8)
    return path


def path_summaries(results: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """path -> controller -> summary of a path study's ``results`` (what ``sgpo robustness --paths`` records)."""
    return {path: {label: entry["summary"] for label, entry in per_path.items()} for path, per_path in results.items()}


def totals_by_controller(summaries: dict[str, dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Per controller, over the paths of ``path_summaries``' form: path episodes completed, episodes, falls, and
    the paths it completed in every episode."""
    totals: dict[str, dict[str, int]] = {}
    for per_path in summaries.values():
        for label, s in per_path.items():
            total = totals.setdefault(label, {"completed": 0, "episodes": 0, "falls": 0, "every_episode": 0})
            total["completed"] += int(s["completed"])
            total["episodes"] += int(s["episodes"])
            total["falls"] += int(s["falls"])
            total["every_episode"] += int(s["completed"] == s["episodes"])
    return totals


def format_path_table(results: dict[str, Any]) -> str:
    header = (
        f"{'path':<13} {'controller':<13} {'xtrack mean':>11} {'xtrack max':>10} {'progress %':>10} {'heading':>8} "
        f"{'falls':>5} {'jitter':>8} {'>5Hz':>6}"
    )
    lines = [
        f"{results['env']}: {results['episodes']} episodes per path and controller (seeds "
        f"{results['seeds'][0]}..{results['seeds'][1]})",
        header,
    ]
    for path_name, per_controller in results["results"].items():
        for label, entry in per_controller.items():
            s = entry["summary"]
            lines.append(
                f"{path_name:<13} {label:<13} {s['cross_track_mean']['mean']:>11.3f} {s['cross_track_max']['mean']:>10.3f} "
                f"{s['progress_pct']['mean']:>10.1f} {s['heading_error_mean']['mean']:>8.3f} {s['falls']:>5d} "
                f"{s['jitter']['mean']:>8.4f} "
                f"{s['power_above_5hz']['mean']:>6.3f}"
            )
    return "\n".join(lines)


def format_path_markdown(results: dict[str, Any]) -> str:
    """Markdown tables of a path study: per path and controller (means over episodes), then per controller over
    all paths (episodes completed, paths completed in every episode, falls, cross-track mean over paths)."""
    lines = [
        f"{results['env']}, {results['episodes']} episodes per path and controller (env seeds "
        f"{results['seeds'][0]}..{results['seeds'][1]}), mean over episodes:",
        "",
        "| path | controller | progress (%) | completed | cross-track mean (m) | falls | jitter | action variance | "
        "variance > 5 Hz | power > 5 Hz |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    totals: dict[str, dict[str, Any]] = {}
    for path_name, per_controller in results["results"].items():
        for row, (label, entry) in enumerate(per_controller.items()):
            s = entry["summary"]
            lines.append(
                f"| {path_name if row == 0 else ''} | {label} | {s['progress_pct']['mean']:.1f} | "
                f"{s['completed']}/{s['episodes']} | {s['cross_track_mean']['mean']:.3f} | {s['falls']} | "
                f"{s['jitter']['mean']:.2f} | {s['action_variance']['mean']:.3f} | {s['variance_above_5hz']['mean']:.3f} | "
                f"{s['power_above_5hz']['mean']:.3f} |"
            )
            total = totals.setdefault(label, {"completed": 0, "episodes": 0, "all": 0, "falls": 0, "cross_track": []})
            total["completed"] += s["completed"]
            total["episodes"] += s["episodes"]
            total["all"] += int(s["completed"] == s["episodes"])
            total["falls"] += s["falls"]
            total["cross_track"].append(s["cross_track_mean"]["mean"])
    paths = len(results["results"])
    lines += [
        "",
        "| controller | episodes completed | paths completed in every episode | falls | cross-track mean over paths (m) |",
        "|---|---|---|---|---|",
    ]
    for label, total in totals.items():
        lines.append(
            f"| {label} | {total['completed']} of {total['episodes']} | {total['all']} of {paths} | {total['falls']} | "
            f"{float(np.mean(total['cross_track'])):.3f} |"
        )
    return "\n".join(lines) + "\n"


def write_path_results(results: dict[str, Any], folder: Path) -> list[Path]:
    """``path_following.json`` (with trajectories), ``.csv`` (summaries), ``.md`` (the tables) and ``.png`` (the
    figure); never overwriting."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    json_path = unique_path(folder / "path_following.json")
    json_path.write_text(json.dumps(results) + "\n")
    markdown_path = unique_path(json_path.with_suffix(".md"))
    markdown_path.write_text(format_path_markdown(results))
    csv_path = unique_path(json_path.with_suffix(".csv"))
    with csv_path.open("w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(
            [
                "path",
                "controller",
                "episodes",
                "completed",
                "falls",
                "repeatability_m",
                *[f"{m}_{k}" for m in METRICS for k in ("mean", "std")],
            ]
        )
        for path_name, per_controller in results["results"].items():
            for label, entry in per_controller.items():
                s = entry["summary"]
                figures = [s[m][k] for m in METRICS for k in ("mean", "std")]
                writer.writerow([path_name, label, s["episodes"], s["completed"], s["falls"], s["repeatability_m"], *figures])
    return [json_path, csv_path, markdown_path, plot_paths(results, unique_path(json_path.with_suffix(".png")))]


def plot_paths(results: dict[str, Any], path: Path) -> Path:
    """Rows = controllers, columns = paths: the reference in black, each episode's base trajectory in colour,
    markers every 2 s."""
    matplotlib = require("matplotlib", "report", "the path-following figure")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path_names = list(results["results"])
    controllers = list(dict.fromkeys(label for per in results["results"].values() for label in per))
    figure, axes = plt.subplots(
        len(controllers), len(path_names), figsize=(3.2 * len(path_names), 3.2 * len(controllers)), squeeze=False
    )
    for column, path_name in enumerate(path_names):
        reference = np.array(results["paths"][path_name]["points"])
        for row, label in enumerate(controllers):
            axis = axes[row, column]
            axis.plot(reference[:, 0], reference[:, 1], color="black", linewidth=1.5)
            entry = results["results"][path_name].get(label)
            for episode in entry["episodes"] if entry else []:
                trajectory = np.array(episode["trajectory"])
                every = max(round(MARKER_EVERY_S / episode["trajectory_dt_s"]), 1)
                line = axis.plot(trajectory[:, 0], trajectory[:, 1], linewidth=1.0, alpha=0.8)[0]
                axis.plot(trajectory[::every, 0], trajectory[::every, 1], "o", markersize=2.5, color=line.get_color())
                if episode["fell"]:
                    axis.plot(trajectory[-1, 0], trajectory[-1, 1], "x", color="red", markersize=7)
            if entry:
                s = entry["summary"]
                figures = f"xtrack {s['cross_track_mean']['mean']:.2f} m, {s['progress_pct']['mean']:.0f}%, falls {s['falls']}"
                axis.set_title(f"{path_name}\n{figures}", fontsize=8)
            if column == 0:  # one row per controller, named once at its left (long run names overlapped in titles)
                axis.set_ylabel(label, fontsize=9)
            axis.set_aspect("equal", adjustable="datalim")
            axis.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=80)
    plt.close(figure)
    return path
