"""benchmarks/action_std.py reads a checkpoint's action std and settings without unpickling."""

import numpy as np
import torch as th
from conftest import load_script
from stable_baselines3 import PPO


def test_checkpoint_std_is_exp_log_std_with_the_optimisers_rate_and_the_models_settings(tmp_path):
    module = load_script("benchmarks/action_std.py")
    model = PPO(
        "MlpPolicy", "Pendulum-v1", n_steps=64, batch_size=32, n_epochs=3, ent_coef=0.02, learning_rate=2e-4, device="cpu"
    )
    with th.no_grad():
        model.policy.log_std.fill_(np.log(0.4))
    model.save(tmp_path / "rl_model_64_steps.zip")
    std, learning_rate, settings = module.checkpoint_std(tmp_path / "rl_model_64_steps.zip")
    np.testing.assert_allclose(std, [0.4], rtol=1e-6)
    assert learning_rate == 2e-4  # the optimiser's rate as saved (a KLAdaptiveLR run saves the rate it had set)
    assert settings == dict(n_steps=64, n_envs=1, batch_size=32, n_epochs=3, ent_coef=0.02)
