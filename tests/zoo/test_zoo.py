"""rl-zoo3 configs and the sgpo command (tiny budgets)."""

import inspect
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from conftest import payload
from rl_zoo3.exp_manager import ExperimentManager  # noqa: F401  (rl_zoo3 imports nn for policy_kwargs)
from torch import nn  # noqa: F401  (policy_kwargs strings are evaluated with nn in scope)

import sgpo_envs  # noqa: F401
from sgpo_sb3 import GenPO, SteerGenPO
from sgpo_sb3.cli import main
from sgpo_sb3.zoo.configs import ALGORITHMS, config_path, load_config
from sgpo_sb3.zoo.experiment import check_hyperparameter_keys
from sgpo_sb3.zoo.runs import checkpoint_wall_s, checkpoints, latest_complete_checkpoint

PAPER_ENVS = {"Ant-v5", "Humanoid-v5", "HalfCheetah-v5", "Hopper-v5", "Pendulum-v1"}
SGPO = [sys.executable, "-m", "sgpo_sb3.cli"]
ONE_SMALL_ROLLOUT = ["-params", "n_envs:1", "n_steps:256", "batch_size:64"]


def monitor_rows(path: Path) -> list[str]:
    """Data rows of a Monitor CSV (after its JSON header and column line)."""
    return path.read_text().splitlines()[2:]


def registered_task_ids() -> set[str]:
    return {env_id for env_id in gym.registry if env_id.startswith("sgpo_envs/")}


@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_configs_parse_and_cover_every_env(algo):
    configs = load_config(algo)
    assert PAPER_ENVS | registered_task_ids() <= set(configs)
    algorithm = ALGORITHMS[algo][0]
    for env_id, hyperparams in configs.items():
        check_hyperparameter_keys(algorithm, hyperparams, f"{algo}:{env_id}")
        assert isinstance(eval(hyperparams["policy_kwargs"]), dict)
        assert hyperparams["batch_size"] <= hyperparams["n_steps"] * hyperparams["n_envs"]


def test_every_stage_two_actor_has_its_frozen_genpo_s_activation():
    from sgpo_sb3.common.flow.policies import GenPOPolicy
    from sgpo_sb3.zoo.literals import parse_literal

    default = inspect.signature(GenPOPolicy.__init__).parameters["activation_fn"].default
    genpo = load_config("genpo")
    for env_id, hyperparams in load_config("steergenpo").items():
        base = parse_literal(genpo[env_id].get("policy_kwargs") or "dict()").get("activation_fn", default)
        assert parse_literal(hyperparams["policy_kwargs"])["activation_fn"] is base, env_id


def test_ppo_baseline_matches_genpo_budget_and_sizes():
    ppo, genpo = load_config("ppo"), load_config("genpo")
    for env_id, config in genpo.items():
        for key in ("n_timesteps", "n_envs", "n_steps", "batch_size", "n_epochs", "learning_rate", "gamma"):
            assert ppo[env_id][key] == config[key], (env_id, key)
        assert eval(ppo[env_id]["policy_kwargs"])["net_arch"] == eval(config["policy_kwargs"])["net_arch"]


def test_config_policy_kwargs_build_models():
    config = load_config("genpo")["Ant-v5"]
    kwargs = eval(config["policy_kwargs"])
    model = GenPO("MlpPolicy", "Ant-v5", policy_kwargs=kwargs, n_steps=8, batch_size=8)
    assert model.policy.flow.mixing == kwargs["mixing"] and model.policy.flow.flow_steps == kwargs["flow_steps"]
    h1 = load_config("genpo")["sgpo_envs/Velocity-Flat-H1-v0"]
    policy_kwargs = eval(h1["policy_kwargs"])
    model = GenPO(
        "MlpPolicy",
        "sgpo_envs/Velocity-Flat-H1-v0",
        policy_kwargs=policy_kwargs,
        compress_batch_size=h1["compress_batch_size"],
        n_steps=8,
        batch_size=8,
    )
    assert (
        model.policy.flow.latent_std == policy_kwargs["latent_std"] and model.compress_batch_size == h1["compress_batch_size"]
    )


@pytest.mark.e2e
def test_pipeline_tiny_budget(tmp_path, capsys):
    budgets = ["--n-timesteps", "2048", "--steer-timesteps", "2048"]
    assert (
        main(["pipeline", "--env", "Pendulum-v1", *budgets, "--log-folder", str(tmp_path), "--episodes", "2", "--no-progress"])
        == 0
    )
    out = capsys.readouterr().out
    assert "random" in out and "zero" in out and "steer" in out
    steer_run = tmp_path / "steergenpo" / "Pendulum-v1_1"
    results = yaml.safe_load((steer_run / "latent_rules.json").read_text())
    assert set(results) == {"random", "zero", "steer", "deployed"}  # deployed: the validated bundle
    assert all(np.isfinite(results[rule]["mean"]) and results[rule]["episodes"] == 2 for rule in results)
    controller = SteerGenPO.load(steer_run / "steergenpo.zip")
    assert controller.predict(np.zeros(3, dtype=np.float32))[0].shape == (1,)
    assert (tmp_path / "genpo" / "Pendulum-v1_1" / "Pendulum-v1.zip").is_file()
    # a second evaluation never overwrites the first
    assert main(["eval", "--env", "Pendulum-v1", "--run", str(steer_run), "--episodes", "1"]) == 0
    assert (steer_run / "latent_rules_2.json").is_file()
    assert yaml.safe_load((steer_run / "latent_rules.json").read_text()) == results


@pytest.mark.e2e
def test_resume_continues_killed_run(tmp_path):
    """Kill a training run after its second checkpoint, resume it in place (and a moved copy of it): each lands on the
    undisturbed run's step count and checkpoint steps, keeps its logs, records no episode twice; a finished run is not
    trained again. The checkpoints (every 1536 steps) are off the rollouts' grid (2048), so the resume from the last
    update (2048) must count them from the run's start."""
    command = [*SGPO, "train", "--algo", "genpo", "--env", "Pendulum-v1", "-f", str(tmp_path), "-n", "6144"]
    command += ["--save-freq", "1536", "--seed", "0", "--no-progress"]
    run = tmp_path / "genpo" / "Pendulum-v1_1"
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while not (run / "rl_model_3072_steps.zip").is_file() and process.poll() is None:  # the per-test timeout bounds it
        time.sleep(0.2)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert (run / "rl_model_3072_steps.zip").is_file() and not (run / "Pendulum-v1.zip").is_file()
    monitor_before = monitor_rows(run / "0.monitor.csv")
    wall_before = checkpoint_wall_s(run, 3072)
    tensorboard_before = set((tmp_path / "tensorboard").rglob("events*"))
    moved = tmp_path / "elsewhere" / "my_run"  # out of <log>/genpo/: resumed from what its args.yml says
    shutil.copytree(run, moved)

    for folder in (run, moved):
        subprocess.run([*command, "--resume", str(folder)], check=True, stdout=subprocess.DEVNULL)
        model = GenPO.load(folder / "Pendulum-v1.zip")
        assert model.num_timesteps == 6144  # 3 rollouts of 4 x 512, as without the kill
        assert sorted(steps for steps, _ in checkpoints(folder)) == [1536, 3072, 4608, 6144]
        monitor_after = monitor_rows(folder / "0.monitor.csv")
        kept = [row for row in monitor_after if row in monitor_before]
        assert 0 < len(kept) <= len(monitor_before) and monitor_after[: len(kept)] == monitor_before[: len(kept)]
        assert sum(int(row.split(",")[1]) for row in monitor_after) <= 6144 // 4  # env 0's steps: no episode counted twice
        times = [float(row.split(",")[2]) for row in monitor_after]
        assert times == sorted(times)  # the clock continues across the resume
        walls = [checkpoint_wall_s(folder, steps) for steps in (1536, 3072, 4608, 6144)]
        assert 0 < walls[0] < wall_before <= walls[1] < walls[2] < walls[3]  # so does the manifests' wall time
    assert not (tmp_path / "genpo" / "Pendulum-v1_2").exists()  # resumed in place
    assert tensorboard_before <= set((tmp_path / "tensorboard").rglob("events*"))
    final = (run / "Pendulum-v1.zip").read_bytes()
    done = subprocess.run([*command, "--resume", str(run)], check=True, capture_output=True, text=True)
    assert "finished training" in done.stdout and (run / "Pendulum-v1.zip").read_bytes() == final


@pytest.mark.e2e
def test_a_resumed_run_continues_its_command_curriculum(tmp_path, capsys):
    """G1's command curriculum: each checkpoint's manifest records every training env's ranges, and a resume sets
    them back (here ranges written into the manifest, which a random policy's falls never widen further)."""
    import json

    logs = tmp_path / "logs"
    train = ["train", "--algo", "ppo", "--env", "sgpo_envs/Velocity-Flat-G1-Legs-v0", "-f", str(logs), "-n", "1024"]
    train += ["--save-freq", "256", "--seed", "0", "--eval-freq", "-1", "--no-progress", "-params", "n_envs:2", "n_steps:256"]
    assert main(train) == 0
    out = capsys.readouterr().out  # logged after each rollout, as curriculum/v_x_high etc.
    assert "curriculum/" in out and "v_x_high" in out
    run = logs / "ppo" / "sgpo_envs-Velocity-Flat-G1-Legs-v0_1"
    manifest = run / "rl_model_512_steps.manifest.json"
    record = json.loads(manifest.read_text())
    assert [state["command_ranges"] for state in record["curriculum"]] == [[[-0.1, 0.1], [-0.1, 0.1], [-0.2, 0.2]]] * 2
    no_scores = {"track_ang_vel_z": [], "track_lin_vel_xy": []}
    wider = [
        {"command_ranges": [[-0.7, 0.7], [-0.4, 0.4], [-0.9, 0.9]], "scores": no_scores},
        {"command_ranges": [[-0.3, 0.3], [-0.2, 0.2], [-0.5, 0.5]], "scores": no_scores},
    ]
    manifest.write_text(json.dumps({**record, "curriculum": wider}))
    (run / "sgpo_envs-Velocity-Flat-G1-Legs-v0.zip").unlink()
    for later in (768, 1024):  # the run resumes from its 512-step checkpoint
        for leftover in run.glob(f"rl_model*_{later}_steps*"):
            leftover.unlink()
    assert (
        main(["train", "--algo", "ppo", "--env", "sgpo_envs/Velocity-Flat-G1-Legs-v0", "--resume", str(run), "-f", str(logs)])
        == 0
    )
    resumed = json.loads((run / "rl_model_1024_steps.manifest.json").read_text())["curriculum"]
    assert [state["command_ranges"] for state in resumed] == [state["command_ranges"] for state in wider]


def test_resume_skips_checkpoints_written_only_in_part(tmp_path):
    """A run killed while saving leaves a truncated zip, or a zip without its statistics: resume from the one before."""

    def checkpoint(steps: int, truncate: bool = False, statistics: bool = True) -> None:
        path = tmp_path / f"rl_model_{steps}_steps.zip"
        with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
            archive.writestr("data", "{}")
            archive.writestr("policy.pth", os.urandom(4096))
        if truncate:
            path.write_bytes(path.read_bytes()[:2000])
        if statistics:
            (tmp_path / f"rl_model_vecnormalize_{steps}_steps.pkl").write_bytes(pickle.dumps({"steps": steps}))

    checkpoint(1024)
    checkpoint(2048, truncate=True)
    checkpoint(3072, statistics=False)
    with pytest.warns(UserWarning, match="rl_model_3072_steps.zip .* written only in part") as caught:
        assert latest_complete_checkpoint(tmp_path) == (tmp_path / "rl_model_1024_steps.zip", 1024)
    assert any("rl_model_2048_steps.zip" in str(w.message) for w in caught)
    (tmp_path / "rl_model_vecnormalize_1024_steps.pkl").write_bytes(pickle.dumps({"steps": 1024})[:5])  # truncated too
    with pytest.warns(UserWarning):
        assert latest_complete_checkpoint(tmp_path) is None


@pytest.mark.e2e
def test_enjoy_opens_runs(tmp_path):
    train = ["--env", "Pendulum-v1", "-f", str(tmp_path), "-n", "1024", "--seed", "0", "--no-progress"]
    assert main(["train", "--algo", "ppo", *train]) == 0
    enjoy = ["--env", "Pendulum-v1", "-f", str(tmp_path), "--no-render", "-n", "20"]
    subprocess.run([sys.executable, "-m", "rl_zoo3.enjoy", "--algo", "ppo", *enjoy], check=True, stdout=subprocess.DEVNULL)
    assert main(["train", "--algo", "genpo", *train]) == 0
    base = str(tmp_path / "genpo" / "Pendulum-v1_1")
    assert main(["steer", "--env", "Pendulum-v1", "--base", base, "-f", str(tmp_path), "-n", "1024", "--no-progress"]) == 0
    for algo in ("genpo", "steergenpo"):
        subprocess.run([*SGPO, "enjoy", "--algo", algo, *enjoy], check=True, stdout=subprocess.DEVNULL)


def test_clear_errors(tmp_path, capsys, monkeypatch):
    assert main(["train", "--algo", "genpo", "--env", "NoSuchEnv-v0", "-f", str(tmp_path)]) == 2
    assert "NoSuchEnv-v0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", "--algo", "sac", "--env", "Pendulum-v1"])
    (tmp_path / "empty_run").mkdir()
    assert main(["steer", "--env", "Pendulum-v1", "--base", str(tmp_path / "empty_run"), "-f", str(tmp_path)]) == 2
    assert "holds no model" in capsys.readouterr().err
    assert (
        main(
            ["train", "--algo", "genpo", "--env", "Pendulum-v1", "--resume", str(tmp_path / "empty_run"), "-f", str(tmp_path)]
        )
        == 2
    )
    assert "cannot resume" in capsys.readouterr().err  # not inside <log>/genpo/: refused
    unfinished = tmp_path / "logs" / "genpo" / "Pendulum-v1_1"
    (unfinished / "Pendulum-v1").mkdir(parents=True)
    assert (
        main(["train", "--algo", "genpo", "--env", "Pendulum-v1", "--resume", str(unfinished), "-f", str(tmp_path / "logs")])
        == 2
    )
    assert "no complete" in capsys.readouterr().err
    bad = tmp_path / "configs"
    bad.mkdir()
    for algo in ALGORITHMS:
        (bad / config_path(algo).name).write_text(config_path(algo).read_text())
    config = yaml.safe_load((bad / "genpo.yml").read_text())
    config["Pendulum-v1"]["lerning_rate"] = 0.1
    (bad / "genpo.yml").write_text(yaml.safe_dump(config))
    monkeypatch.setenv("SGPO_ZOO_CONFIGS", str(bad))
    assert main(["train", "--algo", "genpo", "--env", "Pendulum-v1", "-f", str(tmp_path), "-n", "512"]) == 2
    assert "lerning_rate" in capsys.readouterr().err


@pytest.mark.e2e
def test_track_holds_a_command_and_measures_the_base(tmp_path, capsys):
    """``sgpo track`` on a velocity task: figures printed and written, never overwritten, clear errors."""
    env_id = "sgpo_envs/Velocity-Flat-Spot-v0"
    assert (
        main(["train", "--algo", "ppo", "--env", env_id, "-f", str(tmp_path), "-n", "512", "--seed", "0", "--no-progress"])
        == 0
    )
    run = tmp_path / "ppo" / "sgpo_envs-Velocity-Flat-Spot-v0_1"
    track = ["track", "--env", env_id, "--run", str(run), "--episodes", "1", "--command", "0.5", "0", "0"]
    assert main(track) == 0
    assert "forward" in capsys.readouterr().out
    results = yaml.safe_load((run / "command_tracking.json").read_text())
    assert results["algo"] == "ppo" and results["command"] == [0.5, 0.0, 0.0] and results["episodes"] == 1
    assert results["model"] == "sgpo_envs-Velocity-Flat-Spot-v0.zip"  # the file measured
    assert all(np.isfinite(results[key]) for key in ("return_mean", "forward_velocity", "lateral_velocity", "yaw_rate"))
    assert main(track) == 0
    assert (run / "command_tracking_2.json").is_file() and yaml.safe_load(
        (run / "command_tracking.json").read_text()
    ) == results
    earliest = checkpoints(run)[-1][0]
    assert main([*track, "--checkpoint", str(earliest)]) == 0  # a checkpoint chosen after training, measured as itself
    assert yaml.safe_load((run / "command_tracking_3.json").read_text())["model"] == f"rl_model_{earliest}_steps.zip"
    assert main([*track, "--checkpoint", str(earliest + 1)]) == 2
    assert f"no checkpoint at {earliest + 1} steps (it has [{earliest}, " in capsys.readouterr().err
    assert main([*track[:-3], "5.0", "0", "0"]) == 2
    assert "outside the ranges" in capsys.readouterr().err
    assert main(["track", "--env", env_id, "--run", str(tmp_path)]) == 2
    assert "rl-zoo3 log" in capsys.readouterr().err


@pytest.mark.e2e
def test_a_built_wheel_ships_the_zoo_configs(tmp_path):
    """``pip install .`` (not editable) must give an sgpo that finds its configs: they are package data."""
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", str(root), "-w", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr
    (wheel,) = tmp_path.glob("sgpo-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {f"sgpo_sb3/zoo_configs/{file}" for _, file in ALGORITHMS.values()} <= names


@pytest.mark.parametrize("command", ["eval", "track", "pipeline", "paths"])
def test_episode_counts_below_one_are_refused(command, capsys):
    argv = [command, "--episodes", "0"] + ([] if command == "pipeline" else ["--env", "Pendulum-v1", "--run", "somewhere"])
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2 and "must be >= 1" in capsys.readouterr().err


def test_a_run_folder_moved_out_of_the_zoo_layout_is_known_by_its_args(checkpointed_run, tmp_path):
    from sgpo_sb3.zoo.runs import run_algo

    moved = tmp_path / "ppo" / "my_genpo_run"  # even inside a folder named for another algorithm
    shutil.copytree(checkpointed_run, moved)
    assert run_algo(moved) == "genpo" and run_algo(tmp_path / "steergenpo" / "Pendulum-v1_1") == "steergenpo"


def test_eval_refuses_a_ppo_run_that_is_not_one(tmp_path, capsys):
    genpo_run = tmp_path / "genpo" / "Pendulum-v1_1"
    genpo_run.mkdir(parents=True)
    assert main(["eval", "--env", "Pendulum-v1", "--run", str(tmp_path / "steer"), "--ppo-run", str(genpo_run)]) == 2
    assert "not a PPO run" in capsys.readouterr().err


def test_run_configs_are_read_without_running_code(tmp_path):
    from sgpo_sb3.zoo.runs import read_run_config

    sentinel = tmp_path / "code_ran"
    evil = tmp_path / "config.yml"
    evil.write_text(f"!!python/object/apply:os.system ['touch {sentinel}']\n")
    with pytest.raises(ValueError, match="safely"):
        read_run_config(evil)
    assert not sentinel.exists()
    zoo = tmp_path / "zoo.yml"  # what rl-zoo3 writes: an OrderedDict of pairs
    zoo.write_text("!!python/object/apply:collections.OrderedDict\n- - - n_envs\n    - 8\n  - - policy\n    - MlpPolicy\n")
    assert read_run_config(zoo) == {"n_envs": 8, "policy": "MlpPolicy"}


@pytest.fixture(scope="module")
def checkpointed_run(tmp_path_factory) -> Path:
    """A finished tiny GenPO run with checkpoints (and manifests) at 1024 and 2048 steps."""
    folder = tmp_path_factory.mktemp("checkpointed")
    flags = ["-f", str(folder), "-n", "2048", "--save-freq", "1024", "--seed", "0", "--no-progress", "--eval-freq", "-1"]
    one_rollout = ["-params", "n_envs:1", "n_steps:1024", "batch_size:256"]
    assert main(["train", "--algo", "genpo", "--env", "HalfCheetah-v5", *flags, *one_rollout]) == 0
    return folder / "genpo" / "HalfCheetah-v5_1"


@pytest.mark.parametrize("with_manifest", [True, False])
def test_a_checkpoint_cut_anywhere_is_skipped(checkpointed_run, tmp_path, with_manifest):
    """50 cut points through the newest checkpoint's zip: always skipped (the one before is taken), never a crash."""
    import shutil

    run = tmp_path / "run"
    shutil.copytree(checkpointed_run, run)
    assert (run / "rl_model_2048_steps.manifest.json").is_file()
    if not with_manifest:
        (run / "rl_model_2048_steps.manifest.json").unlink()
    model = (run / "rl_model_2048_steps.zip").read_bytes()
    for cut in np.linspace(1, len(model) - 1, 50).astype(int):
        (run / "rl_model_2048_steps.zip").write_bytes(model[:cut])
        with pytest.warns(UserWarning, match="rl_model_2048_steps.zip"):
            assert latest_complete_checkpoint(run) == (run / "rl_model_1024_steps.zip", 1024)
    (run / "rl_model_2048_steps.zip").write_bytes(model)
    assert latest_complete_checkpoint(run) == (run / "rl_model_2048_steps.zip", 2048)


def test_checkpoint_completeness_never_unpickles(checkpointed_run, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(checkpointed_run, run)
    sentinel = tmp_path / "code_ran"

    for manifest in run.glob("*.manifest.json"):
        manifest.unlink()
    (run / "rl_model_vecnormalize_2048_steps.pkl").write_bytes(payload(sentinel))
    assert latest_complete_checkpoint(run) == (run / "rl_model_2048_steps.zip", 2048)  # a well-formed pickle, not run
    assert not sentinel.exists()


def test_resume_trains_on_with_the_runs_own_settings(checkpointed_run, tmp_path, capsys):
    """``--resume RUN`` alone continues the run as it was started (its budget, seed, checkpoint frequency and
    ``-params``, not the zoo config's); a seed or hyper-parameter other than the recorded one is refused untouched."""
    import shutil

    logs = tmp_path / "logs"
    run = logs / "genpo" / checkpointed_run.name
    shutil.copytree(checkpointed_run, run)
    for leftover in ["HalfCheetah-v5.zip", *[p.name for p in run.glob("rl_model*_2048_steps*")]]:
        (run / leftover).unlink()
    before = {p: p.read_bytes() for p in sorted(run.rglob("*")) if p.is_file()}
    resume = ["train", "--algo", "genpo", "--env", "HalfCheetah-v5", "--resume", str(run), "-f", str(logs), "--no-progress"]
    for flags, message in [(["--seed", "1"], "started with --seed 0"), (["-params", "n_steps:512"], "n_steps:1024")]:
        assert main([*resume, *flags]) == 2
        assert message in capsys.readouterr().err
        assert {p: p.read_bytes() for p in sorted(run.rglob("*")) if p.is_file()} == before
    assert main(resume) == 0
    assert "Seed: 0" in capsys.readouterr().out
    model = GenPO.load(run / "HalfCheetah-v5.zip")
    assert model.num_timesteps == 2048 and model.n_steps == 1024 and model.n_envs == 1  # the zoo config: 1M, 2048 x 8
    assert sorted(steps for steps, _ in checkpoints(run)) == [1024, 2048]


@pytest.mark.e2e
def test_a_steer_run_resumes_on_the_base_it_steers_only(tmp_path, capsys):
    """A steer run resumes on the base it steers, deployed as it was (a stale validation table is refused)."""
    logs, flags = tmp_path / "logs", ["--seed", "0", "--no-progress", "--eval-freq", "-1"]
    for seed in ("0", "1"):
        train = ["train", "--algo", "genpo", "--env", "Pendulum-v1", "-f", str(logs), "-n", "1024", "--seed", seed]
        assert main([*train, "--no-progress"]) == 0
    steered, other = logs / "genpo" / "Pendulum-v1_1", logs / "genpo" / "Pendulum-v1_2"
    steer = ["steer", "--env", "Pendulum-v1", "-f", str(logs)]
    assert main([*steer, "--base", str(steered), "-n", "4096", "--save-freq", "2048", *flags]) == 0
    run = logs / "steergenpo" / "Pendulum-v1_1"
    for leftover in [run / "Pendulum-v1.zip", *run.glob("rl_model*_4096_steps*")]:
        leftover.unlink()
    capsys.readouterr()
    assert main([*steer, "--base", str(other), "--resume", str(run)]) == 2
    assert "it steers" in capsys.readouterr().err and not (run / "Pendulum-v1.zip").exists()
    # the first deployment was validated: an unranked one would leave that table beside a bundle it did not choose
    assert main([*steer, "--base", str(steered), "--resume", str(run), "--last-checkpoint"]) == 2
    assert "validation.json: an earlier deployment's validation" in capsys.readouterr().err
    assert not (run / "Pendulum-v1.zip").exists()
    assert main([*steer, "--base", str(steered), "--resume", str(run), "--no-progress"]) == 0
    assert (run / "Pendulum-v1.zip").is_file()


@pytest.mark.parametrize(
    "algo, env_id, message", [("ppo", "HalfCheetah-v5", "'genpo' run"), ("genpo", "Hopper-v5", "made for HalfCheetah-v5")]
)
def test_resume_refuses_a_run_of_another_algo_or_env(checkpointed_run, tmp_path, capsys, algo, env_id, message):
    import shutil

    logs = tmp_path / "logs"
    run = logs / "genpo" / checkpointed_run.name
    shutil.copytree(checkpointed_run, run)
    before = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    assert main(["train", "--algo", algo, "--env", env_id, "--resume", str(run), "-f", str(logs), "--no-progress"]) == 2
    assert message in capsys.readouterr().err
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == before  # nothing left behind


@pytest.mark.parametrize(
    "param, message",
    [
        ("n_steps:abc", "not a value sgpo reads"),
        ("n_steps:'abc'", "n_steps must be a whole number"),
        ("n_steps:-5", "n_steps must be a whole number"),
        ("learning_rate:nan", "not a value sgpo reads"),
        ("learning_rate:1e999", "numbers must be finite"),
        ("policy_kwargs:'dict(foo=1)'", "takes no ['foo']"),
        ("policy_kwargs:\"__import__('os').system('exit 3')\"", "Call expressions are not read"),
        ("n_steps", "key:value"),
        ("callback:['sgpo_sb3.MirrorAugmentation']", "has no symmetry() method"),
    ],
)
def test_bad_params_are_refused_before_a_run_folder_exists(tmp_path, capsys, param, message):
    assert main(["train", "--algo", "genpo", "--env", "Pendulum-v1", "-f", str(tmp_path / "logs"), "-params", param]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "logs").exists()


def test_statistics_the_project_reads_are_npz_never_the_pickle(checkpointed_run, tmp_path):
    """Steering a run reads its npz statistics: a payload in the run's vecnormalize.pkl never runs."""
    import shutil

    from sgpo_sb3.zoo.runs import run_vecnormalize

    logs = tmp_path / "logs"
    run = logs / "genpo" / checkpointed_run.name
    shutil.copytree(checkpointed_run, run)
    sentinel = tmp_path / "code_ran"

    for pickled in run.rglob("*vecnormalize*.pkl"):
        assert pickled.with_suffix(".npz").is_file()  # written beside every pickle
        pickled.write_bytes(payload(sentinel))
    assert run_vecnormalize(run, "HalfCheetah-v5", run / "HalfCheetah-v5.zip").suffix == ".npz"
    flags = ["-f", str(logs), "-n", "256", "--no-progress", "--eval-freq", "-1", *ONE_SMALL_ROLLOUT]
    assert main(["steer", "--env", "HalfCheetah-v5", "--base", str(run), *flags]) == 0
    assert (
        main(["eval", "--env", "HalfCheetah-v5", "--run", str(logs / "steergenpo" / "HalfCheetah-v5_1"), "--episodes", "1"])
        == 0
    )
    assert not sentinel.exists()


@pytest.mark.e2e
def test_a_gymnasium_robotics_dict_task_runs_both_stages_through_the_zoo(tmp_path, capsys):
    """FetchReachDense (Dict observations, per-key VecNormalize) with the configs as shipped: train, steer, eval."""
    env_id, tiny = "FetchReachDense-v4", ["-params", "n_envs:2", "n_steps:64", "batch_size:64"]
    common = ["-n", "256", "-f", str(tmp_path), "--no-progress", "--eval-freq", "-1", *tiny]
    assert main(["train", "--algo", "genpo", "--env", env_id, *common]) == 0
    base = tmp_path / "genpo" / "FetchReachDense-v4_1"
    assert main(["steer", "--env", env_id, "--base", str(base), *common]) == 0
    steer_run = tmp_path / "steergenpo" / "FetchReachDense-v4_1"
    assert main(["eval", "--env", env_id, "--run", str(steer_run), "--episodes", "1"]) == 0
    results = yaml.safe_load((steer_run / "latent_rules.json").read_text())
    assert set(results) == {"random", "zero", "steer", "deployed"} and all(
        np.isfinite(results[rule]["mean"]) for rule in results
    )


@pytest.mark.e2e
def test_plot_draws_rl_zoo3_training_curves_into_a_png(tmp_path, capsys):
    flags = ["-n", "1024", "-f", str(tmp_path), "--no-progress", "--eval-freq", "-1", *ONE_SMALL_ROLLOUT]
    assert main(["train", "--algo", "genpo", "--env", "Pendulum-v1", *flags]) == 0
    plot = [
        "plot",
        "--algo",
        "genpo",
        "--env",
        "Pendulum-v1",
        "-f",
        str(tmp_path),
        "-w",
        "2",
        "-o",
        str(tmp_path / "curves.png"),
    ]
    assert main(plot) == 0 and main(plot) == 0
    assert (tmp_path / "curves.png").read_bytes()[:4] == b"\x89PNG" and (
        tmp_path / "curves_2.png"
    ).is_file()  # never overwritten
    assert main([*plot[:4], "Hopper-v5", *plot[5:]]) == 2
    assert "no genpo runs of ['Hopper-v5']" in capsys.readouterr().err


@pytest.mark.e2e
def test_trust_follows_the_chain_from_a_steer_run_to_its_base(tmp_path, capsys):
    """A steer run's base must be the file it recorded (SHA-256) and lie in its log folder, unless --trust-pickles;
    a model zip that is not a bundle is exported only with the flag."""
    import shutil

    budgets = ["--n-timesteps", "512", "--steer-timesteps", "512", "--episodes", "1", "--no-progress"]
    assert main(["pipeline", "--env", "Pendulum-v1", *budgets, "--log-folder", str(tmp_path / "logs")]) == 0
    capsys.readouterr()
    steer_run, base_run = tmp_path / "logs" / "steergenpo" / "Pendulum-v1_1", tmp_path / "logs" / "genpo" / "Pendulum-v1_1"
    config = steer_run / "Pendulum-v1" / "config.yml"
    assert "base_sha256: " in config.read_text()
    evaluate = ["eval", "--env", "Pendulum-v1", "--run", str(steer_run), "--episodes", "1"]
    assert main(evaluate) == 0
    outside = tmp_path / "elsewhere" / "base.zip"  # a clean config.yml naming a zip outside the log folder
    outside.parent.mkdir()
    shutil.copy(base_run / "Pendulum-v1.zip", outside)
    original = config.read_text()
    config.write_text(original.replace(str((base_run / "Pendulum-v1.zip").resolve()), str(outside)))
    assert main(evaluate) == 2 and "--trust-pickles" in capsys.readouterr().err
    assert main([*evaluate, "--trust-pickles"]) == 0
    (base_run / "Pendulum-v1.zip").write_bytes((base_run / "Pendulum-v1.zip").read_bytes() + b"\0")  # not the recorded file
    config.write_text(original)
    assert main([*evaluate, "--trust-pickles"]) == 2 and "SHA-256 differs" in capsys.readouterr().err
    onnx = tmp_path / "genpo.onnx"
    assert main(["export", str(outside), "-o", str(onnx)]) == 2 and "--trust-pickles" in capsys.readouterr().err
    assert not onnx.exists()
    assert main(["export", str(outside), "-o", str(onnx), "--trust-pickles"]) == 0 and onnx.is_file()


@pytest.mark.e2e
def test_a_steer_run_moved_with_its_base_loads_from_relative_paths(tmp_path):
    """A shipped steer run records its base relative to its own folder (pretrained/): it loads wherever it lies."""
    import os
    import shutil

    from sgpo_sb3.zoo.steering import controller_from_steer_run

    budgets = ["--n-timesteps", "512", "--steer-timesteps", "512", "--episodes", "1", "--no-progress"]
    assert main(["pipeline", "--env", "Pendulum-v1", *budgets, "--log-folder", str(tmp_path / "logs")]) == 0
    shutil.copytree(tmp_path / "logs", tmp_path / "shipped")
    shutil.rmtree(tmp_path / "logs")  # the absolute paths recorded by `sgpo steer` are gone
    steer_run = tmp_path / "shipped" / "steergenpo" / "Pendulum-v1_1"
    config = steer_run / "Pendulum-v1" / "config.yml"
    text = config.read_text()
    base_run = tmp_path / "logs" / "genpo" / "Pendulum-v1_1"
    relative = os.path.relpath(tmp_path / "shipped" / "genpo" / "Pendulum-v1_1", steer_run)
    config.write_text(text.replace(str(base_run), relative))
    controller, wrapper = controller_from_steer_run(steer_run, "Pendulum-v1")
    assert Path(wrapper["base"]).is_file() and controller.predict(np.zeros(3))[0].shape == (1,)


def test_inputs_that_used_to_end_in_tracebacks_are_rc_2_errors(tmp_path, capsys):
    """Each is an `sgpo <command>: error:` naming the problem, exit code 2, and no run folder or file left behind."""
    pretrained = Path(__file__).resolve().parents[2] / "pretrained"
    h1 = "sgpo_envs/Velocity-Flat-H1-v0"
    (tmp_path / "bad.zip").write_text("not a zip")
    truncated = (pretrained / "genpo" / "sgpo_envs-Velocity-Flat-H1-v0_1" / "sgpo_envs-Velocity-Flat-H1-v0.zip").read_bytes()[
        :100
    ]
    (tmp_path / "cut.zip").write_bytes(truncated)
    logs = tmp_path / "logs"
    cases = [
        (["export", str(tmp_path / "bad.zip"), "-o", str(tmp_path / "x.onnx")], "not a zip file"),
        (["export", str(tmp_path / "cut.zip"), "-o", str(tmp_path / "x.onnx")], "not a zip file"),
        (
            [
                "steer",
                "--env",
                h1,
                "--base",
                str(pretrained / "ppo" / "sgpo_envs-Velocity-Flat-H1-v0_1"),
                "-f",
                str(logs),
                "-n",
                "64",
            ],
            "GenPO policy",
        ),
        (
            [
                "steer",
                "--env",
                "Hopper-v5",
                "--base",
                str(pretrained / "genpo" / "sgpo_envs-Velocity-Flat-H1-v0_1"),
                "-f",
                str(logs),
            ],
            "is a run of sgpo_envs/Velocity-Flat-H1-v0, not of --env Hopper-v5",
        ),
        (
            ["eval", "--env", "Hopper-v5", "--run", str(pretrained / "steergenpo" / "sgpo_envs-Velocity-Flat-H1-v0_4")],
            "is a run of sgpo_envs/Velocity-Flat-H1-v0",
        ),
        (["train", "--algo", "genpo", "--env", "Pendulum-v1", "-f", str(logs), "-n", "0"], "-n 0"),
        (["train", "--algo", "genpo", "--env", "Pendulum-v1", "-f", str(logs), "-params", "learning_rate:nan"], "not a value"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        error = capsys.readouterr().err
        assert error.startswith(f"sgpo {argv[0]}: error:") and message in error, (argv, error)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.zip", "cut.zip"]


def test_a_run_config_with_a_misused_tag_is_refused_unread(tmp_path):
    from sgpo_sb3.zoo.runs import read_run_config

    for text in (
        "!!python/object/apply:collections.OrderedDict 5\n",
        "!!python/object/apply:collections.OrderedDict [[1, 2, 3]]\n",
        "!!python/object/apply:os.system ['exit 3']\n",
    ):
        (tmp_path / "config.yml").write_text(text)
        with pytest.raises(ValueError, match="not a config this sgpo reads safely"):
            read_run_config(tmp_path / "config.yml")


def test_track_on_a_task_without_velocity_commands_is_an_rc_2_error(checkpointed_run, capsys):
    command = [
        "track",
        "--env",
        "HalfCheetah-v5",
        "--run",
        str(checkpointed_run),
        "--command",
        "0",
        "0",
        "0",
        "--episodes",
        "1",
    ]
    assert main(command) == 2 and "is not a velocity task" in capsys.readouterr().err


def test_a_named_checkpoint_is_the_controller_measured(checkpointed_run):
    """controllers_of_run(..., checkpoint_steps=N): the run's rl_model_N_steps.zip with the statistics saved beside it."""
    from sgpo_sb3.zoo.evaluation import controller_file, controller_from_model, controllers_of_run

    assert controller_file(checkpointed_run, "HalfCheetah-v5", checkpoint_steps=1024).name == "rl_model_1024_steps.zip"
    zero = controllers_of_run(checkpointed_run, "HalfCheetah-v5", checkpoint_steps=1024)["genpo-zero"]
    statistics = checkpointed_run / "rl_model_vecnormalize_1024_steps.npz"
    same = controller_from_model("genpo", checkpointed_run / "rl_model_1024_steps.zip", statistics)
    final = controllers_of_run(checkpointed_run, "HalfCheetah-v5")["genpo-zero"]
    obs = np.random.default_rng(0).normal(size=17)
    assert np.array_equal(zero(obs), same(obs)) and not np.array_equal(zero(obs), final(obs))
    with pytest.raises(FileNotFoundError, match=r"no checkpoint at 1000 steps \(it has \[1024, 2048\]\)"):
        controllers_of_run(checkpointed_run, "HalfCheetah-v5", checkpoint_steps=1000)


def test_an_unfinished_run_ships_its_newest_checkpoint_with_that_checkpoint_s_statistics(checkpointed_run, tmp_path):
    """scripts/ship_run.py on a run stopped after its 1024-step checkpoint: the shipped folder holds that checkpoint's
    policy, the statistics saved with it, the monitor episodes that ended within its steps, and only the tracking results
    that measured it."""
    from sgpo_sb3.zoo import shipping as ship_run

    run = tmp_path / "logs" / "genpo" / checkpointed_run.name
    shutil.copytree(checkpointed_run, run)
    for unfinished in [run / "HalfCheetah-v5.zip", *run.glob("HalfCheetah-v5/vecnormalize.*"), *run.glob("rl_model*2048*")]:
        unfinished.unlink()
    (run / "command_grid.json").write_text(json.dumps({"model": "rl_model_1024_steps.zip"}))
    (run / "command_grid_2.json").write_text(json.dumps({"model": "rl_model_2048_steps.zip"}))  # a checkpoint since lost
    target = ship_run.ship(run, tmp_path / "pretrained" / "genpo", "HalfCheetah-v5", "HalfCheetah-v5_7")
    assert (target / "command_grid.json").is_file() and not (target / "command_grid_2.json").exists()

    assert target == tmp_path / "pretrained" / "genpo" / "HalfCheetah-v5_7"
    shipped = target / "HalfCheetah-v5"
    assert (shipped / "vecnormalize.npz").read_bytes() == (run / "rl_model_vecnormalize_1024_steps.npz").read_bytes()
    assert (shipped / "vecnormalize.pkl").read_bytes() == (run / "rl_model_vecnormalize_1024_steps.pkl").read_bytes()
    model = GenPO.load(target / "HalfCheetah-v5.zip", device="cpu")
    checkpoint = GenPO.load(run / "rl_model_1024_steps.zip", device="cpu")
    assert model.num_timesteps == 1024
    for name, tensor in checkpoint.policy.state_dict().items():
        assert np.array_equal(model.policy.state_dict()[name].numpy(), tensor.numpy())
    episodes = (target / "0.monitor.csv").read_text().splitlines()[2:]
    assert len((run / "0.monitor.csv").read_text().splitlines()[2:]) == 2 and len(episodes) == 1  # 1000-step episodes


def test_a_named_checkpoint_of_a_finished_run_ships_with_its_statistics_and_without_the_final_model_s_results(
    checkpointed_run, tmp_path
):
    """scripts/ship_run.py --checkpoint: a checkpoint selected after training ships as the controller, with the
    statistics saved beside it; the run's tracking results of its final model stay behind (and ship with it); a
    checkpoint the run does not have is refused, naming those it has, and one written in part is refused, before
    anything is written."""
    from sgpo_sb3.zoo import shipping as ship_run

    run = tmp_path / "logs" / "genpo" / checkpointed_run.name
    shutil.copytree(checkpointed_run, run)
    (run / "command_grid.json").write_text(json.dumps({"model": "HalfCheetah-v5.zip"}))  # the final model's
    destination = tmp_path / "pretrained" / "genpo"
    with pytest.raises(FileNotFoundError, match=r"no checkpoint at 1500 steps \(it has \[1024, 2048\]\)"):
        ship_run.ship(run, destination, "HalfCheetah-v5", "HalfCheetah-v5_8", checkpoint_steps=1500)
    torn = run / "rl_model_2048_steps.zip"
    torn.write_bytes(torn.read_bytes()[:-100])  # as a run killed while saving leaves it
    with pytest.raises(ValueError, match=r"rl_model_2048_steps\.zip was written only in part"):
        ship_run.ship(run, destination, "HalfCheetah-v5", "HalfCheetah-v5_8", checkpoint_steps=2048)
    assert not destination.exists()
    target = ship_run.ship(run, destination, "HalfCheetah-v5", "HalfCheetah-v5_8", checkpoint_steps=1024)
    shipped = target / "HalfCheetah-v5"
    assert (shipped / "vecnormalize.npz").read_bytes() == (run / "rl_model_vecnormalize_1024_steps.npz").read_bytes()
    assert GenPO.load(target / "HalfCheetah-v5.zip", device="cpu").num_timesteps == 1024
    assert not (target / "command_grid.json").exists() and (target / "0.monitor.csv").is_file()
    final = ship_run.ship(run, destination, "HalfCheetah-v5", "HalfCheetah-v5_9")
    assert (final / "command_grid.json").read_text() == (run / "command_grid.json").read_text()


def test_a_shipped_command_keeps_no_path_of_the_training_machine(tmp_path):
    from sgpo_sb3.zoo.shipping import _portable_command

    command = tmp_path / "command.txt"
    for recorded, portable in (
        (
            "/home/u/.venv/bin/python /home/u/.venv/bin/sgpo train --algo ppo --env Hopper-v5\n",
            "sgpo train --algo ppo --env Hopper-v5\n",
        ),
        (
            "/home/u/.venv/bin/python -m sgpo_sb3.zoo.study_cell s.yml cell runs docs ab12\n",
            "python -m sgpo_sb3.zoo.study_cell s.yml cell runs docs ab12\n",
        ),
    ):
        command.write_text(recorded)
        _portable_command(command)
        assert command.read_text() == portable


def test_ship_run_refuses_bad_input_with_rc_2_before_writing(checkpointed_run, tmp_path):
    destination = tmp_path / "pretrained" / "genpo"
    script = Path(__file__).parents[2] / "scripts" / "ship_run.py"
    for args, message in (
        (
            [str(checkpointed_run), str(destination), "--env", "HalfCheetah-v5", "--checkpoint", "1500"],
            "no checkpoint at 1500",
        ),
        ([str(checkpointed_run), str(destination), "--env", "Hopper-v5"], "not of --env Hopper-v5"),
        ([str(tmp_path / "no-such-run"), str(destination), "--env", "HalfCheetah-v5"], "does not exist"),
    ):
        done = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and "ship_run.py: error: " in done.stderr and message in done.stderr, done.stderr
    assert not destination.exists()


def test_a_steer_run_on_an_unfinished_base_finds_the_shipped_checkpoint_and_its_statistics(tmp_path):
    """A steer run trained on a GenPO checkpoint (rl_model_<N>_steps.zip and the statistics saved with it) records those
    files; ship() put them in the base's shipped folder as <ENV>.zip and <ENV>/vecnormalize.*, so that is where
    scripts/ship_run.py looks; any other file of the base keeps its place."""
    from sgpo_sb3.zoo import shipping as ship_run

    folder, name = tmp_path / "genpo" / "Ant-v5_1", "Ant-v5"
    assert ship_run.shipped_counterpart(folder, "rl_model_1400000_steps.zip", name) == folder / "Ant-v5.zip"
    for suffix in (".npz", ".pkl"):
        shipped = ship_run.shipped_counterpart(folder, f"rl_model_vecnormalize_1400000_steps{suffix}", name)
        assert shipped == folder / "Ant-v5" / f"vecnormalize{suffix}"
    assert ship_run.shipped_counterpart(folder, "Ant-v5.zip", name) == folder / "Ant-v5.zip"
    assert ship_run.shipped_counterpart(folder, "Ant-v5/vecnormalize.npz", name) == folder / "Ant-v5" / "vecnormalize.npz"


def test_each_checkpoint_records_the_training_wall_time_up_to_it(checkpointed_run):
    walls = [checkpoint_wall_s(checkpointed_run, steps) for steps in (1024, 2048)]
    assert 0 < walls[0] < walls[1]


@pytest.mark.e2e
def test_a_steer_run_ships_only_onto_the_shipped_copy_of_its_own_base(tmp_path):
    """scripts/ship_run.py: the base shipped under another name is found with --base; a folder named as the base's run
    folder but holding other parameters is refused, so a steered controller never ships onto the wrong generator; the
    tracking results of its deployed bundle ship with it."""

    import torch as th

    from sgpo_sb3.zoo import shipping as ship_run
    from sgpo_sb3.zoo.steering import controller_from_steer_run

    budgets = ["--n-timesteps", "512", "--steer-timesteps", "512", "--episodes", "1", "--no-progress"]
    assert main(["pipeline", "--env", "Pendulum-v1", *budgets, "--log-folder", str(tmp_path / "logs")]) == 0
    logs, pretrained = tmp_path / "logs", tmp_path / "pretrained"
    base = ship_run.ship(logs / "genpo" / "Pendulum-v1_1", pretrained / "genpo", "Pendulum-v1", "Pendulum-v1_5")
    decoy = ship_run.ship(logs / "genpo" / "Pendulum-v1_1", pretrained / "genpo", "Pendulum-v1")  # the run's own name
    model = GenPO.load(decoy / "Pendulum-v1.zip", device="cpu")
    with th.no_grad():
        next(model.policy.parameters()).add_(1.0)
    model.save(decoy / "Pendulum-v1.zip")
    with pytest.raises(ValueError, match="is not the base the run was trained on"):
        ship_run.ship(logs / "steergenpo" / "Pendulum-v1_1", pretrained / "steergenpo", "Pendulum-v1")
    assert not (pretrained / "steergenpo" / "Pendulum-v1_1").exists()  # a refused ship leaves nothing behind
    (logs / "steergenpo" / "Pendulum-v1_1" / "validation_paths.json").write_text("{}")  # as --validate-on paths leaves it
    (logs / "steergenpo" / "Pendulum-v1_1" / "command_grid.json").write_text(json.dumps({"model": "steergenpo.zip"}))
    target = ship_run.ship(logs / "steergenpo" / "Pendulum-v1_1", pretrained / "steergenpo", "Pendulum-v1", "a", base)
    assert (target / "validation_paths.json").read_text() == "{}" and (target / "command_grid.json").is_file()
    config = (target / "Pendulum-v1" / "config.yml").read_text()
    assert "../../genpo/Pendulum-v1_5/Pendulum-v1.zip" in config and "Pendulum-v1_1" not in config
    controller, wrapper = controller_from_steer_run(target, "Pendulum-v1")
    assert Path(wrapper["base"]).resolve() == (base / "Pendulum-v1.zip").resolve()
    assert controller.predict(np.zeros(3))[0].shape == (1,)
