"""Hyper-parameter optimisation through rl-zoo3's -optimize: sgpo's samplers, shared storage, the best trial."""

import os
import subprocess
import sys
from pathlib import Path

import optuna
import pytest
import yaml

from sgpo_sb3.cli import main

TINY = [
    "-n",
    "256",
    "--n-evaluations",
    "1",
    "--eval-episodes",
    "1",
    "--sampler",
    "random",
    "--pruner",
    "none",
    "--no-progress",
]
TINY_PARAMS = ["-params", "n_envs:1", "n_steps:64", "batch_size:64"]
ONE_THREAD = {**os.environ, "OMP_NUM_THREADS": "1"}


def optimize(algo_args: list[str], folder: Path, storage: Path, trials: int) -> list[str]:
    return [
        sys.executable,
        "-m",
        "sgpo_sb3.cli",
        *algo_args,
        "-f",
        str(folder),
        "-optimize",
        "--n-trials",
        str(trials),
        "--n-jobs",
        "1",
        "--storage",
        str(storage),
        "--study-name",
        "shared",
        *TINY,
        *TINY_PARAMS,
    ]


def load_trials(storage: Path) -> list[optuna.trial.FrozenTrial]:
    journal = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(storage)))
    return optuna.load_study(study_name="shared", storage=journal).get_trials()


@pytest.mark.e2e
def test_two_genpo_workers_share_one_journal_study(tmp_path):
    storage = tmp_path / "study.log"
    command = optimize(["train", "--algo", "genpo", "--env", "Pendulum-v1"], tmp_path / "logs", storage, trials=2)
    workers = [
        subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ONE_THREAD) for _ in range(2)
    ]
    outputs = [worker.communicate(timeout=600) for worker in workers]
    for worker, (out, err) in zip(workers, outputs):
        assert worker.returncode == 0, err[-2000:]
        assert "Best trial of this study as a zoo_configs/genpo.yml entry:" in out
    trials = load_trials(storage)
    assert len(trials) == 4 and len({trial.number for trial in trials}) == 4  # both workers' trials, none twice
    assert all(trial.state == optuna.trial.TrialState.COMPLETE for trial in trials)
    assert {"learning_rate", "desired_kl", "flow_steps", "mixing", "latent_std", "compress_coef", "net_arch"} <= set(
        trials[0].params
    )
    entry = yaml.safe_load(outputs[0][0].split("zoo_configs/genpo.yml entry:")[1])
    assert set(entry) == {"Pendulum-v1"} and "flow_steps=" in entry["Pendulum-v1"]["policy_kwargs"]
    assert "time_net_arch=" in entry["Pendulum-v1"]["policy_kwargs"]  # the config's untuned policy_kwargs are kept


@pytest.mark.e2e
def test_steergenpo_tuning_samples_the_latent_penalty(tmp_path):
    flags = ["-n", "128", "-f", str(tmp_path / "logs"), "--no-progress", "--eval-freq", "-1", *TINY_PARAMS]
    assert main(["train", "--algo", "genpo", "--env", "Pendulum-v1", *flags]) == 0
    base = tmp_path / "logs" / "genpo" / "Pendulum-v1_1"
    storage = tmp_path / "steer.log"
    done = subprocess.run(
        optimize(["steer", "--env", "Pendulum-v1", "--base", str(base)], tmp_path / "logs", storage, trials=2),
        capture_output=True,
        text=True,
        timeout=600,
        env=ONE_THREAD,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    trials = load_trials(storage)
    assert len(trials) == 2 and {"latent_penalty", "latent_init_std", "learning_rate"} <= set(trials[0].params)
    entry = yaml.safe_load(done.stdout.split("zoo_configs/steergenpo.yml entry:")[1])["Pendulum-v1"]
    best = max(trials, key=lambda trial: trial.value)
    assert entry["vec_env_wrapper"][0]["sgpo_envs.LatentSteerVecEnv"]["latent_penalty"] == best.params["latent_penalty"]


def test_an_unknown_storage_url_is_refused(tmp_path, capsys):
    argv = ["train", "--algo", "genpo", "--env", "Pendulum-v1", "-f", str(tmp_path), "-optimize"]
    argv += ["--storage", "redis://somewhere", *TINY]
    assert main(argv) == 2
    assert "--storage 'redis://somewhere'" in capsys.readouterr().err
