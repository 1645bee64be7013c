"""Random paths, the path frame, and a velocity task whose commands come from the planner on them (PathCommands)."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from sgpo_envs import PathCommands
from sgpo_envs.planning import (
    CORNER_ANGLE,
    PathFrame,
    PathPlanner,
    PlannerParams,
    ReferencePath,
    follow_with_unicycle,
    random_path,
)

TASK = "sgpo_envs/Velocity-Flat-H1-v0"


@pytest.mark.parametrize("turn_speed", [0.0, 0.3])
def test_random_paths_start_at_the_origin_heading_x_within_their_bounds_and_can_be_followed(turn_speed):
    rng = np.random.default_rng(0)
    env = gym.make(TASK).unwrapped
    params = PlannerParams(turn_speed=turn_speed, reachable_turns=True)
    turns = []
    for _ in range(100):
        path = random_path(rng, legs=(2, 4), leg_length=(0.5, 2.0), max_turn=math.radians(150.0), time_limit_s=100.0)
        assert np.allclose(path.points[0], 0.0) and path.points[1, 1] == pytest.approx(0.0) and path.points[1, 0] > 0
        legs = np.diff(path.points, axis=0)
        headings = np.unwrap(np.arctan2(legs[:, 1], legs[:, 0]))
        vertex_turns = np.diff(headings)[np.abs(np.diff(headings)) > 1e-9]
        assert 1 <= len(vertex_turns) <= 3 and np.all(np.abs(vertex_turns) <= math.radians(150.0) + 1e-9)
        assert 1.0 - 1e-9 <= path.length <= 8.0 + 1e-9
        turns.extend(vertex_turns)
        _, _, planner = follow_with_unicycle(path, env.command_low, env.command_high, dt=env.dt, params=params)
        assert planner.done  # the planner completes every random path on an ideal base
    assert any(abs(t) > CORNER_ANGLE for t in turns) and any(abs(t) < CORNER_ANGLE for t in turns)  # corners and bends
    env.close()


def test_a_walking_turn_circles_a_goal_it_overshot_unless_turns_are_kept_reachable():
    env = gym.make(TASK).unwrapped
    # a sharp corner before a short last leg: the walking turn at the corner carries the base past the end point
    path = ReferencePath("hook", np.array([[0.0, 0.0], [1.5, 0.0], [1.5 + 0.5 * math.cos(2.0), 0.5 * math.sin(2.0)]]), 100.0)
    for reachable, done in ((False, False), (True, True)):
        params = PlannerParams(turn_speed=0.3, reachable_turns=reachable)
        trajectory, _, planner = follow_with_unicycle(path, env.command_low, env.command_high, dt=env.dt, params=params)
        assert planner.done == done
        if not done:  # it circles within a turn's diameter of the goal, never within the tolerance
            distances = np.linalg.norm(trajectory[-500:, :2] - path.points[-1], axis=1)
            assert distances.min() > params.goal_tolerance and distances.max() < 4 * 0.3 / params.turn_rate
    with pytest.raises(ValueError, match="reachable_turns must be True or False"):
        PlannerParams(reachable_turns=1)  # type: ignore[arg-type]
    env.close()


@pytest.mark.parametrize(
    "kwargs",
    [dict(legs=(0, 2)), dict(legs=(3, 2)), dict(leg_length=(0.0, 1.0)), dict(leg_length=(2.0, 1.0)), dict(max_turn=4.0)],
)
def test_random_path_bounds_are_checked(kwargs):
    with pytest.raises(ValueError, match="random paths need"):
        random_path(np.random.default_rng(0), **kwargs)


def test_the_path_frame_puts_the_start_at_the_origin_heading_x():
    frame = PathFrame.at_start({"base_position": np.array([1.0, 2.0, 0.9]), "base_yaw": math.pi / 2})
    xy, yaw = frame.pose({"base_position": np.array([1.0, 2.0, 0.9]), "base_yaw": math.pi / 2})
    assert np.allclose(xy, 0.0) and yaw == pytest.approx(0.0)
    xy, yaw = frame.pose({"base_position": np.array([1.0, 3.0, 0.9]), "base_yaw": math.pi})  # 1 m along the start heading
    assert np.allclose(xy, [1.0, 0.0]) and yaw == pytest.approx(math.pi / 2)


def test_every_command_is_the_planner_s_for_the_pose_the_task_reports():
    env = PathCommands(gym.make(TASK), share=1.0, turn_speed=0.3)
    task = env.unwrapped
    command_slice = task.observation_slices["velocity_command"]
    obs, info = env.reset(seed=3)
    assert info["path_commands"] and env.planner is not None
    planner = PathPlanner(env.planner.path, task.command_low, task.command_high, PlannerParams(turn_speed=0.3))
    frame = PathFrame.at_start(info)
    for _ in range(150):
        expected = planner.update(*frame.pose(info))
        assert np.allclose(task.command, expected) and np.allclose(obs[command_slice], expected, atol=1e-6)
        obs, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        if terminated or truncated:
            break
    env.close()


def test_with_no_share_the_wrapper_changes_nothing_and_seeded_episodes_repeat():
    actions = np.random.default_rng(1).uniform(-0.3, 0.3, size=(40, gym.make(TASK).action_space.shape[0]))

    def rollout(env: gym.Env, seed: int) -> tuple[np.ndarray, list[bool]]:
        observations, flags = [], []
        for episode in range(3):
            obs, info = env.reset(seed=seed if episode == 0 else None)
            observations.append(obs)
            flags.append(info.get("path_commands", False))
            for action in actions:
                obs, _, terminated, truncated, _ = env.step(action)
                observations.append(obs)
                if terminated or truncated:
                    break
        return np.array(observations), flags

    plain, _ = rollout(gym.make(TASK), 5)
    none, flags = rollout(PathCommands(gym.make(TASK), share=0.0), 5)
    assert np.array_equal(plain, none) and not any(flags)
    first, flags_a = rollout(PathCommands(gym.make(TASK), share=0.5), 7)
    second, flags_b = rollout(PathCommands(gym.make(TASK), share=0.5), 7)
    assert np.array_equal(first, second) and flags_a == flags_b


def test_both_env_checkers_pass_on_a_task_with_path_commands():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check_env(PathCommands(gym.make(TASK), share=1.0), skip_render_check=True)
        sb3_check_env(PathCommands(gym.make(TASK), share=1.0))


@pytest.mark.parametrize(
    "env_id, kwargs, message",
    [
        ("Pendulum-v1", {}, "needs a velocity task"),
        (TASK, {"share": 1.5}, "share must be in"),
        (TASK, {"share": float("nan")}, "share must be in"),
        (TASK, {"legs": (0, 1)}, "random paths need"),
        (TASK, {"turn_speed": -1.0}, "turn_speed"),
        (TASK, {"legs": 5}, "pairs"),
        (TASK, {"leg_length": (1.0,)}, "pairs"),
        (TASK, {"bogus": 1}, "not planner parameters"),
    ],
)
def test_bad_path_commands_are_refused(env_id, kwargs, message):
    with pytest.raises(ValueError, match=message):
        PathCommands(gym.make(env_id), **kwargs)
