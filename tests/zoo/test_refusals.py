"""Inputs that used to train wrong, write first or end in a traceback: each an rc-2 `sgpo <command>: error:` line
naming the input, before anything is written."""

import pytest

from sgpo_sb3.cli import main

TRAIN = ["train", "--algo", "ppo", "--env", "Pendulum-v1", "--no-progress", "--eval-freq", "-1"]


@pytest.mark.parametrize(
    "flags, named",
    [
        (["-n", "512", "-params", "learning_rate:'abc'"], "learning_rate is a number or rl-zoo3's schedule"),
        (["-n", "512", "-params", "clip_range:'lin_x'"], "clip_range"),
        (["-n", "512", "-params", "policy_kwargs:dict(net_arch=[-5])"], "net_arch must list layer widths"),
        (["-n", "512", "-params", "policy_kwargs:dict(net_arch=dict(pi=[100000], vf=[64]))"], "net_arch"),
        (["-n", "512", "--save-freq", "-3"], "--save-freq -3"),
        (["-n", "512", "--save-freq", "0"], "--save-freq 0"),
    ],
)
def test_bad_training_settings_are_refused_before_a_run_folder_exists(tmp_path, capsys, flags, named):
    assert main([*TRAIN, "-f", str(tmp_path / "logs"), *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sgpo train: error:") and named in err and not (tmp_path / "logs").exists()


def test_a_budget_that_is_not_a_number_names_the_command(tmp_path, capsys):
    with pytest.raises(SystemExit) as error:
        main([*TRAIN, "-n", "1e300", "-f", str(tmp_path / "logs")])
    assert error.value.code == 2 and capsys.readouterr().err.count("sgpo train: error:") == 1


@pytest.mark.parametrize("command", ["eval", "track", "paths", "robustness"])
def test_negative_seeds_are_refused(capsys, command):
    with pytest.raises(SystemExit) as error:
        main([command, "--env", "Pendulum-v1", "--run", "x", "--seed", "-1"])
    assert error.value.code == 2 and "--seed: must be in [0, 4294967295]" in capsys.readouterr().err


def test_a_resume_below_what_the_run_trained_is_refused_untouched(unfinished_run, capsys):
    run = unfinished_run
    before = {p.name: p.stat().st_mtime_ns for p in run.rglob("*")}
    assert main(["train", "--algo", "ppo", "--env", "Pendulum-v1", "--resume", str(run), "-n", "1000"]) == 2
    assert "has trained 1024 env steps already" in capsys.readouterr().err
    assert {p.name: p.stat().st_mtime_ns for p in run.rglob("*")} == before


def test_yaml_aliases_are_refused_in_study_files_and_run_configs(tmp_path, capsys):
    from sgpo_sb3.zoo.runs import read_run_config

    laughs = "a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\nc: [*b, *b, *b, *b, *b]\n"
    study = tmp_path / "laughs.yml"
    study.write_text("study: laughs\ntasks: [Pendulum-v1]\nseeds: [0]\nmethods: {genpo: {n_timesteps: 512}}\n" + laughs)
    assert main(["study", str(study), "--runs-folder", str(tmp_path / "r"), "--results-folder", str(tmp_path / "s")]) == 2
    assert "YAML aliases" in capsys.readouterr().err and not (tmp_path / "r").exists()
    config = tmp_path / "config.yml"
    config.write_text(laughs)
    with pytest.raises(ValueError, match="YAML aliases"):
        read_run_config(config)


def test_a_second_resume_of_one_run_folder_is_refused_while_the_first_holds_it(unfinished_run, capsys):
    from sgpo_sb3.zoo.runs import run_lock

    run = unfinished_run
    with run_lock(run, holder="the first resume"):  # as a first `sgpo train --resume` holds it
        assert main(["train", "--algo", "ppo", "--env", "Pendulum-v1", "--resume", str(run), "--no-progress"]) == 2
    assert "in use by another sgpo train or steer" in capsys.readouterr().err and not (run / "Pendulum-v1.zip").exists()


@pytest.mark.parametrize(
    "points, named",
    [
        ([[0.0, 0.0]] + [[float(i), 0.0] for i in range(1, 20_001)], "points must be 2 to"),
        ([[0.0, 0.0], [1e300, 0.0]], "within"),
    ],
)
def test_path_files_beyond_their_bounds_are_refused(tmp_path, points, named):
    import json

    from sgpo_envs.planning import load_path_file

    path = tmp_path / "path.json"
    path.write_text(json.dumps({"name": "big", "points": points, "time_limit_s": 10}))
    with pytest.raises(ValueError, match=named):
        load_path_file(path)


def test_statistics_whose_header_claims_too_many_entries_are_refused_before_allocating(tmp_path):
    import io
    import zipfile

    import numpy as np

    from sgpo_sb3.common.normalization import NormalizerStatistics

    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    path = tmp_path / "vecnormalize.npz"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("obs_mean.npy", header.getvalue())  # the header alone: no data behind its claim
    with pytest.raises(ValueError, match="claims"):
        NormalizerStatistics.load(path)


def test_a_resume_removes_what_a_killed_write_left_behind(unfinished_run):
    run = unfinished_run
    stale = run / ".rl_model_2048_steps.zip.999999999.tmp"  # no process has that pid
    stale.write_bytes(b"half a checkpoint")
    assert main(["train", "--algo", "ppo", "--env", "Pendulum-v1", "--resume", str(run), "--no-progress"]) == 0
    assert not stale.exists() and (run / "Pendulum-v1.zip").is_file()


def test_a_steer_run_on_unreadable_base_statistics_writes_nothing(tmp_path, capsys):
    logs = tmp_path / "logs"
    assert main(["train", "--algo", "genpo", "--env", "Hopper-v5", "-n", "512", "--no-progress", "-f", str(logs)]) == 0
    base = logs / "genpo" / "Hopper-v5_1"
    for statistics in base.rglob("vecnormalize.*"):
        statistics.write_bytes(b"not statistics")
    assert main(["steer", "--env", "Hopper-v5", "--base", str(base), "-n", "512", "-f", str(logs)]) == 2
    assert "statistics" in capsys.readouterr().err and not (logs / "steergenpo").exists()


def test_a_rollout_far_above_the_budget_is_refused_before_it_writes_a_flood_of_checkpoints(tmp_path, capsys):
    assert main([*TRAIN, "-n", "512", "-params", "n_steps:10000000", "-f", str(tmp_path / "logs")]) == 2
    err = capsys.readouterr().err
    assert "would write 784313" in err and "at most 1000" in err and not (tmp_path / "logs").exists()


def test_a_run_that_fails_in_set_up_leaves_no_run_folder(tmp_path, monkeypatch):
    from sgpo_sb3.zoo.experiment import SgpoExperimentManager

    def broken(self, *args, **kwargs):
        raise RuntimeError("the simulator would not start")

    monkeypatch.setattr(SgpoExperimentManager, "create_envs", broken)
    logs = tmp_path / "logs"
    with pytest.raises(RuntimeError, match="would not start"):
        main([*TRAIN, "-n", "2048", "-f", str(logs)])
    assert not list((logs / "ppo").glob("Pendulum-v1_*"))


def test_trainings_started_together_take_their_own_run_folders(tmp_path, monkeypatch):
    """A training whose run id another training took since (rl-zoo3 picks it before building the envs) takes the next
    one; a training that fails removes only its own folder, not one another training has just begun."""
    import rl_zoo3.exp_manager

    from sgpo_sb3.zoo.experiment import SgpoExperimentManager

    logs = tmp_path / "logs"
    taken = logs / "ppo" / "Pendulum-v1_1"
    taken.mkdir(parents=True)
    (taken / "0.monitor.csv").write_text("another training's\n")
    monkeypatch.setattr(rl_zoo3.exp_manager, "get_latest_run_id", lambda *args: 0)  # picked before _1 existed
    assert main([*TRAIN, "-n", "512", "-f", str(logs)]) == 0
    assert (logs / "ppo" / "Pendulum-v1_2" / "Pendulum-v1.zip").is_file()
    assert [p.name for p in taken.iterdir()] == ["0.monitor.csv"]

    def another_starts_then_this_fails(self, *args, **kwargs):
        (logs / "ppo" / "Pendulum-v1_4").mkdir()
        raise RuntimeError("the simulator would not start")

    monkeypatch.setattr(SgpoExperimentManager, "create_envs", another_starts_then_this_fails)
    with pytest.raises(RuntimeError, match="would not start"):
        main([*TRAIN, "-n", "512", "-f", str(logs)])
    assert sorted(p.name for p in (logs / "ppo").iterdir()) == ["Pendulum-v1_1", "Pendulum-v1_2", "Pendulum-v1_4"]


def test_an_optuna_storage_rl_zoo3_cannot_open_is_refused_before_a_monitor_file_exists(tmp_path, capsys):
    assert main([*TRAIN, "-n", "512", "-optimize", "--storage", "x.txt", "--study-name", "s", "-f", str(tmp_path / "l")]) == 2
    assert "--storage 'x.txt'" in capsys.readouterr().err and not (tmp_path / "l").exists()
