"""Exported controllers (ONNX, TorchScript) equal predict(deterministic=True); what cannot be exported is refused."""

import copy
import json
import runpy
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch as th
from conftest import make_genpo, roughen
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sgpo_envs import LatentSteerVecEnv
from sgpo_sb3 import GenPO, SteerGenPO
from sgpo_sb3.cli import main
from sgpo_sb3.common.export import export_genpo
from sgpo_sb3.common.normalization import ObservationNormalizer

TASKS = ["Hopper-v5", "sgpo_envs/Velocity-Flat-H1-v0"]  # a Box task and a robot task


def statistics(env_id: str) -> ObservationNormalizer:
    """Observation statistics far from (0, 1), from random play."""
    env = VecNormalize(make_vec_env(env_id, n_envs=2, seed=0))
    env.reset()
    for _ in range(30):
        env.step(np.stack([env.action_space.sample() for _ in range(2)]))
    return ObservationNormalizer.from_vecnormalize(env)


@pytest.fixture(scope="module", params=TASKS)
def steered(request):
    env_id = request.param
    base = make_genpo(env_id, seed=0)
    roughen(base.policy, scale=1.0)
    base_statistics = statistics(env_id)
    latent_env = VecNormalize(
        LatentSteerVecEnv(make_vec_env(env_id, n_envs=2, seed=1), base, base_normalization=base_statistics)
    )
    latent = PPO("MlpPolicy", latent_env, n_steps=32, batch_size=32, n_epochs=1, seed=0)
    latent.learn(64)
    observations = np.random.default_rng(0).normal(scale=2.0, size=(1000, *base.observation_space.shape)).astype(np.float32)
    return env_id, base, base_statistics, latent, latent_env, observations


def run_exported(path, observations: np.ndarray) -> np.ndarray:
    if str(path).endswith(".onnx"):
        return ort.InferenceSession(str(path)).run(None, {"observation": observations})[0]
    return th.jit.load(str(path))(th.as_tensor(observations)).numpy()


@pytest.mark.parametrize("format, suffix", [("onnx", "onnx"), ("torchscript", "pt")])
@pytest.mark.parametrize("normalized", [True, False])
def test_steergenpo_export_equals_predict(steered, tmp_path, format, suffix, normalized):
    _env_id, base, base_statistics, latent, latent_env, observations = steered
    controller = SteerGenPO(
        base, latent, base_statistics if normalized else None, latent_env if normalized else None, device="cpu"
    )
    path = controller.export(tmp_path / f"steer.{suffix}", format)
    assert np.max(np.abs(run_exported(path, observations) - controller.predict(observations)[0])) <= 1e-5
    one = run_exported(path, observations[:1])  # the batch dimension is dynamic
    assert one.shape == (1, *base.action_space.shape)


@pytest.mark.parametrize("format, suffix", [("onnx", "onnx"), ("torchscript", "pt")])
@pytest.mark.parametrize("normalized", [True, False])
def test_genpo_zero_export_equals_predict(steered, tmp_path, format, suffix, normalized):
    _env_id, base, base_statistics, _, _, observations = steered
    normalizer = base_statistics if normalized else None
    path = export_genpo(base, tmp_path / f"zero.{suffix}", format, normalizer)
    inputs = observations if normalizer is None else normalizer(observations)
    expected = base.predict(inputs, deterministic=True)[0]
    assert np.max(np.abs(run_exported(path, observations) - expected)) <= 1e-5


def test_onnx_export_writes_mish_in_its_exp_form(steered, tmp_path):
    """Mish goes to the ONNX file as x n / (n + 2) (MishExpForm; tests/common/test_flow_numerics.py checks the form
    against ATen's Mish from -1e30 to 1e30): no Mish or Softplus node, and the controller in memory keeps its own."""
    _env_id, base, _, latent, _, _ = steered
    controller = SteerGenPO(base, latent, device="cpu")
    graph = onnx.load(str(controller.export(tmp_path / "steer.onnx"))).graph
    operators = {node.op_type for node in graph.node}
    assert "Exp" in operators and not operators & {"Mish", "Softplus"}
    assert any(isinstance(module, th.nn.Mish) for module in controller.deployed_controller("steer").modules())


def test_onnx_file_carries_its_metadata_and_is_never_overwritten(steered, tmp_path):
    _env_id, base, base_statistics, latent, latent_env, _ = steered
    controller = SteerGenPO(base, latent, base_statistics, latent_env, device="cpu")
    path = controller.export(tmp_path / "steer.onnx")
    metadata = {prop.key: prop.value for prop in onnx.load(str(path)).metadata_props}
    assert metadata["latent_rule"] == "steer" and json.loads(metadata["observation_shape"]) == list(
        base.observation_space.shape
    )
    assert json.loads(metadata["action_low"]) == base.action_space.low.tolist()
    before = path.read_bytes()
    with pytest.raises(FileExistsError):
        controller.export(path)
    assert path.read_bytes() == before


def test_a_controller_with_nan_weights_is_not_exported(steered, tmp_path):
    from sgpo_sb3.common.export import export_genpo

    _, base, _, _, _, _ = steered
    broken = copy.deepcopy(base.policy)
    with th.no_grad():
        next(broken.flow.parameters()).fill_(float("nan"))
    with pytest.raises(ValueError, match="NaN or inf"):
        export_genpo(broken, tmp_path / "nan.onnx")
    assert not (tmp_path / "nan.onnx").exists()


def test_dict_observations_are_refused_before_writing(tmp_path):
    from sgpo_sb3.common.export import check_exportable

    with pytest.raises(ValueError, match="flat Box"):
        check_exportable(gym.spaces.Dict({"a": gym.spaces.Box(-1, 1, (2,))}))
    assert not list(tmp_path.iterdir())


def test_export_command_takes_bundles_and_model_zips(steered, tmp_path, capsys):
    _env_id, base, base_statistics, latent, latent_env, observations = steered
    controller = SteerGenPO(base, latent, base_statistics, latent_env, device="cpu")
    controller.save(tmp_path / "bundle.zip")
    assert main(["export", str(tmp_path / "bundle.zip"), "-o", str(tmp_path / "bundle.onnx")]) == 0
    assert np.max(np.abs(run_exported(tmp_path / "bundle.onnx", observations) - controller.predict(observations)[0])) <= 1e-5
    base.save(tmp_path / "genpo.zip")  # an SB3 zip (pickled entries): exported only with --trust-pickles
    assert main(["export", str(tmp_path / "genpo.zip"), "--format", "torchscript", "-o", str(tmp_path / "zero.pt")]) == 2
    assert "--trust-pickles" in capsys.readouterr().err and not (tmp_path / "zero.pt").exists()
    assert (
        main(
            [
                "export",
                str(tmp_path / "genpo.zip"),
                "--format",
                "torchscript",
                "-o",
                str(tmp_path / "zero.pt"),
                "--trust-pickles",
            ]
        )
        == 0
    )
    loaded = GenPO.load(tmp_path / "genpo.zip", device="cpu")
    assert (
        np.max(np.abs(run_exported(tmp_path / "zero.pt", observations) - loaded.predict(observations, deterministic=True)[0]))
        <= 1e-5
    )
    assert main(["export", str(tmp_path / "bundle.zip"), "-o", str(tmp_path / "bundle.onnx")]) == 2  # exists: refused
    assert "never overwrites" in capsys.readouterr().err


EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "run_onnx_hopper.py"


def test_torch_free_example_runs_an_exported_controller(tmp_path):
    base = make_genpo("Hopper-v5", seed=0)
    path = export_genpo(base, tmp_path / "hopper.onnx")
    probe = (
        "import runpy, sys; sys.argv = ['example', sys.argv[1], '--episodes', '2']; runpy.run_path("
        f"{str(EXAMPLE)!r}, run_name='__main__'); "
        "loaded = [m for m in ('torch', 'stable_baselines3', 'gymnasium') if m in sys.modules]; assert not loaded, loaded"
    )
    done = subprocess.run([sys.executable, "-c", probe, str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("episode") == 2 and "return" in done.stdout


def test_example_observation_and_health_match_gymnasium():
    example = runpy.run_path(str(EXAMPLE))
    env = gym.make("Hopper-v5").unwrapped
    env.reset(seed=0)
    for _ in range(40):
        env.step(env.action_space.sample())
        np.testing.assert_array_equal(example["observation"](env.data), env._get_obs().astype(np.float32))
        assert example["healthy"](env.data) == env.is_healthy
    env.close()
