import importlib.util
import os
import pickle
from pathlib import Path
from types import ModuleType

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sgpo_envs import LatentSteerVecEnv
from sgpo_sb3 import GenPO


def load_script(relative_path: str) -> ModuleType:
    """A script of the repository (``benchmarks/...``, ``scripts/...``), which is not a package, as a module."""
    path = Path(__file__).parents[1] / relative_path
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def pytest_configure(config) -> None:
    """One torch thread per test process, and in the commands tests start: the tiers run on pytest-xdist workers
    (one per core), and torch's default of a thread per core in each of them oversubscribes the cores."""
    th.set_num_threads(1)
    for variable in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[variable] = "1"


SMALL_POLICY = dict(net_arch=dict(pi=[32, 32], vf=[32, 32]), time_net_arch=[32], time_embed_dim=16)


def make_genpo(env_id: str = "Pendulum-v1", seed: int = 0, **kwargs) -> GenPO:
    kwargs.setdefault("policy_kwargs", SMALL_POLICY)
    kwargs.setdefault("n_steps", 128)
    kwargs.setdefault("batch_size", 64)
    return GenPO("MlpPolicy", gym.make(env_id), seed=seed, **kwargs)


def roughen(policy, scale: float = 3.0, seed: int = 0) -> None:
    """Make the flow strongly non-linear (far from the near-identity initialisation)."""
    generator = th.Generator().manual_seed(seed)
    with th.no_grad():
        for parameter in policy.flow.parameters():
            parameter.add_(
                scale * th.randn(parameter.shape, generator=generator, dtype=parameter.dtype) / np.sqrt(parameter.shape[-1])
            )


@pytest.fixture(scope="session")
def trained_pendulum() -> GenPO:
    """GenPO briefly trained on Pendulum (a few updates)."""
    model = make_genpo("Pendulum-v1", seed=1)
    model.learn(1024)
    return model


@pytest.fixture(scope="session")
def trained_cheetah() -> GenPO:
    """GenPO briefly trained on HalfCheetah-v5 (d = 6)."""
    model = make_genpo("HalfCheetah-v5", seed=2)
    model.learn(512)
    return model


class Payload:
    """A pickle that creates ``sentinel`` when it is unpickled (a stand-in for arbitrary code)."""

    def __init__(self, sentinel):
        self.sentinel = str(sentinel)

    def __reduce__(self):
        return (open, (self.sentinel, "w"))


def payload(sentinel) -> bytes:
    return pickle.dumps(Payload(sentinel))


@pytest.fixture
def unfinished_run(tmp_path) -> Path:
    """A PPO run on Pendulum trained to 2048 steps with its 2048-step checkpoint and final model removed: a run killed
    after its 1024-step checkpoint, which ``sgpo train --resume`` continues."""
    from sgpo_sb3.cli import main

    logs = tmp_path / "unfinished"
    train = ["train", "--algo", "ppo", "--env", "Pendulum-v1", "--no-progress", "--eval-freq", "-1", "-n", "2048"]
    assert main([*train, "--save-freq", "1024", "-f", str(logs)]) == 0
    run = logs / "ppo" / "Pendulum-v1_1"
    for done in [run / "Pendulum-v1.zip", *run.glob("rl_model*_2048_steps*")]:
        done.unlink()
    return run


# stage 2 (tests/steer): briefly trained GenPO bases and a steered controller's parts
@pytest.fixture(scope="module")
def bases(tmp_path_factory):
    """Briefly trained GenPO models (and saved zips) for a classic-control and a MuJoCo env."""
    folder = tmp_path_factory.mktemp("bases")
    models = {}
    for env_id in ("Pendulum-v1", "Hopper-v5"):
        model = make_genpo(env_id, seed=0)
        model.learn(256)
        model.save(folder / f"{env_id}.zip")
        models[env_id] = (model, folder / f"{env_id}.zip")
    return models


@pytest.fixture(scope="module")
def controller_parts(bases):
    """A base, a (briefly trained) latent PPO with its own VecNormalize, and the base statistics."""
    model, _ = bases["Hopper-v5"]
    base_statistics = VecNormalize(make_vec_env("Hopper-v5", n_envs=1, seed=0))
    base_statistics.obs_rms.mean = np.linspace(-0.5, 0.5, 11)
    base_statistics.obs_rms.var = np.linspace(0.5, 2.0, 11)
    latent_env = VecNormalize(
        LatentSteerVecEnv(make_vec_env("Hopper-v5", n_envs=2, seed=0), model, base_normalization=base_statistics)
    )
    latent = PPO(
        "MlpPolicy",
        latent_env,
        n_steps=64,
        batch_size=64,
        policy_kwargs=dict(log_std_init=np.log(0.3), net_arch=[32, 32]),
        seed=0,
    )
    latent.learn(256)
    return model, base_statistics, latent, latent_env


class DictPendulum(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Pendulum with a Dict observation: {"angle": (cos, sin), "velocity": (theta_dot,)}."""

    def __init__(self, env: gym.Env | None = None):
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env if env is not None else gym.make("Pendulum-v1"))
        self.observation_space = gym.spaces.Dict(
            {"angle": gym.spaces.Box(-1.0, 1.0, (2,), np.float32), "velocity": gym.spaces.Box(-8.0, 8.0, (1,), np.float32)}
        )

    def observation(self, obs):
        return {"angle": obs[:2], "velocity": obs[2:]}
