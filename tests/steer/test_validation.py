"""Stage 2 that checks itself: the validation table, the winner in the bundle, and the command's plain sentence."""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

from sgpo_envs import LatentSteerVecEnv
from sgpo_sb3 import LatentWarmStart, SteerGenPO
from sgpo_sb3.cli import main
from sgpo_sb3.steer.validation import (
    VALIDATION_SEED,
    SteerValidation,
    ValidationEntry,
    rollout_episodes,
    select,
    validation_table,
    verdict_line,
)


def entry(steps: int, rule: str, value: float) -> ValidationEntry:
    return ValidationEntry(steps, rule, value, (value,))


def test_the_best_candidate_wins_and_the_zero_latent_wins_a_tie():
    assert select([entry(0, "zero", 1.0), entry(10, "steer", 3.0), entry(20, "steer", 2.0)]).steps == 10
    assert select([entry(20, "steer", 1.0), entry(0, "zero", 1.0)]).rule == "zero"
    with pytest.raises(ValueError, match="no validation entries"):
        select([])


def test_the_table_says_plainly_when_steering_did_not_beat_the_zero_latent():
    lost = validation_table([entry(0, "zero", 5.0), entry(10, "steer", 4.0)], episodes=1, seed=VALIDATION_SEED)
    assert lost["selected"] == {"steps": 0, "rule": "zero", "mean_return": 5.0} and not lost["steering_helped"]
    assert "did NOT beat the zero latent" in verdict_line(lost) and "zero latent (the frozen base)" in verdict_line(lost)
    won = validation_table([entry(0, "zero", 5.0), entry(10, "steer", 7.5)], episodes=1, seed=VALIDATION_SEED)
    assert won["steering_helped"] and "by +2.50 return" in verdict_line(won) and "at 10 steps" in verdict_line(won)


@pytest.fixture(scope="module")
def steer_run(tmp_path_factory):
    """A tiny GenPO base on Pendulum and a validated stage 2 on it, both through the sgpo command."""
    logs = tmp_path_factory.mktemp("validation") / "logs"
    flags = ["-f", str(logs), "--seed", "0", "--no-progress", "--eval-freq", "-1", "--num-threads", "1"]
    assert main(["train", "--algo", "genpo", "--env", "Pendulum-v1", "-n", "2048", *flags]) == 0
    base = logs / "genpo" / "Pendulum-v1_1"
    steer = ["steer", "--env", "Pendulum-v1", "--base", str(base), "-n", "4096", "--save-freq", "2048", *flags]
    assert main([*steer, "--validation-episodes", "2"]) == 0
    return logs, base, logs / "steergenpo" / "Pendulum-v1_1"


def test_sgpo_steer_validates_step_zero_and_every_checkpoint_and_bundles_the_winner(steer_run):
    _, _, run = steer_run
    table = json.loads((run / "validation.json").read_text())
    assert [(e["steps"], e["rule"]) for e in table["entries"]] == [(0, "zero"), (2048, "steer"), (4096, "steer")]
    assert table["episodes"] == 2 and table["seeds"] == [VALIDATION_SEED, VALIDATION_SEED + 1]
    assert table["zero_latent_return"] == table["entries"][0]["mean_return"]
    best = max(table["entries"], key=lambda e: e["mean_return"])
    assert table["selected"]["steps"] == best["steps"] and table["steering_helped"] == (best["rule"] == "steer")
    bundle = SteerGenPO.load(run / "steergenpo.zip", device="cpu")
    assert bundle.latent_rule == table["selected"]["rule"]
    # the bundle, evaluated on the validation start states, scores what the table says it scored
    env = gym.make("Pendulum-v1")
    returns, _ = rollout_episodes(lambda obs: bundle.predict(obs, deterministic=True)[0], env, 2, VALIDATION_SEED)
    assert np.mean(returns) == pytest.approx(table["selected"]["mean_return"], abs=1e-6)


def test_sgpo_eval_of_a_validated_run_evaluates_the_deployed_bundle(steer_run, capsys):
    _, _, run = steer_run
    table = json.loads((run / "validation.json").read_text())
    flags = ["--episodes", "2", "--seed", str(VALIDATION_SEED)]
    assert main(["eval", "--env", "Pendulum-v1", "--run", str(run), *flags]) == 0
    out = capsys.readouterr().out
    assert "deployed" in out and "the deployed controller (steergenpo.zip)" in out
    written = sorted(run.glob("latent_rules*.json"))[-1]
    assert json.loads(written.read_text())["deployed"]["mean"] == pytest.approx(table["selected"]["mean_return"], abs=1e-6)


def test_a_second_validation_of_the_same_run_reuses_its_table(steer_run, capsys):
    logs, base, run = steer_run
    before = (run / "validation.json").read_text()
    steer = ["steer", "--env", "Pendulum-v1", "--base", str(base), "-f", str(logs), "--resume", str(run)]
    assert main([*steer, "--validation-episodes", "2"]) == 0
    assert "nothing to resume" in capsys.readouterr().out and (run / "validation.json").read_text() == before


def test_the_paper_s_recipe_bundles_the_last_model_steered(steer_run, tmp_path):
    _, base, _ = steer_run
    flags = ["-f", str(tmp_path), "--seed", "1", "--no-progress", "--eval-freq", "-1", "--num-threads", "1"]
    assert main(["steer", "--env", "Pendulum-v1", "--base", str(base), "-n", "2048", "--last-checkpoint", *flags]) == 0
    run = tmp_path / "steergenpo" / "Pendulum-v1_1"
    assert not (run / "validation.json").exists() and SteerGenPO.load(run / "steergenpo.zip").latent_rule == "steer"


def test_validation_and_eval_run_on_the_task_as_the_steer_run_trained_on_it(steer_run, tmp_path):
    _, base, _ = steer_run
    flags = ["-f", str(tmp_path), "--seed", "2", "--no-progress", "--eval-freq", "-1", "--num-threads", "1"]
    steer = ["steer", "--env", "Pendulum-v1", "--base", str(base), "-n", "2048", "--env-kwargs", "g:4.0", *flags]
    assert main([*steer, "--validation-episodes", "2"]) == 0
    run = tmp_path / "steergenpo" / "Pendulum-v1_1"
    table = json.loads((run / "validation.json").read_text())
    assert table["protocol"]["env_kwargs"] == {"g": 4.0}
    bundle = SteerGenPO.load(run / "steergenpo.zip", device="cpu")
    env = gym.make("Pendulum-v1", g=4.0)
    returns, _ = rollout_episodes(lambda obs: bundle.predict(obs, deterministic=True)[0], env, 2, VALIDATION_SEED)
    assert np.mean(returns) == pytest.approx(table["selected"]["mean_return"], abs=1e-6)
    evaluate = ["eval", "--env", "Pendulum-v1", "--run", str(run), "--episodes", "2", "--seed", str(VALIDATION_SEED)]
    assert main([*evaluate, "--trust-pickles"]) == 0  # the base lies in the fixture's own log folder
    evaluated = json.loads((run / "latent_rules.json").read_text())  # sgpo eval: on the same task
    assert evaluated["deployed"]["mean"] == pytest.approx(table["selected"]["mean_return"], abs=1e-6)


def test_validation_runs_under_the_env_wrapper_the_steer_run_trained_with(steer_run, tmp_path):
    _, base, _ = steer_run
    flags = ["-f", str(tmp_path), "--seed", "3", "--no-progress", "--eval-freq", "-1", "--num-threads", "1"]
    clip = "env_wrapper:[{'gymnasium.wrappers.ClipReward': {'min_reward': -1.0, 'max_reward': 0.0}}]"
    steer = ["steer", "--env", "Pendulum-v1", "--base", str(base), "-n", "2048", "-params", clip, *flags]
    assert main([*steer, "--validation-episodes", "2"]) == 0
    run = tmp_path / "steergenpo" / "Pendulum-v1_1"
    table = json.loads((run / "validation.json").read_text())
    assert table["protocol"]["env_wrapper"] == [{"gymnasium.wrappers.ClipReward": {"min_reward": -1.0, "max_reward": 0.0}}]
    bundle = SteerGenPO.load(run / "steergenpo.zip", device="cpu")
    env = gym.wrappers.ClipReward(gym.make("Pendulum-v1"), -1.0, 0.0)
    returns, _ = rollout_episodes(lambda obs: bundle.predict(obs, deterministic=True)[0], env, 2, VALIDATION_SEED)
    assert np.mean(returns) == pytest.approx(table["selected"]["mean_return"], abs=1e-6) and np.mean(returns) >= -200.0
    evaluate = ["eval", "--env", "Pendulum-v1", "--run", str(run), "--episodes", "2", "--seed", str(VALIDATION_SEED)]
    assert main([*evaluate, "--trust-pickles"]) == 0
    evaluated = json.loads((run / "latent_rules.json").read_text())  # sgpo eval: under the same wrapper
    assert evaluated["deployed"]["mean"] == pytest.approx(table["selected"]["mean_return"], abs=1e-6)


def test_a_recorded_env_wrapper_is_checked_before_it_is_imported(steer_run, tmp_path):
    from sgpo_sb3.zoo.runs import recorded_env_wrapper

    _, _, run = steer_run
    assert recorded_env_wrapper(run) is None
    config = tmp_path / "run" / "Pendulum-v1" / "config.yml"
    config.parent.mkdir(parents=True)
    config.write_text(  # as rl-zoo3 writes it
        "!!python/object/apply:collections.OrderedDict\n"
        "- - - env_wrapper\n    - - pydoc.pipepager:\n          cmd: touch PWNED\n"
    )
    with pytest.raises(ValueError, match=r"pydoc\.pipepager"):
        recorded_env_wrapper(tmp_path / "run")
    assert not (tmp_path / "PWNED").exists()


@pytest.mark.parametrize("episodes", ["0", "1001", "many"])
def test_bad_validation_episodes_are_refused_before_anything_is_written(steer_run, tmp_path, capsys, episodes):
    _, base, _ = steer_run
    command = ["steer", "--env", "Pendulum-v1", "--base", str(base), "-f", str(tmp_path / "logs")]
    with pytest.raises(SystemExit) as error:
        main([*command, "--validation-episodes", episodes])
    assert error.value.code == 2 and "--validation-episodes" in capsys.readouterr().err
    assert not (tmp_path / "logs").exists()


def test_the_callback_validates_live_and_keeps_the_winner(steer_run):
    _, base, _ = steer_run
    env = LatentSteerVecEnv(make_vec_env("Pendulum-v1", n_envs=2, seed=0), str(base / "Pendulum-v1.zip"))
    validation = SteerValidation(lambda: gym.make("Pendulum-v1"), eval_freq=256, episodes=2)
    mish = dict(activation_fn=th.nn.Mish)  # the GenPO critic's, which the warm start copies
    latent = PPO("MlpPolicy", env, n_steps=256, batch_size=256, n_epochs=2, seed=0, policy_kwargs=mish)
    latent.learn(1024, callback=[LatentWarmStart(normalization=False), validation])
    table = validation.table
    assert table["entries"][0]["steps"] == 0 and table["entries"][0]["rule"] == "zero"
    assert [e["steps"] for e in table["entries"][1:]] == [512, 1024]
    controller = validation.controller()
    assert controller.latent_rule == table["selected"]["rule"]
    returns, _ = rollout_episodes(
        lambda obs: controller.predict(obs, deterministic=True)[0], gym.make("Pendulum-v1"), 2, VALIDATION_SEED
    )
    assert np.mean(returns) == pytest.approx(table["selected"]["mean_return"], abs=1e-6)
    assert latent.policy.training and latent.policy.log_std.requires_grad  # the live policy trains on after validating


def test_stage_two_validated_on_the_paths_deploys_the_candidate_that_completes_the_most(tmp_path, capsys):
    h1 = "sgpo_envs/Velocity-Flat-H1-v0"
    tiny = ["-params", "n_envs:1", "n_steps:64", "batch_size:64"]
    flags = ["-f", str(tmp_path), "--seed", "0", "--no-progress", "--eval-freq", "-1", "--num-threads", "1"]
    assert main(["train", "--algo", "genpo", "--env", h1, "-n", "64", *flags, *tiny]) == 0
    base = tmp_path / "genpo" / "sgpo_envs-Velocity-Flat-H1-v0_1"
    steer = ["steer", "--env", h1, "--base", str(base), "-n", "128", "--save-freq", "64", *flags, *tiny]
    assert main([*steer, "--validation-episodes", "1", "--validate-on", "paths", "--turn-speed", "0.3"]) == 0
    run = tmp_path / "steergenpo" / "sgpo_envs-Velocity-Flat-H1-v0_1"
    table = json.loads((run / "validation_paths.json").read_text())
    assert [(e["steps"], e["rule"]) for e in table["entries"]] == [(0, "zero"), (64, "steer"), (128, "steer")]
    assert all(e["episodes"] == 5 for e in table["entries"]) and table["protocol"]["planner"]["turn_speed"] == 0.3
    best = max(table["entries"], key=lambda e: (e["completed"], -e["falls"]))
    assert table["selected"] == best and "validated on the reference paths" in capsys.readouterr().out
    assert SteerGenPO.load(run / "steergenpo.zip", device="cpu").latent_rule == best["rule"]
    assert not (run / "validation.json").exists()  # ranked on the paths only


@pytest.mark.parametrize(
    "env_id, extra, message",
    [
        ("Pendulum-v1", [], "velocity"),
        ("sgpo_envs/Velocity-Flat-H1-v0", ["--last-checkpoint"], "--last-checkpoint"),
        ("sgpo_envs/Velocity-Flat-H1-v0", ["--turn-speed", "-1"], "turn_speed"),
    ],
)
def test_path_validation_is_refused_where_it_cannot_run_before_anything_is_written(
    steer_run, tmp_path, capsys, env_id, extra, message
):
    _, base, _ = steer_run
    command = ["steer", "--env", env_id, "--base", str(base), "-f", str(tmp_path / "logs"), "--validate-on", "paths", *extra]
    assert main(command) == 2
    assert message in capsys.readouterr().err and not (tmp_path / "logs").exists()


def test_planner_flags_without_path_validation_are_refused(steer_run, tmp_path, capsys):
    _, base, _ = steer_run
    command = ["steer", "--env", "Pendulum-v1", "--base", str(base), "-f", str(tmp_path / "logs"), "--turn-speed", "0.3"]
    assert main(command) == 2
    assert "--validate-on paths" in capsys.readouterr().err and not (tmp_path / "logs").exists()
