"""GenPOPolicy's SB3 interface, save/load, PPO integration and clear errors."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from conftest import SMALL_POLICY, DictPendulum, make_genpo, roughen
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.env_util import make_vec_env

from sgpo_sb3 import AugmentedRolloutBuffer, GenPO, GenPOPolicy
from sgpo_sb3.genpo.genpo import compression_loss


def test_predict_shapes_and_modes():
    model = make_genpo("HalfCheetah-v5")
    obs, _ = model.env.envs[0].reset(seed=0)
    action, state = model.predict(obs, deterministic=True)
    assert action.shape == (6,) and state is None
    batch = np.stack([obs] * 5)
    actions, _ = model.predict(batch, deterministic=True)
    assert actions.shape == (5, 6)
    np.testing.assert_allclose(actions[0], action, atol=1e-6)  # batched BLAS kernels differ in the last bits
    # GenPO-zero is D(s, 0); GenPO-random samples z ~ N(0, I)
    zero_decoded = model.policy.decode(th.as_tensor(batch), model.policy.sample_latent(5, deterministic=True))
    np.testing.assert_allclose(actions, zero_decoded.detach().numpy(), atol=1e-6)
    random_1, _ = model.predict(batch, deterministic=False)
    random_2, _ = model.predict(batch, deterministic=False)
    assert not np.allclose(random_1, random_2)
    assert np.all(random_1 <= 1.0) and np.all(random_1 >= -1.0)


def test_unscale_action_projects_and_clips():
    policy = make_genpo("Pendulum-v1").policy
    augmented = np.array([[3.0, 2.0], [-0.5, 0.1]], dtype=np.float32)
    np.testing.assert_allclose(policy.unscale_action(augmented), [[2.0], [-0.2]], atol=1e-6)  # bound 2
    np.testing.assert_allclose(policy.unscale_action(np.array([[5.0]])), [[2.0]])


def test_public_flow_api_shapes():
    policy = make_genpo("HalfCheetah-v5").policy
    assert policy.latent_dim == 12
    obs = th.randn(7, 17)
    z = th.randn(7, 12)
    with th.no_grad():
        augmented = policy.generate(obs, z)
        assert augmented.shape == (7, 12)
        assert policy.invert(obs, augmented).shape == (7, 12)
        assert policy.decode(obs, z).shape == (7, 6)
        assert policy.log_prob(obs, augmented).shape == (7,)
    with pytest.raises(ValueError, match=r"shape \(n, 12\)"):
        policy.generate(obs, th.randn(7, 6))


def test_save_load_keeps_kwargs_and_outputs(tmp_path):
    kwargs = dict(flow_steps=3, mixing=0.9, time_embed_dim=8, time_net_arch=[16], net_arch=dict(pi=[24], vf=[20]))
    model = make_genpo("Pendulum-v1", policy_kwargs=kwargs, compress_norm="squared", desired_kl=0.02)
    model.learn(256)
    model.save(tmp_path / "m.zip")
    loaded = GenPO.load(tmp_path / "m.zip")
    for key, value in kwargs.items():
        assert getattr(loaded.policy, key) == value
    assert loaded.policy.flow.flow_steps == 3 and loaded.compress_norm == "squared" and loaded.desired_kl == 0.02
    assert loaded.adaptive_learning_rate == model.adaptive_learning_rate
    obs = np.random.default_rng(0).normal(size=(10, 3)).astype(np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    loaded.set_env(make_vec_env("Pendulum-v1", n_envs=1))
    loaded.learn(256, reset_num_timesteps=False)  # training resumes


def test_string_alias_and_policy_class():
    env = gym.make("Pendulum-v1")
    assert isinstance(GenPO("GenPOPolicy", env, policy_kwargs=SMALL_POLICY).policy, GenPOPolicy)
    assert isinstance(GenPO(GenPOPolicy, env, policy_kwargs=SMALL_POLICY).policy, GenPOPolicy)
    with pytest.raises(ValueError, match="Policy"):
        GenPO("TransformerPolicy", env)
    with pytest.raises(AssertionError, match="NatureCNN only with images"):  # SB3's own check, as for PPO
        GenPO("CnnPolicy", env)


def test_stock_ppo_with_augmented_buffer(tmp_path):
    env = make_vec_env("Pendulum-v1", n_envs=2, seed=0)
    model = PPO(
        GenPOPolicy,
        env,
        n_steps=64,
        batch_size=32,
        rollout_buffer_class=AugmentedRolloutBuffer,
        policy_kwargs=SMALL_POLICY,
        seed=0,
    )
    model.learn(256)
    assert model.rollout_buffer.actions.shape[-1] == 2
    model.save(tmp_path / "ppo_genpo.zip")
    loaded = PPO.load(tmp_path / "ppo_genpo.zip", env=env)
    obs = env.reset()
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


def test_training_is_deterministic_under_seed():
    params = []
    for _ in range(2):
        model = make_genpo("Pendulum-v1", seed=11)
        model.learn(256)
        params.append(th.nn.utils.parameters_to_vector(model.policy.parameters()).detach())
    assert th.equal(params[0], params[1])


def test_rejects_sde_and_non_box_actions():
    with pytest.raises(ValueError, match="use_sde"):
        PPO(GenPOPolicy, "Pendulum-v1", use_sde=True, rollout_buffer_class=AugmentedRolloutBuffer)
    with pytest.raises(ValueError, match="Box action space"):
        PPO(GenPOPolicy, "CartPole-v1")
    with pytest.raises(ValueError, match="Box action space"):
        GenPO("MlpPolicy", "CartPole-v1")
    with pytest.raises(ValueError, match="not both"):
        GenPO("MlpPolicy", "Pendulum-v1", target_kl=0.02)
    with pytest.raises(ValueError, match="compress_norm"):
        GenPO("MlpPolicy", "Pendulum-v1", compress_norm="l1")


def test_rejects_non_finite_observations():
    model = make_genpo("Pendulum-v1")
    with pytest.raises(ValueError, match="NaN or inf"):
        model.predict(np.array([np.nan, 0.0, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="NaN or inf"):
        model.policy(th.tensor([[np.inf, 0.0, 0.0]]))


def test_load_with_other_env_fails_clearly(tmp_path):
    model = make_genpo("Pendulum-v1")
    model.save(tmp_path / "pendulum.zip")
    with pytest.raises(ValueError, match="spaces do not match"):
        GenPO.load(tmp_path / "pendulum.zip", env=gym.make("MountainCarContinuous-v0"))
    with pytest.raises(ValueError, match="spaces do not match"):
        GenPO.load(tmp_path / "pendulum.zip", env=gym.make("HalfCheetah-v5"))


@pytest.mark.parametrize("norm", ["l2", "squared"])
def test_compression_loss_value_and_finite_gradient_where_x_equals_y(norm):
    """E||x - y|| (or squared) on (n, 2d); a sample with x == y must not give NaN gradients (it did, via sqrt)."""
    augmented = th.tensor([[1.0, 2.0, 1.0, 2.0], [0.0, 0.0, 3.0, 4.0]], requires_grad=True)  # rows: x == y; ||x - y|| = 5
    loss = compression_loss(augmented, norm)
    assert loss.item() == pytest.approx(2.5 if norm == "l2" else 12.5)
    loss.backward()
    assert th.isfinite(augmented.grad).all() and not augmented.grad[0].any()


def test_latent_std_scales_latent_and_likelihood(tmp_path):
    """z ~ N(0, sigma^2 I): samples, rollout log-probs and the inverse's log-probs all use sigma; it survives save/load."""
    model = make_genpo("HalfCheetah-v5", policy_kwargs=dict(SMALL_POLICY, latent_std=0.25))
    policy = model.policy
    th.manual_seed(0)
    z = policy.sample_latent(20000)
    assert z.std().item() == pytest.approx(0.25, rel=0.02) and not policy.sample_latent(3, deterministic=True).any()
    obs = th.randn(500, 17)
    with th.no_grad():
        augmented, _, log_prob = policy(obs)
        _, log_prob_inverse, _ = policy.evaluate_actions(obs, augmented)
        latent = policy.invert(obs, augmented)
    expected = th.distributions.Normal(0.0, 0.25).log_prob(latent).sum(-1) - policy.flow.log_det_jacobian
    assert (log_prob - expected).abs().max().item() < 1e-3 and (log_prob_inverse - expected).abs().max().item() < 1e-3
    # the near-identity initial flow passes the latent's scale to the executable action (std ~0.7 sigma)
    actions = np.stack([model.predict(np.zeros(17, dtype=np.float32), deterministic=False)[0] for _ in range(2000)])
    assert actions.std(0).mean() == pytest.approx(0.7 * 0.25, rel=0.1)
    model.save(tmp_path / "m.zip")
    assert GenPO.load(tmp_path / "m.zip").policy.flow.latent_std == 0.25
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="latent_std"):
            make_genpo("Pendulum-v1", policy_kwargs=dict(SMALL_POLICY, latent_std=bad))


def generate_batch_sizes(model: GenPO, timesteps: int) -> list[int]:
    """Batch sizes of every policy.generate call (the compression loss's fresh samples) while training."""
    sizes, generate = [], model.policy.generate
    model.policy.generate = lambda obs, z: sizes.append(len(z)) or generate(obs, z)
    model.learn(timesteps)
    return sizes


def test_compression_sample_size_and_weight_zero():
    """compress_batch_size sets the fresh sample's size; at compress_coef 0 no fresh sample is drawn or logged."""
    model = make_genpo("Pendulum-v1", compress_batch_size=16)
    assert generate_batch_sizes(model, 256) == [16] * (2 * model.n_epochs * 2)  # 2 rollouts of 128 steps, minibatches of 64
    assert "train/compression_loss" in model.logger.name_to_value
    bigger_than_minibatch = make_genpo("Pendulum-v1", compress_batch_size=1000)
    assert set(generate_batch_sizes(bigger_than_minibatch, 128)) == {64}
    unweighted = make_genpo("Pendulum-v1", compress_coef=0.0)
    assert generate_batch_sizes(unweighted, 256) == []
    assert "train/compression_loss" not in unweighted.logger.name_to_value
    with pytest.raises(ValueError, match="compress_batch_size"):
        make_genpo("Pendulum-v1", compress_batch_size=0)


def test_predict_refuses_finite_float64_beyond_float32(trained_pendulum):
    obs = np.array([1e300, 0.0, 0.0], dtype=np.float64)
    with pytest.raises(ValueError, match="NaN or inf"):
        trained_pendulum.predict(obs, deterministic=True)


def image_env():
    from stable_baselines3.common.envs import FakeImageEnv

    return FakeImageEnv(screen_height=36, screen_width=36, n_channels=1, discrete=False)


@pytest.mark.parametrize("policy,make_env", [("MultiInputPolicy", DictPendulum), ("CnnPolicy", image_env)])
def test_dict_and_image_observations_train_save_load_predict(policy, make_env, tmp_path):
    """GenPO with Dict (CombinedExtractor) and image (NatureCNN) features: a few updates, then the
    exact-likelihood checks, save/load and identical predictions."""
    kwargs = dict(net_arch=dict(pi=[32, 32], vf=[32, 32]), time_net_arch=[32], time_embed_dim=16)
    if policy == "CnnPolicy":
        kwargs["features_extractor_kwargs"] = dict(features_dim=32)
    model = GenPO(policy, make_env(), n_steps=64, batch_size=32, n_epochs=2, policy_kwargs=kwargs, seed=0)
    expected_buffer = "AugmentedDictRolloutBuffer" if policy == "MultiInputPolicy" else "AugmentedRolloutBuffer"
    assert type(model.rollout_buffer).__name__ == expected_buffer
    model.learn(128)
    policy_net = model.policy
    # a fresh rollout's log-prob (from the latent) equals evaluate_actions' (through the inverse), and the inverse
    # of the forward map is the identity on these features
    callback = CallbackList([])
    callback.init_callback(model)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=model.n_steps)
    data = next(model.rollout_buffer.get(32))
    with th.no_grad():
        _, log_prob, _ = policy_net.evaluate_actions(data.observations, data.actions)
        assert (log_prob - data.old_log_prob).abs().max().item() < 1e-4
        z = policy_net.sample_latent(32)
        assert (policy_net.invert(data.observations, policy_net.generate(data.observations, z)) - z).abs().max().item() < 1e-5
    obs = model.env.reset()
    model.save(tmp_path / "model")
    loaded = GenPO.load(tmp_path / "model")
    assert type(loaded.policy) is type(policy_net)
    for deterministic in (True, False):
        th.manual_seed(3)
        first = model.predict(obs, deterministic=deterministic)[0]
        th.manual_seed(3)
        np.testing.assert_array_equal(loaded.predict(obs, deterministic=deterministic)[0], first)


def test_multi_input_policy_needs_a_dict_space():
    with pytest.raises(ValueError, match="MultiInputPolicy needs a Dict observation space"):
        GenPO("MultiInputPolicy", "Pendulum-v1")


def test_stock_ppo_trains_the_multi_input_policy():
    from sgpo_sb3 import AugmentedDictRolloutBuffer, MultiInputGenPOPolicy

    kwargs = dict(net_arch=dict(pi=[32], vf=[32]), time_net_arch=[32], time_embed_dim=16)
    model = PPO(
        MultiInputGenPOPolicy,
        DictPendulum(),
        n_steps=64,
        batch_size=32,
        rollout_buffer_class=AugmentedDictRolloutBuffer,
        policy_kwargs=kwargs,
        seed=0,
    )
    model.learn(128)
    action = model.predict(model.env.reset(), deterministic=True)[0]
    assert action.shape == (1, 1) and np.all(np.abs(action) <= 2.0)


def test_deterministic_predict_is_the_zero_latent_map_and_follows_the_parameters(tmp_path):
    """predict(deterministic=True) runs h(F(s, 0)) as a traced DeploymentFlow: the eager map to round-off, rebuilt
    after an update and after loading other weights."""
    model = make_genpo("Pendulum-v1", seed=3)
    roughen(model.policy, scale=0.5)
    obs = np.random.default_rng(0).normal(size=(64, 3)).astype(np.float32)

    def eager() -> np.ndarray:
        with th.no_grad():
            features = model.policy._features(th.as_tensor(obs))[0]
            action = model.policy.flow.project(model.policy.flow.generate(features, th.zeros(64, model.policy.latent_dim)))
            return model.policy.clip_action(action).numpy()

    np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], eager(), rtol=0, atol=1e-5)
    before = model.predict(obs, deterministic=True)[0]
    model.learn(128)
    after = model.predict(obs, deterministic=True)[0]
    assert np.abs(before).max() < 2.0 and not np.allclose(before, after)  # inside the bounds, and moved
    np.testing.assert_allclose(after, eager(), rtol=0, atol=1e-5)
    other = make_genpo("Pendulum-v1", seed=4)
    model.policy.load_state_dict(other.policy.state_dict())
    np.testing.assert_allclose(
        model.predict(obs, deterministic=True)[0], other.predict(obs, deterministic=True)[0], rtol=0, atol=1e-6
    )
