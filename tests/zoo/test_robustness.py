"""`sgpo robustness`: the trials every controller meets, what they measure, and the inputs it refuses."""

import json

import gymnasium as gym
import numpy as np
import pytest

import sgpo_envs  # noqa: F401  (registers the tasks)
from sgpo_envs.tasks.default_pose import DefaultPosePolicy
from sgpo_sb3.cli import main
from sgpo_sb3.zoo.robustness import RECOVERY_S, disturbed_robot, make_task, push_trial, robustness, write_robustness

H1_V0, H1_V1 = "sgpo_envs/Velocity-Flat-H1-v0", "sgpo_envs/Velocity-Flat-H1-v1"


@pytest.fixture(scope="module")
def stand():
    """H1's default-pose feedback: a controller that stands (and so cannot track a walking command)."""
    policy = DefaultPosePolicy(gym.make(H1_V0).unwrapped)
    return lambda obs: policy.predict(obs)[0]


def test_the_noise_free_task_is_measured_on_its_disturbed_robot_and_the_disturbed_one_on_its_own():
    assert disturbed_robot(H1_V0) == disturbed_robot(H1_V1) == "H1-disturbed"
    assert disturbed_robot("sgpo_envs/Velocity-Flat-G1-Legs-v1") == "G1-legs-isaac-lab-disturbed"
    with pytest.raises(ValueError, match="no disturbed version"):
        disturbed_robot("sgpo_envs/Velocity-Flat-Spot-v0")


def test_the_task_takes_only_the_disturbances_asked_for():
    quiet = make_task(H1_V0).unwrapped
    assert quiet.events == {} and quiet.observation_noise == []
    heavy = make_task(H1_V0, friction=0.2, payload_kg=5.0).unwrapped
    plain = gym.make(H1_V0).unwrapped
    assert heavy.model.body_mass[heavy.base_id] == pytest.approx(plain.model.body_mass[plain.base_id] + 5.0)
    assert heavy.model.geom_friction[heavy.model.geom("left_foot2").id, 0] == pytest.approx(0.2)
    noisy = make_task(H1_V0, noise_scale=2.0).unwrapped
    assert noisy.noise_scale == 2.0 and noisy.observation_noise


def test_a_push_trial_pushes_once_at_its_seeded_time_and_judges_the_recovery(stand):
    env = make_task(H1_V0)
    first = push_trial(stand, env, 1.0, 0.0, seed=11)
    again = push_trial(stand, env, 1.0, 0.0, seed=11)
    assert first == again and 2.0 <= first["push_at_s"] <= 4.0
    # standing still under a 0.5 m/s command is a tracking failure, fallen or not
    assert not first["success"] and (first["fell"] or first["speed_error"] > 0.3)
    assert (first["speed_error"] is None) == (first["fell"] or first["fell_before_push"])


def test_every_controller_meets_the_same_trials(stand, tmp_path):
    policy = DefaultPosePolicy(gym.make(H1_V0).unwrapped)
    twin = lambda obs: policy.predict(obs)[0]  # noqa: E731
    results = robustness(
        {"stand": stand, "twin": twin}, H1_V0, seed=5, episodes=1, magnitudes=(0.5,), directions=2, noise_scales=(0.0,),
        frictions=(1.0,), payloads=(0.0,),
    )  # fmt: skip
    a, b = results["controllers"]["stand"], results["controllers"]["twin"]
    assert a == b and len(a["push"]["trials"]) == 2 and a["push"]["success_rate"]["0.5"] in (0.0, 0.5, 1.0)
    assert a["push"]["recovery_s"] == RECOVERY_S and [row["scale"] for row in a["noise"]] == [0.0]
    written = write_robustness(results, tmp_path)
    assert [p.name for p in written] == ["robustness.json", "robustness.csv", "push_recovery.png"]
    assert json.loads(written[0].read_text())["robot"] == "H1-disturbed"
    assert written[2].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = write_robustness(results, tmp_path)  # never overwritten
    assert again[0].name == "robustness_2.json" and written[0].is_file()


@pytest.mark.parametrize(
    "flags, named",
    [
        (["--pushes", "nan"], "--pushes"),
        (["--pushes", "-1"], "--pushes"),
        (["--pushes", "0"], "--pushes"),
        (["--pushes", "9"], "--pushes"),
        (["--noise-scales", "-0.5"], "--noise-scales"),
        (["--noise-scales", "inf"], "--noise-scales"),
        (["--frictions", "0"], "--frictions"),
        (["--payloads", "1000"], "--payloads"),
    ],
)
def test_bad_values_are_rc_2_errors_before_anything_is_written(tmp_path, capsys, flags, named):
    run = tmp_path / "no-run-needed"
    command = ["robustness", "--env", H1_V0, "--run", str(run), "-o", str(tmp_path / "out"), *flags]
    assert main(command) == 2
    err = capsys.readouterr().err
    assert err.startswith("sgpo robustness: error:") and named in err and not (tmp_path / "out").exists()


def test_tasks_without_the_velocity_protocol_and_runs_of_another_env_are_refused(tmp_path, capsys):
    assert main(["robustness", "--env", "Pendulum-v1", "--run", str(tmp_path), "-o", str(tmp_path / "o")]) == 2
    assert "not a velocity task" in capsys.readouterr().err
    shipped = "pretrained/ppo/sgpo_envs-Velocity-Flat-H1-v0_2"
    g1 = "sgpo_envs/Velocity-Flat-G1-Legs-v1"
    assert main(["robustness", "--env", g1, "--run", shipped, "-o", str(tmp_path / "o")]) == 2
    assert "another env" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_directions_and_trials_are_bounded(capsys):
    for flags in (["--directions", "0"], ["--trials", "101"]):
        with pytest.raises(SystemExit) as error:
            main(["robustness", "--env", H1_V0, "--run", "x", *flags])
        assert error.value.code == 2
    assert "must be in" in capsys.readouterr().err


def test_the_noise_scale_multiplies_the_training_ranges():
    env = make_task(H1_V0, noise_scale=4.0).unwrapped
    env.reset(seed=0)
    where = env.observation_slices["joint_vel"]
    draws = np.concatenate([env._get_obs()[where] - env._get_obs()[where] for _ in range(100)])
    assert np.abs(draws).max() <= 2 * 4.0 * 1.5 + 1e-4 and np.abs(draws).max() > 1.5  # beyond the unscaled range
