"""sgpo paths: a tiny model on a short path end to end, and its bad inputs."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sgpo_sb3.cli import main
from sgpo_sb3.zoo.path_following import HIGH_FREQUENCY_HZ, power_above, variance_above

H1 = "sgpo_envs/Velocity-Flat-H1-v0"


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("logs")
    flags = ["-n", "64", "-f", str(folder), "--no-progress", "--eval-freq", "-1", "-params", "n_envs:1", "n_steps:64"]
    flags.append("batch_size:64")
    assert main(["train", "--algo", "ppo", "--env", H1, *flags]) == 0
    return folder / "ppo" / "sgpo_envs-Velocity-Flat-H1-v0_1"


@pytest.fixture
def short_path(tmp_path) -> Path:
    file = tmp_path / "line.json"
    file.write_text(json.dumps({"name": "line", "points": [[0, 0], [0.3, 0], [0.3, 0.3]], "time_limit_s": 1.0}))
    return file


def paths_on_the_line(run: Path, path_file: Path) -> list[str]:
    """`sgpo paths` arguments: the tiny H1 run on the short line path."""
    return ["paths", "--env", H1, "--run", str(run), "--path-file", str(path_file)]


def test_paths_writes_metrics_and_figure_without_overwriting(tiny_run, short_path, tmp_path, capsys):
    command = [*paths_on_the_line(tiny_run, short_path), "--episodes", "2", "-o", str(tmp_path / "out")]
    assert main(command) == 0
    assert "line" in capsys.readouterr().out
    results = json.loads((tmp_path / "out" / "path_following.json").read_text())
    summary = results["results"]["line"]["ppo"]["summary"]
    assert summary["episodes"] == 2 and 0 <= summary["progress_pct"]["mean"] <= 100
    for metric in (
        "cross_track_mean",
        "cross_track_max",
        "heading_error_mean",
        "jitter",
        "action_variance",
        "variance_above_5hz",
        "power_above_5hz",
    ):
        assert summary[metric]["mean"] >= 0
    assert results["results"]["line"]["ppo"]["episodes"][0]["seed"] == 1000
    assert (tmp_path / "out" / "path_following.png").read_bytes()[:4] == b"\x89PNG"
    completed = summary["completed"]
    markdown = (tmp_path / "out" / "path_following.md").read_text()
    assert f"| line | ppo | {summary['progress_pct']['mean']:.1f} | {completed}/2 |" in markdown
    assert f"| ppo | {completed} of 2 | {int(completed == 2)} of 1 | {summary['falls']} |" in markdown
    assert main(command) == 0  # a second run writes beside the first
    assert {p.name for p in (tmp_path / "out").iterdir()} >= {
        "path_following.json",
        "path_following_2.json",
        "path_following_2.png",
        "path_following_2.md",
    }


def test_action_variance_splits_by_frequency_as_the_sines_say():
    """A 1 Hz sine of amplitude 1 on one joint and a 10 Hz one of amplitude 0.1 on another, 4 s at 50 Hz: variance
    0.5 + 0.005, of which 0.005 lies above 5 Hz, and that part's share of the power 0.005 / 0.505."""
    dt, t = 0.02, np.arange(200) * 0.02
    actions = np.stack([np.sin(2 * np.pi * t) + 3.0, 0.1 * np.sin(2 * np.pi * 10 * t)], axis=1)
    assert variance_above(actions, dt) == pytest.approx(0.505, rel=1e-9)
    assert variance_above(actions, dt, HIGH_FREQUENCY_HZ) == pytest.approx(0.005, rel=1e-9)
    assert power_above(actions, dt) == pytest.approx(0.005 / 0.505, rel=1e-9)
    assert variance_above(actions[:3], dt) == 0.0


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--paths", "circle"], "unknown path"),
        (["--env", "sgpo_envs/Velocity-Flat-G1-v0"], "another env"),
        (["--env", "Pendulum-v1"], "not a velocity task"),
    ],  # episode counts below 1: test_zoo.test_episode_counts_below_one_are_refused
)
def test_paths_bad_input_is_refused(tiny_run, tmp_path, capsys, extra, message):
    command = ["paths", "--env", H1, "--run", str(tiny_run), "-o", str(tmp_path / "out"), *extra]
    if "--env" in extra:  # the later --env wins
        command = ["paths", "--run", str(tiny_run), "-o", str(tmp_path / "out"), *extra]
    assert main(command) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.e2e
def test_paths_records_a_video_headless(tiny_run, short_path, tmp_path):
    """--record writes the first episode of each controller on each path as an mp4 (MUJOCO_GL=egl, no display)."""
    command = [sys.executable, "-m", "sgpo_sb3.cli", *paths_on_the_line(tiny_run, short_path)]
    command += ["--episodes", "1", "-o", str(tmp_path / "out"), "--record"]
    done = subprocess.run(
        command, env={**os.environ, "MUJOCO_GL": "egl", "DISPLAY": ""}, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-2000:]
    video = tmp_path / "out" / "line_ppo.mp4"
    assert video.read_bytes()[4:8] == b"ftyp" and video.stat().st_size > 1000
    results = json.loads((tmp_path / "out" / "path_following.json").read_text())
    assert results["results"]["line"]["ppo"]["video"] == str(video)


@pytest.mark.e2e
def test_frames_come_from_the_scene_s_tracking_camera_wherever_the_robot_walks():
    """Gymnasium's default off-screen camera is a free one that stays where the robot started: the velocity tasks render
    through their scene's tracking camera, so a recorded path keeps the robot in view after it has walked away."""
    script = """
import gymnasium as gym, numpy as np, sgpo_envs
env = gym.make("sgpo_envs/Velocity-Flat-H1-v0", render_mode="rgb_array", width=64, height=48)
env.reset(seed=0)
task = env.unwrapped
camera = task.model.camera(task.robot.tracking_camera).id
start_offset = task.data.cam_xpos[camera] - task._base_position
qpos = task.data.qpos.copy()
qpos[:2] += (4.0, -3.0)
task.set_state(qpos, task.data.qvel)
env.step(np.zeros(env.action_space.shape))
frame = env.render()
drift = np.abs(task.data.cam_xpos[camera] - task._base_position - start_offset).max()
print(task.mujoco_renderer.camera_id == camera, frame.shape == (48, 64, 3), drift, task._base_position[0])
"""
    done = subprocess.run(
        [sys.executable, "-c", script],
        env={**os.environ, "MUJOCO_GL": "egl", "DISPLAY": ""},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    through_camera, frame_shape, drift, base_x = done.stdout.split()[-4:]
    assert through_camera == frame_shape == "True"
    assert float(drift) < 0.01 and float(base_x) > 3.5


def test_the_planner_s_flags_reach_the_planner_and_its_record(tiny_run, short_path, tmp_path):
    command = [*paths_on_the_line(tiny_run, short_path), "--episodes", "1", "-o", str(tmp_path / "out")]
    assert main([*command, "--turn-speed", "0.3", "--reachable-turns"]) == 0
    planner = json.loads((tmp_path / "out" / "path_following.json").read_text())["planner"]
    assert planner["turn_speed"] == 0.3 and planner["reachable_turns"] is True
