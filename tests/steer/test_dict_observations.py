"""Stage 2 on Dict observations: the latent wrappers, SteerGenPO and its bundle, per-key normalisation."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from conftest import DictPendulum
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sgpo_envs import LatentSteerVecEnv, LatentSteerWrapper
from sgpo_sb3 import GenPO, SteerGenPO
from sgpo_sb3.common.normalization import NormalizerStatistics

SMALL = dict(net_arch=dict(pi=[32, 32], vf=[32, 32]), time_net_arch=[32], time_embed_dim=16)


class RenamedKeys(gym.ObservationWrapper):
    """DictPendulum with other key names (a Dict the base model was not trained for)."""

    def __init__(self):
        super().__init__(DictPendulum())
        self.observation_space = gym.spaces.Dict(
            {"cos_sin": self.env.observation_space["angle"], "velocity": self.env.observation_space["velocity"]}
        )

    def observation(self, obs):
        return {"cos_sin": obs["angle"], "velocity": obs["velocity"]}


@pytest.fixture(scope="module")
def dict_base(tmp_path_factory):
    """A GenPO MultiInputPolicy briefly trained on DictPendulum with per-key VecNormalize ("velocity" only)."""
    env = VecNormalize(DummyVecEnv([DictPendulum] * 2), norm_obs_keys=["velocity"], norm_reward=False)
    model = GenPO("MultiInputPolicy", env, n_steps=64, batch_size=64, policy_kwargs=SMALL, seed=0)
    model.learn(256)
    folder = tmp_path_factory.mktemp("dict_base")
    model.save(folder / "base.zip")
    NormalizerStatistics.of(env).save(folder / "vecnormalize.npz")
    return model, env, folder


def test_latent_wrapper_on_a_dict_env_passes_both_checkers(dict_base):
    model, statistics, _ = dict_base
    gym_check_env(LatentSteerWrapper(DictPendulum(), model, base_normalization=statistics), skip_render_check=True)
    sb3_check_env(LatentSteerWrapper(DictPendulum(), model, base_normalization=statistics), warn=False)


def test_vecenv_matches_the_per_env_wrapper_on_dict_observations(dict_base, tmp_path):
    model, statistics, folder = dict_base
    n = 3
    per_env = DummyVecEnv([lambda: LatentSteerWrapper(DictPendulum(), model, base_normalization=statistics)] * n)
    batched = LatentSteerVecEnv(
        DummyVecEnv([DictPendulum] * n), folder / "base.zip", base_normalization=folder / "vecnormalize.npz"
    )
    per_env.seed(5)
    batched.seed(5)
    obs_a, obs_b = per_env.reset(), batched.reset()
    rng = np.random.default_rng(0)
    for _ in range(250):  # Pendulum truncates at 200 steps: auto-resets included
        z = rng.normal(size=(n, model.policy.latent_dim)).astype(np.float32)
        obs_a, rew_a, done_a, info_a = per_env.step(z)
        obs_b, rew_b, done_b, info_b = batched.step(z)
        for key in obs_a:
            np.testing.assert_allclose(
                obs_a[key], obs_b[key], atol=1e-5
            )  # one batched forward vs n single ones: BLAS round-off
        np.testing.assert_allclose(rew_a, rew_b, atol=1e-4)
        np.testing.assert_array_equal(done_a, done_b)
        for a, b in zip(info_a, info_b):
            np.testing.assert_allclose(a["action"], b["action"], atol=1e-5)
        # near the top the pendulum amplifies that round-off step after step (~1.2x a step): both go on from the
        # batched env's state, so every step compares the two wrappers from the same state
        for single, batched_env in zip(per_env.envs, batched.venv.envs):
            single.unwrapped.state = batched_env.unwrapped.state.copy()
    # the frozen policy saw the per-key normalised observation: D(s, z) equals decoding by hand
    obs = {key: value[:1] for key, value in obs_b.items()}
    z = np.zeros((1, model.policy.latent_dim), dtype=np.float32)
    with th.no_grad():
        by_hand = model.policy.decode(
            {k: th.as_tensor(v, dtype=th.float32) for k, v in statistics.normalize_obs(obs).items()}, th.as_tensor(z)
        )
    np.testing.assert_allclose(batched.steering.decode(obs, z), by_hand.numpy(), atol=1e-6)


@pytest.fixture(scope="module")
def dict_controller(dict_base):
    model, statistics, _ = dict_base
    latent_env = VecNormalize(
        LatentSteerVecEnv(DummyVecEnv([DictPendulum] * 2), model, base_normalization=statistics),
        norm_obs_keys=["angle", "velocity"],
    )
    latent = PPO(
        "MultiInputPolicy",
        latent_env,
        n_steps=64,
        batch_size=64,
        policy_kwargs=dict(net_arch=[32, 32], log_std_init=-1.0),
        seed=0,
    )
    latent.learn(128)
    return SteerGenPO(model, latent, base_normalization=statistics, latent_normalization=latent_env), latent_env


def test_steergenpo_on_dict_observations_and_its_bundle(dict_controller, dict_base, tmp_path):
    controller, latent_env = dict_controller
    model, statistics, _ = dict_base
    rng = np.random.default_rng(1)
    obs = {
        "angle": rng.uniform(-1, 1, size=(16, 2)).astype(np.float32),
        "velocity": rng.uniform(-8, 8, size=(16, 1)).astype(np.float32),
    }
    actions, _ = controller.predict(obs)
    assert actions.shape == (16, 1)
    single, _ = controller.predict({key: value[0] for key, value in obs.items()})
    np.testing.assert_allclose(single, actions[0], atol=1e-6)
    # a = D(norm_base(s), mu(norm_latent(s)))
    mean_z, _ = controller.latent_policy.predict(latent_env.normalize_obs(obs), deterministic=True)
    base_input = {k: th.as_tensor(v, dtype=th.float32) for k, v in statistics.normalize_obs(obs).items()}
    with th.no_grad():
        np.testing.assert_allclose(actions, model.policy.decode(base_input, th.as_tensor(mean_z)).numpy(), atol=1e-5)
    controller.save(tmp_path / "dict_controller.zip")
    restored = SteerGenPO.load(tmp_path / "dict_controller.zip")
    np.testing.assert_array_equal(restored.predict(obs)[0], actions)
    controller.latent_rule = "zero"
    try:
        genpo_zero, _ = model.predict(statistics.normalize_obs(obs), deterministic=True)
        np.testing.assert_allclose(controller.predict(obs)[0], genpo_zero, atol=1e-6)
    finally:
        controller.latent_rule = "steer"
    with pytest.raises(ValueError, match="observation must be a dict with keys"):
        controller.predict({"angle": obs["angle"]})
    with pytest.raises(ValueError, match="export supports flat Box observations only"):
        controller.export(tmp_path / "controller.onnx")
    assert not (tmp_path / "controller.onnx").exists()


def test_per_key_statistics_round_trip_through_npz(dict_base, tmp_path):
    _, statistics, folder = dict_base
    loaded = NormalizerStatistics.load(folder / "vecnormalize.npz")
    assert set(loaded.obs_rms) == {"velocity"}
    np.testing.assert_array_equal(loaded.obs_rms["velocity"].mean, statistics.obs_rms["velocity"].mean)
    restored = loaded.restore(DummyVecEnv([DictPendulum]))
    obs = {"angle": np.array([[0.5, 0.5]], dtype=np.float32), "velocity": np.array([[3.0]], dtype=np.float32)}
    for key in obs:
        np.testing.assert_array_equal(restored.normalize_obs(obs)[key], statistics.normalize_obs(obs)[key])


def test_dict_spaces_the_latent_steering_cannot_serve_are_refused(dict_base):
    model, _statistics, _ = dict_base
    with pytest.raises(ValueError, match="trained for another observation space"):
        LatentSteerWrapper(RenamedKeys(), model)

    class Nested(gym.ObservationWrapper):
        def __init__(self):
            super().__init__(DictPendulum())
            self.observation_space = gym.spaces.Dict(
                {
                    "angle": self.env.observation_space["angle"],
                    "inner": gym.spaces.Dict({"v": self.env.observation_space["velocity"]}),
                }
            )

    with pytest.raises(ValueError, match="nested Dict"):
        LatentSteerWrapper(Nested(), model)

    class Discrete(gym.ObservationWrapper):
        def __init__(self):
            super().__init__(DictPendulum())
            self.observation_space = gym.spaces.Dict(
                {"angle": self.env.observation_space["angle"], "velocity": gym.spaces.Discrete(3)}
            )

    with pytest.raises(ValueError, match="key 'velocity' is Discrete"):
        LatentSteerWrapper(Discrete(), model)
    flat = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]))
    with pytest.raises(ValueError, match="base_normalization holds flat statistics"):
        LatentSteerWrapper(DictPendulum(), model, base_normalization=flat)
