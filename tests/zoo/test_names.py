"""Names from strings import only trusted classes of their kind; env kwargs and study settings are plain values.

Each payload would create ``PWNED`` if any code of it ran: the refusal is an rc-2 ``sgpo <command>: error:`` line
naming the input, with nothing written.
"""

import os

import pytest
import yaml

from sgpo_sb3.cli import main
from sgpo_sb3.zoo.names import TRUST_VARIABLE, check_name, entry_names
from sgpo_sb3.zoo.study import StudyError, load_study

TRAIN = ["train", "--algo", "ppo", "--env", "Pendulum-v1", "-n", "512", "--no-progress", "--eval-freq", "-1"]


@pytest.fixture
def here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize(
    "flags, named",
    [
        (["-params", "callback:[{'os.system': {'command': 'touch PWNED'}}]"], "callback 'os.system'"),
        (["-params", "env_wrapper:[{'pydoc.pipepager': {'text': 'x', 'cmd': 'touch PWNED'}}]"], "pydoc.pipepager"),
        (["-params", "vec_env_wrapper:[{'cmd.Cmd': {}}]"], "cmd.Cmd"),
        (["-params", "policy:'os.system'"], "policy 'os.system'"),
        (["-params", "callback:'gymnasium.make'"], "is not a stable_baselines3.common.callbacks.BaseCallback class"),
        (["-params", "env_wrapper:'stable_baselines3.common.callbacks.CheckpointCallback'"], "gymnasium.core.Wrapper"),
        (["-params", "rollout_buffer_class:'os.system'"], "rollout_buffer_class 'os.system'"),
        (["--env-kwargs", "g:__import__('os').system('touch PWNED') or 10.0"], "--env-kwargs"),
        (["--env-kwargs", "bogus:1"], "refuses them"),
    ],
)
def test_names_and_env_kwargs_from_strings_run_nothing(here, capsys, flags, named):
    assert main([*TRAIN, "-f", "logs", *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sgpo train: error:") and named in err
    assert not (here / "PWNED").exists() and not (here / "logs").exists()


def test_a_trusted_package_is_added_by_name_only(here, capsys, monkeypatch):
    monkeypatch.delenv(TRUST_VARIABLE, raising=False)
    assert main([*TRAIN, "--trust-package", "os; touch PWNED", "-f", "logs"]) == 2
    assert "not a package name" in capsys.readouterr().err and not (here / "logs").exists()
    monkeypatch.setenv(TRUST_VARIABLE, "collections")
    with pytest.raises(ValueError, match="is not a stable_baselines3"):  # trusted to import, still checked for its kind
        check_name("callback", "collections.OrderedDict", "here")


def test_the_forms_rl_zoo3_reads_are_the_forms_checked():
    assert entry_names("a.B") == ["a.B"] and entry_names([{"a.B": {}}, "c.D"]) == ["a.B", "c.D"]
    with pytest.raises(ValueError, match="class name"):
        entry_names([3])
    assert check_name("policy", "MlpPolicy", "here") is None
    from sgpo_sb3 import KLAdaptiveLR

    assert check_name("callback", "sgpo_sb3.KLAdaptiveLR", "here") is KLAdaptiveLR


def test_a_run_config_naming_a_foreign_callback_is_refused_on_resume(here, unfinished_run, capsys):
    run = unfinished_run
    config = run / "Pendulum-v1" / "config.yml"
    text = config.read_text()
    assert "sgpo_sb3.KLAdaptiveLR" in text
    config.write_text(
        text.replace("sgpo_sb3.KLAdaptiveLR:\n          desired_kl: 0.01", "os.system:\n          command: touch PWNED")
    )
    before = sorted(p.name for p in run.rglob("*"))
    assert main(["train", "--algo", "ppo", "--env", "Pendulum-v1", "--resume", str(run), "--no-progress"]) == 2
    assert "config.yml: callback 'os.system'" in capsys.readouterr().err
    assert not (here / "PWNED").exists() and sorted(p.name for p in run.rglob("*")) == before


@pytest.mark.parametrize(
    "setting, named",
    [
        ({"rollout_buffer_class": "os.system"}, "rollout_buffer_class"),
        ({"policy_kwargs.features_extractor_class": "os.system"}, "a class cannot be set"),
        ({"policy_kwargs.optimizer_class": "torch.optim.SGD"}, "a class cannot be set"),
        ({"learning_rate": "__import__('os').system('touch PWNED')"}, "learning_rate"),
        ({"clip_range": "lambda f: 0.2"}, "clip_range"),
        ({"device": "cuda:99"}, "device"),
        ({"device": "tpu"}, "device"),
        ({"tensorboard_log": "/proc/x"}, "tensorboard_log"),
        ({"policy_kwargs": {"net_arch": [64]}}, "policy_kwargs is a string"),
        ({"n_steps": 10_000_000}, "would write"),
    ],
)
def test_study_settings_that_could_not_train_are_refused_before_any_cell(here, setting, named):
    spec = {
        "study": "bad",
        "tasks": ["Pendulum-v1"],
        "seeds": [0],
        "methods": {"genpo": {"n_timesteps": 512, "settings": setting}},
    }
    path = here / "bad.yml"
    path.write_text(yaml.safe_dump(spec))
    with pytest.raises(StudyError, match=named):
        load_study(path)
    assert main(["study", str(path), "--runs-folder", "runs", "--results-folder", "results"]) == 2
    assert not (here / "runs").exists() and not (here / "results").exists() and not (here / "PWNED").exists()


def test_rl_zoo3_schedules_stay_accepted(here):
    spec = {
        "study": "ok",
        "tasks": ["Pendulum-v1"],
        "seeds": [0],
        "methods": {"ppo": {"n_timesteps": 512, "settings": {"learning_rate": "lin_3e-4", "device": "cpu"}}},
    }
    path = here / "ok.yml"
    path.write_text(yaml.safe_dump(spec))
    assert load_study(path).cells and not os.environ.get("PWNED")


def test_base_statistics_outside_the_log_folder_are_not_unpickled_untrusted(here, capsys):
    from conftest import payload

    budgets = ["--n-timesteps", "512", "--steer-timesteps", "512", "--episodes", "1", "--no-progress"]
    assert main(["pipeline", "--env", "Pendulum-v1", *budgets, "--log-folder", "logs"]) == 0
    config = here / "logs" / "steergenpo" / "Pendulum-v1_1" / "Pendulum-v1" / "config.yml"
    assert "base_normalization: null" in config.read_text()
    foreign = here / "elsewhere" / "vecnormalize.pkl"
    foreign.parent.mkdir()
    foreign.write_bytes(payload(here / "PWNED"))
    config.write_text(config.read_text().replace("base_normalization: null", f"base_normalization: {foreign}"))
    capsys.readouterr()
    run = str(config.parent.parent)
    for command in (["eval", "--env", "Pendulum-v1", "--run", run], ["export", run, "--env", "Pendulum-v1", "-o", "c.onnx"]):
        assert main(command) == 2
        err = capsys.readouterr().err
        assert "base statistics" in err and "--trust-pickles" in err
    assert not (here / "PWNED").exists() and not (here / "c.onnx").exists()
