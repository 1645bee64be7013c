"""Stage 2: latent-steering wrappers, the SteerGenPO controller and its bundle."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sgpo_envs import LatentSteerVecEnv, LatentSteerWrapper
from sgpo_sb3 import SteerGenPO


@pytest.mark.parametrize("env_id", ["Pendulum-v1", "Hopper-v5"])
def test_reward_is_env_reward_minus_penalty(bases, env_id):
    model, path = bases[env_id]
    wrapped = LatentSteerWrapper(gym.make(env_id), path, latent_penalty=0.05, latent_bound=2.0)
    reference = gym.make(env_id)
    obs, _ = wrapped.reset(seed=3)
    ref_obs, _ = reference.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(50):
        z = rng.normal(scale=1.5, size=wrapped.action_space.shape).astype(np.float32)
        clipped = np.clip(z, -2.0, 2.0)
        expected_action = model.policy.decode(th.as_tensor(ref_obs[None]), th.as_tensor(clipped[None])).detach().numpy()[0]
        obs, reward, terminated, truncated, info = wrapped.step(z)
        ref_obs, ref_reward, ref_terminated, ref_truncated, _ = reference.step(expected_action)
        np.testing.assert_allclose(info["action"], expected_action, atol=1e-6)
        np.testing.assert_allclose(obs, ref_obs, atol=1e-5)
        assert info["env_reward"] == pytest.approx(ref_reward, abs=1e-5)
        assert info["latent_penalty"] == pytest.approx(0.05 * float(np.sum(clipped.astype(np.float64) ** 2)))
        assert reward == pytest.approx(ref_reward - info["latent_penalty"], abs=1e-5)
        assert (terminated, truncated) == (ref_terminated, ref_truncated)
        if terminated or truncated:
            break


@pytest.mark.parametrize("env_id", ["Pendulum-v1", "Hopper-v5"])
def test_env_checkers_pass(bases, env_id):
    model, _ = bases[env_id]
    gym_check_env(LatentSteerWrapper(gym.make(env_id), model), skip_render_check=True)
    sb3_check_env(LatentSteerWrapper(gym.make(env_id), model), warn=False)


def test_wrapper_records_constructor_args(bases):
    _, path = bases["Pendulum-v1"]
    wrapped = LatentSteerWrapper(gym.make("Pendulum-v1"), str(path), latent_penalty=0.01)
    assert wrapped.spec is not None
    recorded = wrapped.spec.additional_wrappers[-1]
    assert recorded.name == "LatentSteerWrapper" and recorded.kwargs["latent_penalty"] == 0.01


def test_vecenv_matches_gymnasium_wrapper(bases):
    model, path = bases["Hopper-v5"]
    n = 4
    per_env = DummyVecEnv([lambda: LatentSteerWrapper(gym.make("Hopper-v5"), model, latent_penalty=0.01)] * n)
    batched = LatentSteerVecEnv(DummyVecEnv([lambda: gym.make("Hopper-v5")] * n), path, latent_penalty=0.01)
    per_env.seed(7)
    batched.seed(7)
    obs_a, obs_b = per_env.reset(), batched.reset()
    np.testing.assert_array_equal(obs_a, obs_b)
    rng = np.random.default_rng(1)
    dones_seen = 0
    for _ in range(300):
        z = rng.normal(size=(n, model.policy.latent_dim)).astype(np.float32)
        obs_a, rew_a, done_a, info_a = per_env.step(z)
        obs_b, rew_b, done_b, info_b = batched.step(z)
        # one batched forward vs n single forwards: identical up to BLAS round-off
        np.testing.assert_allclose(obs_a, obs_b, atol=1e-4)
        np.testing.assert_allclose(rew_a, rew_b, atol=1e-4)
        np.testing.assert_array_equal(done_a, done_b)
        for a, b in zip(info_a, info_b):
            np.testing.assert_allclose(a["action"], b["action"], atol=1e-5)
        dones_seen += int(done_a.sum())
    assert dones_seen > 0  # auto-resets were exercised


def test_base_normalization_is_applied(bases, tmp_path):
    model, path = bases["Pendulum-v1"]
    statistics = VecNormalize(make_vec_env("Pendulum-v1", n_envs=1))
    statistics.obs_rms.mean = np.array([0.5, -0.2, 1.0])
    statistics.obs_rms.var = np.array([0.3, 2.0, 4.0])
    statistics.save(tmp_path / "vecnormalize.pkl")
    wrapped = LatentSteerWrapper(gym.make("Pendulum-v1"), path, base_normalization=tmp_path / "vecnormalize.pkl")
    obs, _ = wrapped.reset(seed=0)
    z = np.zeros(2, dtype=np.float32)
    _, _, _, _, info = wrapped.step(z)
    normalized = statistics.normalize_obs(obs).astype(np.float32)
    expected = model.policy.decode(th.as_tensor(normalized[None]), th.zeros(1, 2)).detach().numpy()[0]
    np.testing.assert_allclose(info["action"], expected, atol=1e-6)


def test_wrapper_errors(bases, tmp_path):
    model, path = bases["Pendulum-v1"]
    with pytest.raises(ValueError, match="another observation space"):
        LatentSteerWrapper(gym.make("MountainCarContinuous-v0"), path)
    with pytest.raises(ValueError, match="another observation space"):
        LatentSteerVecEnv(make_vec_env("Hopper-v5", n_envs=1), model)
    with pytest.raises(FileNotFoundError, match="no saved GenPO model"):
        LatentSteerWrapper(gym.make("Pendulum-v1"), tmp_path / "missing.zip")
    PPO("MlpPolicy", "Pendulum-v1").save(tmp_path / "gaussian.zip")
    with pytest.raises(ValueError, match="does not hold a GenPO policy"):
        LatentSteerWrapper(gym.make("Pendulum-v1"), tmp_path / "gaussian.zip")
    wrapped = LatentSteerWrapper(gym.make("Pendulum-v1"), model)
    wrapped.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        wrapped.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(ValueError, match="NaN"):
        wrapped.step(np.array([np.nan, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="raw observations"):
        LatentSteerVecEnv(VecNormalize(make_vec_env("Pendulum-v1", n_envs=2)), model)
    batched = LatentSteerVecEnv(make_vec_env("Pendulum-v1", n_envs=2), model)
    batched.reset()
    with pytest.raises(ValueError, match="shape"):
        batched.step(np.zeros((3, 2), dtype=np.float32))


def test_controller_predict_is_decode_of_latent_mean(controller_parts):
    model, base_statistics, latent, latent_env = controller_parts
    controller = SteerGenPO(model, latent, base_normalization=base_statistics, latent_normalization=latent_env)
    obs = np.random.default_rng(0).normal(size=(16, 11)).astype(np.float32)
    actions, state = controller.predict(obs, deterministic=True)
    assert actions.shape == (16, 3) and state is None
    mean_z, _ = latent.predict(latent_env.normalize_obs(obs), deterministic=True)  # clipped to the latent Box
    expected = model.policy.decode(th.as_tensor(base_statistics.normalize_obs(obs).astype(np.float32)), th.as_tensor(mean_z))
    np.testing.assert_allclose(actions, expected.detach().numpy(), atol=1e-6)
    single, _ = controller.predict(obs[0])
    assert single.shape == (3,)
    np.testing.assert_allclose(single, actions[0], atol=1e-6)
    sampled_1, _ = controller.predict(obs, deterministic=False)
    sampled_2, _ = controller.predict(obs, deterministic=False)
    assert not np.allclose(sampled_1, sampled_2)


def test_latent_rules(controller_parts):
    model, base_statistics, latent, latent_env = controller_parts
    controller = SteerGenPO(
        model, latent, base_normalization=base_statistics, latent_normalization=latent_env, latent_rule="zero"
    )
    obs = np.random.default_rng(1).normal(size=(8, 11)).astype(np.float32)
    zero_actions, _ = controller.predict(obs)
    genpo_zero, _ = model.predict(base_statistics.normalize_obs(obs).astype(np.float32), deterministic=True)
    np.testing.assert_allclose(zero_actions, genpo_zero, atol=1e-6)
    np.testing.assert_array_equal(controller.latent(obs), 0.0)
    controller.latent_rule = "random"
    z1, z2 = controller.latent(obs), controller.latent(obs)
    assert not np.allclose(z1, z2) and np.std(z1) > 0.5
    flow = controller.base_policy.flow
    try:  # "random" draws from the generator's own latent distribution N(0, sigma^2 I)
        flow.latent_std = 0.1
        assert np.std(controller.latent(np.repeat(obs, 100, axis=0))) == pytest.approx(0.1, rel=0.05)
    finally:
        flow.latent_std = 1.0
    controller.latent_rule = "steer"
    np.testing.assert_array_equal(controller.latent(obs), controller.latent(obs))
    with pytest.raises(ValueError, match="latent_rule"):
        controller.latent_rule = "mean"


def test_warm_start_begins_stage_two_at_the_frozen_genpo(bases, tmp_path):
    """Critic = the GenPO value network, mu(s) = 0, the base's statistics; a resumed run is left alone."""
    from sgpo_sb3 import LatentWarmStart

    base_model, path = bases["Hopper-v5"]
    base_env = VecNormalize(make_vec_env("Hopper-v5", n_envs=2, seed=0))
    base_env.reset()
    for _ in range(20):  # statistics that differ from a fresh VecNormalize's
        base_env.step(np.stack([base_env.action_space.sample() for _ in range(2)]))
    base_env.save(tmp_path / "vecnormalize.pkl")
    latent_env = VecNormalize(
        LatentSteerVecEnv(make_vec_env("Hopper-v5", n_envs=2, seed=1), path, base_normalization=tmp_path / "vecnormalize.pkl")
    )
    model = PPO("MlpPolicy", latent_env, n_steps=64, batch_size=64, n_epochs=1, seed=0)

    class Probe(LatentWarmStart):
        def _on_training_start(self):
            super()._on_training_start()
            obs = th.as_tensor(self.model._last_obs)
            self.values = (self.model.policy.predict_values(obs), base_model.policy.predict_values(obs))
            self.mean = self.model.policy.get_distribution(obs).distribution.mean.detach()
            self.statistics = (latent_env.obs_rms.mean.copy(), latent_env.ret_rms.var.copy())

    probe = Probe()
    model.learn(64, callback=probe)
    th.testing.assert_close(probe.values[0], probe.values[1])
    assert th.count_nonzero(probe.mean) == 0
    np.testing.assert_array_equal(probe.statistics[0], base_env.obs_rms.mean)
    np.testing.assert_array_equal(probe.statistics[1], base_env.ret_rms.var)
    assert all(p.requires_grad for p in model.policy.parameters())
    trained = [p.clone() for p in model.policy.value_net.parameters()]
    assert not all(th.equal(a, b) for a, b in zip(trained, base_model.policy.value_net[-1].parameters()))  # the copy learns

    critic, actor_mean = model.policy.value_net, model.policy.action_net.weight.detach().clone()
    model.learn(64, callback=LatentWarmStart(), reset_num_timesteps=False)  # a resumed run: nothing is replaced
    assert model.policy.value_net is critic and th.count_nonzero(actor_mean) > 0


@pytest.mark.parametrize("penalty", [float("nan"), float("inf"), -0.1])
def test_latent_penalty_must_be_finite_and_non_negative(bases, penalty):
    with pytest.raises(ValueError, match="latent_penalty"):
        LatentSteerWrapper(gym.make("Pendulum-v1"), bases["Pendulum-v1"][1], latent_penalty=penalty)


def test_steergenpo_refuses_statistics_of_another_shape(bases):
    from sgpo_sb3.common.normalization import ObservationNormalizer

    model, _ = bases["Hopper-v5"]
    latent = PPO("MlpPolicy", LatentSteerVecEnv(make_vec_env("Hopper-v5", n_envs=1), model), n_steps=64, batch_size=64)
    wrong = ObservationNormalizer(np.zeros(5), np.ones(5), 10.0, 1e-8)
    with pytest.raises(ValueError, match="shape"):
        SteerGenPO(model, latent, base_normalization=wrong, device="cpu")
    with pytest.raises(ValueError, match="shape"):
        SteerGenPO(model, latent, latent_normalization=wrong, device="cpu")


@pytest.mark.parametrize("penalty, message", [("0.1", "latent_penalty"), (1e308, "latent_penalty"), (-1.0, "latent_penalty")])
def test_latent_penalties_that_are_not_a_bounded_number_are_refused(bases, penalty, message):
    model, _ = bases["Hopper-v5"]
    with pytest.raises(ValueError, match=message):
        LatentSteerVecEnv(make_vec_env("Hopper-v5", n_envs=1, seed=0), model, latent_penalty=penalty)


def test_step_wait_before_step_async_says_so(bases):
    model, _ = bases["Hopper-v5"]
    env = LatentSteerVecEnv(make_vec_env("Hopper-v5", n_envs=1, seed=0), model)
    env.reset()
    with pytest.raises(RuntimeError, match="step_async"):
        env.step_wait()


def test_a_frozen_base_whose_file_changed_is_refused(bases, tmp_path):
    from sgpo_sb3.common.files import file_sha256

    model, _ = bases["Hopper-v5"]
    model.save(tmp_path / "base.zip")
    recorded = file_sha256(tmp_path / "base.zip")
    LatentSteerVecEnv(make_vec_env("Hopper-v5", n_envs=1, seed=0), tmp_path / "base.zip", base_sha256=recorded)
    with pytest.raises(ValueError, match="SHA-256 differs"):
        LatentSteerVecEnv(make_vec_env("Hopper-v5", n_envs=1, seed=0), tmp_path / "base.zip", base_sha256="0" * 64)


def test_zero_rule_is_genpo_zero_on_float64_observations(bases, tmp_path):
    """HalfCheetah-like tasks return float64 observations: the controller normalises them before the cast, as
    VecNormalize did in training, so its zero rule and GenPO-zero agree to the flow's float32 round-off (casting
    first would differ by the observations' rounding, ~1e-4 after the normaliser's division)."""
    from sgpo_sb3.common.normalization import ObservationNormalizer

    model, _ = bases["Hopper-v5"]
    rng = np.random.default_rng(5)
    statistics = ObservationNormalizer(rng.normal(size=11), rng.uniform(0.5, 2.0, size=11), 10.0, 1e-8)
    latent = PPO("MlpPolicy", LatentSteerVecEnv(make_vec_env("Hopper-v5", n_envs=1), model), n_steps=64, batch_size=64)
    controller = SteerGenPO(model, latent, base_normalization=statistics, latent_rule="zero", device="cpu")
    obs = rng.normal(size=(256, 11))  # float64
    np.testing.assert_allclose(
        controller.predict(obs)[0], model.predict(statistics(obs), deterministic=True)[0], rtol=0, atol=1e-6
    )


def test_traced_deterministic_predict_equals_the_eager_path_to_round_off(controller_parts):
    """predict's deterministic rules run one traced graph (the latent actor's own parameters, the flow merged as
    DeploymentFlow): the actions of the step-by-step path (z = mu(s) or 0, then D(s, z)) to float32 round-off,
    and it follows a change of the latent actor's parameters."""
    model, base_statistics, latent, latent_env = controller_parts
    controller = SteerGenPO(model, latent, base_normalization=base_statistics, latent_normalization=latent_env)
    obs = np.random.default_rng(6).normal(size=(64, 11))  # float64, as MuJoCo gives them

    def eager(rule_obs):
        batch, _ = controller._observation_batch(rule_obs)
        z = controller._latent(batch, deterministic=True)
        return controller.base_policy.decode(controller.latent_mdp.generator_input(batch), z).numpy()

    for mode in ("steer", "zero"):
        controller.latent_rule = mode
        np.testing.assert_allclose(controller.predict(obs)[0], eager(obs), rtol=0, atol=1e-6)
        np.testing.assert_allclose(controller.predict(obs[0])[0], eager(obs[0])[0], rtol=0, atol=1e-6)
    controller.latent_rule = "steer"
    with th.no_grad():
        controller.latent_policy.action_net.bias.add_(0.5)  # in place: the traced graph shares the parameter
    try:
        np.testing.assert_allclose(controller.predict(obs)[0], eager(obs), rtol=0, atol=1e-6)
    finally:
        with th.no_grad():
            controller.latent_policy.action_net.bias.sub_(0.5)
    with pytest.raises(ValueError, match="NaN or inf"):
        controller.predict(np.full(11, np.nan))


def test_a_warm_started_run_reloads_with_its_copied_critic(bases, tmp_path):
    """The critic copied from GenPO may have other layer sizes than the latent PPO's config: the saved model
    records them, so PPO.load rebuilds the same critic (and says so when the activations differ)."""
    from sgpo_sb3 import LatentWarmStart

    _, path = bases["Hopper-v5"]  # its value network: [32, 32], Mish
    latent_env = LatentSteerVecEnv(make_vec_env("Hopper-v5", n_envs=2, seed=1), path)
    model = PPO(
        "MlpPolicy",
        latent_env,
        n_steps=64,
        batch_size=64,
        n_epochs=1,
        seed=0,
        policy_kwargs=dict(net_arch=dict(pi=[48], vf=[96, 96])),
    )
    with pytest.warns(UserWarning, match="uses Mish, the latent actor Tanh"):
        model.learn(64, callback=LatentWarmStart(normalization=False))
    model.save(tmp_path / "latent.zip")
    loaded = PPO.load(tmp_path / "latent.zip", device="cpu")
    for key, tensor in model.policy.state_dict().items():
        th.testing.assert_close(loaded.policy.state_dict()[key], tensor)
    assert loaded.policy.net_arch == dict(pi=[48], vf=[32, 32])


def test_wrapping_a_model_leaves_it_trainable(bases):
    """The latent wrappers and SteerGenPO freeze their own copy of an in-memory base, not the caller's model."""
    model, _ = bases["Pendulum-v1"]
    wrapper = LatentSteerWrapper(gym.make("Pendulum-v1"), model)
    assert all(p.requires_grad for p in model.policy.parameters())
    assert not any(p.requires_grad for p in wrapper.steering.generator.parameters())
    model.learn(64)  # still trains
