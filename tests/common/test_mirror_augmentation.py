"""MirrorAugmentation: the update sees each rollout sample and its mirror image, with PPO and with GenPO, under
VecNormalize; bad set-ups are refused by name."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import SMALL_POLICY
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import sgpo_envs  # noqa: F401
from sgpo_sb3 import GenPO, MirrorAugmentation

H1 = "sgpo_envs/Velocity-Flat-H1-v0"


class BufferSnapshot(BaseCallback):
    """Copies the rollout buffer at each rollout's end (after MirrorAugmentation in a CallbackList)."""

    def __init__(self):
        super().__init__()
        self.snapshots: list[dict[str, np.ndarray]] = []

    def _on_rollout_end(self) -> None:
        buffer = self.model.rollout_buffer
        names = ("observations", "actions", "advantages", "returns", "values", "log_probs")
        normalizer = self.model.get_vec_normalize_env()
        scale = np.sqrt(normalizer.obs_rms.var + normalizer.epsilon)  # the statistics the mirror images were made with
        self.snapshots.append(
            {name: getattr(buffer, name).copy() for name in names}
            | {"n_envs": buffer.n_envs, "scale": scale, "mean": normalizer.obs_rms.mean.copy()}
        )

    def _on_step(self) -> bool:
        return True


def raw_observations(data: dict[str, np.ndarray]) -> np.ndarray:
    return data["observations"] * data["scale"] + data["mean"]


@pytest.mark.parametrize("algo", [PPO, GenPO])
def test_each_sample_is_joined_by_its_mirror_image(algo):
    venv = VecNormalize(make_vec_env(H1, n_envs=2, seed=0), clip_obs=1e6)  # clipped values cannot be un-normalised
    kwargs = dict(policy_kwargs=SMALL_POLICY) if algo is GenPO else {}
    model = algo("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0, **kwargs)
    mirror, snapshot = MirrorAugmentation(), BufferSnapshot()
    model.learn(64, callback=CallbackList([mirror, snapshot]))  # two rollouts: the buffer is restored in between
    maps = venv.env_method("symmetry", indices=[0])[0]
    assert len(snapshot.snapshots) == 2
    for data in snapshot.snapshots:
        assert data["n_envs"] == 4 and data["observations"].shape[:2] == (16, 4)
        raw = raw_observations(data)
        original, mirrored = raw[:, :2], raw[:, 2:]
        mirrored_raw = original[..., maps["observation_index"]] * maps["observation_sign"]
        np.testing.assert_allclose(mirrored, mirrored_raw, atol=1e-4)
        d = len(maps["action_index"])
        actions = data["actions"]
        assert actions.shape[-1] == (2 * d if algo is GenPO else d)
        for half in range(actions.shape[-1] // d):
            part = actions[..., half * d : (half + 1) * d]
            np.testing.assert_array_equal(part[:, 2:], part[:, :2][..., maps["action_index"]] * maps["action_sign"])
        for name in ("advantages", "returns", "values", "log_probs"):
            np.testing.assert_array_equal(data[name][:, 2:], data[name][:, :2])
    assert model.rollout_buffer.n_envs == 2  # after training, the buffer has the env's size again
    # a turn left in the command becomes a turn right in the mirror image
    command = model.env.envs[0].unwrapped.observation_slices["velocity_command"]
    first = snapshot.snapshots[0]
    raw = raw_observations(first)
    np.testing.assert_allclose(raw[:, 2:, command][..., 2], -raw[:, :2, command][..., 2], atol=1e-4)


class NoMirror(gym.Env):
    observation_space = spaces.Box(-1, 1, (3,))
    action_space = spaces.Box(-1, 1, (2,))

    def __init__(self, maps=None):
        self.maps = maps

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(3, dtype=np.float32), {}

    def step(self, action):
        return np.zeros(3, dtype=np.float32), 0.0, False, False, {}


class BadMirror(NoMirror):
    def symmetry(self):
        return self.maps


@pytest.mark.parametrize(
    "env, message",
    [
        (NoMirror(), "has no symmetry\\(\\) method"),
        (BadMirror({"observation_index": [0, 1, 2]}), "lacks"),
        (
            BadMirror(dict(observation_index=[0, 1], observation_sign=[1, 1], action_index=[1, 0], action_sign=[1, 1])),
            "observation mirror must be a permutation of 3",
        ),
        (
            BadMirror(dict(observation_index=[2, 1, 0], observation_sign=[1, 1, 1], action_index=[1, 0], action_sign=[1, 0])),
            "action mirror signs",
        ),
    ],
)
def test_bad_mirror_maps_are_refused_by_name(env, message):
    model = PPO("MlpPolicy", env, n_steps=8, batch_size=8)
    with pytest.raises(ValueError, match=message):
        model.learn(8, callback=MirrorAugmentation())


def test_stage_two_mirrors_the_latent_half_by_half(tmp_path):
    from sgpo_envs import LatentSteerVecEnv, LatentSteerWrapper

    base = GenPO("MlpPolicy", make_vec_env(H1, n_envs=1, seed=0), n_steps=16, batch_size=16, policy_kwargs=SMALL_POLICY)
    base.save(tmp_path / "base.zip")
    venv = LatentSteerVecEnv(make_vec_env(H1, n_envs=2, seed=0), tmp_path / "base.zip")
    env_maps = venv.venv.env_method("symmetry", indices=[0])[0]
    maps = venv.env_method("symmetry", indices=[0])[0]
    d = len(env_maps["action_index"])
    np.testing.assert_array_equal(maps["observation_index"], env_maps["observation_index"])
    assert maps["action_index"].tolist() == [*env_maps["action_index"], *(env_maps["action_index"] + d)]
    one = LatentSteerWrapper(gym.make(H1), tmp_path / "base.zip").symmetry()
    assert all(np.array_equal(one[key], maps[key]) for key in maps)
    z = np.random.default_rng(0).standard_normal(2 * d)
    mirrored = z[maps["action_index"]] * maps["action_sign"]
    project = lambda latent: 0.5 * (latent[:d] + latent[d:])  # noqa: E731
    np.testing.assert_allclose(project(mirrored), project(z)[env_maps["action_index"]] * env_maps["action_sign"])
    model = PPO("MlpPolicy", VecNormalize(venv, clip_obs=1e6), n_steps=16, batch_size=32, n_epochs=1, seed=0)
    snapshot = BufferSnapshot()
    model.learn(32, callback=CallbackList([MirrorAugmentation(), snapshot]))
    actions = snapshot.snapshots[0]["actions"]
    np.testing.assert_array_equal(actions[:, 2:], actions[:, :2][..., maps["action_index"]] * maps["action_sign"])


@pytest.mark.parametrize("larger_minibatches, sizes", [(False, [32, 32]), (True, [64])])
def test_the_mirror_images_make_more_minibatches_or_larger_ones(larger_minibatches, sizes):
    """One epoch over 2 envs x 16 steps and their mirror images, batch_size 32: two minibatches of 32 (the default) or,
    as rsl_rl, one of 64; batch_size is the model's own again after the update."""
    model = PPO("MlpPolicy", make_vec_env(H1, n_envs=2, seed=0), n_steps=16, batch_size=32, n_epochs=1, seed=0)
    seen, evaluate = [], model.policy.evaluate_actions

    def counting(obs, actions):
        seen.append(len(obs))
        return evaluate(obs, actions)

    model.policy.evaluate_actions = counting
    model.learn(32, callback=MirrorAugmentation(larger_minibatches=larger_minibatches))
    assert seen == sizes and model.batch_size == 32


def test_larger_minibatches_need_ppo_s_minibatches():
    from stable_baselines3 import A2C

    with pytest.raises(ValueError, match="needs PPO's minibatches"):
        A2C("MlpPolicy", make_vec_env(H1, n_envs=1, seed=0), n_steps=8).learn(8, callback=MirrorAugmentation(True))
