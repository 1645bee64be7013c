"""One typed entry into training: a study cell's seed and a stage-2 latent penalty reach rl-zoo3 as values, through
a ``TrainSpec``; rl-zoo3's argv is built from the spec in one place and carries no hyper-parameter as text."""

from pathlib import Path

import pytest

from sgpo_sb3.zoo.runs import recorded_run
from sgpo_sb3.zoo.study import Cell, load_study
from sgpo_sb3.zoo.study_cell import train_spec
from sgpo_sb3.zoo.training import TrainSpec, spec_from_command_line, train, zoo_argv

ROOT = Path(__file__).resolve().parents[2]


def stage2_cell(tmp_path: Path, latent_penalty: float) -> Cell:
    text = (ROOT / "studies" / "smoke.yml").read_text()
    text = text.replace(
        "steergenpo: {n_timesteps: 2048,", f"steergenpo: {{n_timesteps: 2048, settings: {{latent_penalty: {latent_penalty}}},"
    )
    (tmp_path / "study.yml").write_text(text)
    return next(cell for cell in load_study(tmp_path / "study.yml").cells if cell.method == "steergenpo" and cell.seed == 1)


def test_a_cell_s_seed_and_latent_penalty_are_values_of_its_spec(tmp_path):
    cell = stage2_cell(tmp_path, 0.25)
    spec = train_spec(cell, tmp_path / "runs", resume=None, base_run=tmp_path / "base")
    assert spec.seed == 1 and spec.n_timesteps == 2048 and spec.latent_wrapper == {"latent_penalty": 0.25}
    assert spec.num_threads == 1 and spec.eval_freq == -1 and spec.progress is False
    argv = zoo_argv(spec, save_freq=1024)
    assert argv[argv.index("--seed") + 1] == "1" and argv[argv.index("-n") + 1] == "2048"
    assert "-params" not in argv and "--hyperparams" not in argv  # hyper-parameters go to the manager as values


def test_the_command_line_reads_params_and_env_kwargs_as_values():
    spec = spec_from_command_line(
        "genpo",
        "Pendulum-v1",
        ["-params", "n_steps:64", "policy_kwargs:dict(net_arch=[8])", "--seed", "3", "--vec-env", "dummy"],
    )
    assert spec.hyperparams == {"n_steps": 64, "policy_kwargs": {"net_arch": [8]}} and spec.seed == 3
    assert spec.zoo_flags == ("--vec-env", "dummy")  # flags sgpo does not read pass on as given
    assert spec_from_command_line("ppo", "Pendulum-v1", ["--env-kwargs", "g:9.0"]).env_kwargs == {"g": 9.0}
    with pytest.raises(ValueError, match="-params 'n_steps': expected key:value"):
        spec_from_command_line("ppo", "Pendulum-v1", ["-params", "n_steps"])


def test_what_rl_zoo3_receives_from_a_stage2_spec(tmp_path):
    """A tiny GenPO and its stage 2 from specs: the run's recorded config (what rl-zoo3's manager trained with) holds
    the latent penalty and the hyper-parameters as the spec gave them, and its args the seed."""
    small = {"n_envs": 1, "n_steps": 256, "batch_size": 64}
    common = dict(log_folder=tmp_path, n_timesteps=256, eval_freq=-1, num_threads=1, progress=False)
    base = train(TrainSpec("genpo", "Pendulum-v1", seed=4, hyperparams=small, **common))
    run = train(
        TrainSpec(
            "steergenpo",
            "Pendulum-v1",
            seed=5,
            hyperparams=small,
            base_run=base,
            latent_wrapper={"latent_penalty": 0.25},
            **common,
        )
    )
    args, config = recorded_run(run)  # read as sgpo reads them, without running code
    wrapper = next(w for w in config["vec_env_wrapper"] if isinstance(w, dict) and "sgpo_envs.LatentSteerVecEnv" in w)
    assert wrapper["sgpo_envs.LatentSteerVecEnv"]["latent_penalty"] == 0.25
    assert Path(wrapper["sgpo_envs.LatentSteerVecEnv"]["base"]) == (base / "Pendulum-v1.zip").resolve()
    assert config["n_steps"] == 256 and config["batch_size"] == 64 and args["seed"] == 5


def test_a_run_trained_with_nested_env_kwargs_records_them_as_plain_yaml(tmp_path):
    """rl-zoo3 evaluates ``--env-kwargs`` text, where equal tuples are one object: yaml.dump would write an alias and a
    Python tag, which sgpo's run reader refuses. The run's args.yml holds plain lists instead, and reads back."""
    pushes = {"push_robot": {"velocity_range": {"x": (-1.0, 1.0), "y": (-1.0, 1.0)}}}
    small = {"n_envs": 1, "n_steps": 64, "batch_size": 64, "n_epochs": 1, "callback": []}
    run = train(
        TrainSpec(
            "ppo",
            "sgpo_envs/Velocity-Flat-H1-v1",
            seed=0,
            hyperparams=small,
            env_kwargs={"event_params": pushes, "events": ["push_robot"]},
            log_folder=tmp_path,
            n_timesteps=64,
            eval_freq=-1,
            num_threads=1,
            progress=False,
        )
    )
    args_file = next(run.glob("*/args.yml")).read_text()
    assert "&id" not in args_file and "!!python/tuple" not in args_file
    velocity_range = {"x": [-1.0, 1.0], "y": [-1.0, 1.0]}
    assert recorded_run(run)[0]["env_kwargs"]["event_params"] == {"push_robot": {"velocity_range": velocity_range}}
