"""The shared path planner on an ideal kinematic base, and the reference paths' validation."""

import json

import gymnasium as gym
import numpy as np
import pytest

import sgpo_envs  # noqa: F401
from sgpo_envs.planning import PathPlanner, ReferencePath, follow_with_unicycle, load_path_file, reference_paths

TASKS = ["sgpo_envs/Velocity-Flat-H1-v0", "sgpo_envs/Velocity-Flat-G1-v0"]  # v_y = 0 (H1) and v_y in +/-0.5 (G1)


@pytest.mark.parametrize("env_id", TASKS)
@pytest.mark.parametrize("name", sorted(reference_paths()))
def test_planner_drives_a_unicycle_along_every_path(env_id, name):
    env = gym.make(env_id).unwrapped
    path = reference_paths()[name]
    trajectory, commands, planner = follow_with_unicycle(path, env.command_low, env.command_high, dt=env.dt)
    errors = np.array([path.project(pose[:2])[1] for pose in trajectory])
    assert planner.done and len(trajectory) * env.dt < path.time_limit_s  # completed within the time limit
    assert errors.max() < 0.05  # cross-track error under 5 cm all along
    assert np.all(commands >= env.command_low) and np.all(commands <= env.command_high)
    env.close()


def test_projection_follows_a_self_crossing_path_forward():
    eight = reference_paths()["figure-eight"]
    crossing = eight.point_at(eight.length / 2)  # the lemniscate crosses itself here
    s_late, distance, _ = eight.project(crossing, eight.length / 2 - 0.2, eight.length / 2 + 0.3)
    assert distance < 1e-6 and abs(s_late - eight.length / 2) < 0.05


@pytest.mark.parametrize(
    "points, message",
    [
        ([[0.0, 0.0]], "points must be 2 to"),
        ([[0.0, 0.0], [1.0, float("nan")]], "NaN"),
        ([[1.0, 1.0], [1.0, 1.0]], "coincide"),
        ([1, 2, 3], "points must be 2 to"),
    ],
)
def test_bad_paths_are_refused(points, message, tmp_path):
    with pytest.raises(ValueError, match=message):
        ReferencePath("bad", np.array(points, dtype=float), 10.0)
    file = tmp_path / "path.json"
    file.write_text(json.dumps({"name": "bad", "points": points, "time_limit_s": 10.0}).replace("NaN", "NaN"))
    with pytest.raises(ValueError, match=message):
        load_path_file(file)


def test_path_files_round_trip_and_bad_files_name_themselves(tmp_path):
    square = reference_paths()["square"]
    file = tmp_path / "square.json"
    file.write_text(json.dumps(square.to_json()))
    loaded = load_path_file(file)
    np.testing.assert_array_equal(loaded.points, square.points)
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"broken\.json"):
        load_path_file(tmp_path / "broken.json")
    (tmp_path / "keys.json").write_text(json.dumps({"points": [[0, 0], [1, 0]]}))
    with pytest.raises(ValueError, match="time_limit_s"):
        load_path_file(tmp_path / "keys.json")


def test_planner_refuses_a_task_that_cannot_turn():
    with pytest.raises(ValueError, match="yaw rate"):
        PathPlanner(reference_paths()["square"], np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))


@pytest.mark.parametrize("pose", [((np.nan, 0.0), 0.0), ((0.0, 0.0), np.inf), ((0.0,), 0.0)])
def test_planner_refuses_a_non_finite_pose(pose):
    planner = PathPlanner(reference_paths()["square"], np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="finite"):
        planner.update(np.array(pose[0]), pose[1])


@pytest.mark.parametrize(
    "params, message",
    [
        ({"lookahead": 0.0}, "lookahead must be positive"),
        ({"speed": np.nan}, "finite"),
        ({"turn_rate": -1.0}, "turn_rate"),
        ({"lateral_gain": "1"}, "finite number"),
        ({"approach_speed": 0.6}, "approach_speed .* must not exceed speed"),
    ],
)
def test_planner_parameters_are_checked(params, message):
    from sgpo_envs.planning import PlannerParams

    with pytest.raises(ValueError, match=message):
        PlannerParams(**params)


def test_with_a_turn_speed_the_planner_turns_while_walking():
    from sgpo_envs.planning import PlannerParams

    low, high = np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 1.0])
    planner = PathPlanner(reference_paths()["square"], low, high, PlannerParams(turn_speed=0.3))
    command = planner.update(np.array([0.0, 0.0]), yaw=np.pi / 2)  # facing away from the first leg: it turns first
    assert command[0] == pytest.approx(0.3) and abs(command[2]) == pytest.approx(0.8)
    in_place = PathPlanner(reference_paths()["square"], low, high).update(np.array([0.0, 0.0]), yaw=np.pi / 2)
    assert in_place[0] == 0.0 and abs(in_place[2]) == pytest.approx(0.8)


def follow_with_a_sluggish_base(path, params, yaw_rate_gain=0.6, lag_s=0.3, dt=0.02, deadband=0.0):
    """A base that turns at ``yaw_rate_gain`` of the commanded yaw rate, follows each command with a first-order lag
    and stands still under forward commands below ``deadband`` (m/s), as legged controllers do: whether the planner
    completes the path with it."""
    low, high = np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 1.0])  # H1's ranges
    planner = PathPlanner(path, low, high, params)
    x = y = yaw = 0.0
    velocity = np.zeros(3)
    for _ in range(int(path.time_limit_s / dt)):
        command = planner.update(np.array([x, y]), yaw)
        if planner.done:
            return True
        if abs(command[0]) < deadband:
            command = np.array([0.0, command[1], command[2]])
        velocity += (command - velocity) * dt / lag_s
        x, y = x + velocity[0] * np.cos(yaw) * dt, y + velocity[0] * np.sin(yaw) * dt
        yaw += yaw_rate_gain * velocity[2] * dt
    return False


@pytest.mark.parametrize("turn_speed", [0.0, 0.3])
@pytest.mark.parametrize("name", sorted(reference_paths()))
def test_a_base_that_misses_a_corner_goes_on_instead_of_circling_it(name, turn_speed):
    from sgpo_envs.planning import PlannerParams

    # turning while walking, such a base passes a few centimetres beside each sharp corner; the planner used to hold
    # its look-ahead there until the base came within 3 cm, and the base circled the corner until the time ran out
    assert follow_with_a_sluggish_base(reference_paths()[name], PlannerParams(turn_speed=turn_speed))


@pytest.mark.parametrize("turn_speed", [0.0, 0.3])
@pytest.mark.parametrize("name", ["triangle", "square", "zigzag"])
def test_a_base_that_stands_under_small_commands_still_reaches_each_corner(name, turn_speed):
    from sgpo_envs.planning import PlannerParams

    # slowing towards a corner without a floor, the commands fell below such a base's deadband a few centimetres
    # short of the corner, where it stood until the time ran out
    path = reference_paths()[name]
    base = dict(yaw_rate_gain=1.0, lag_s=0.1, deadband=0.1)
    assert follow_with_a_sluggish_base(path, PlannerParams(turn_speed=turn_speed), **base)
    assert not follow_with_a_sluggish_base(path, PlannerParams(turn_speed=turn_speed, approach_speed=0.0), **base)
