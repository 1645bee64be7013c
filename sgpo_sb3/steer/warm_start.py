"""Stage 2 started from stage 1: the latent PPO begins where the frozen GenPO left off.

Stock PPO on the latent MDP otherwise starts from nothing: a random critic, whose advantages are
noise for the first updates, and fresh VecNormalize statistics, so the latent actor's inputs and the
reward scale drift while it learns. The frozen GenPO already has a critic for the same observations,
discount and reward scale, and the statistics they were learnt with.
"""

import copy
import warnings

import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

from sgpo_sb3.common.flow.policies import GenPOPolicy
from sgpo_sb3.common.normalization import load_vecnormalize_statistics
from sgpo_sb3.steer.latent_mdp import LatentSteering


def find_latent_steering(env):
    """The first VecEnv wrapper in a chain that steers a frozen GenPO (its ``steering`` is a :class:`LatentSteering`:
    ``sgpo_envs.LatentSteerVecEnv``, or any wrapper built on the same piece), or None."""
    while env is not None:
        if isinstance(getattr(env, "steering", None), LatentSteering):
            return env
        env = env.venv if isinstance(env, VecEnvWrapper) else None
    return None


class LatentWarmStart(BaseCallback):
    """At the start of stage 2 (step 0 only, not on resume), start the latent PPO from the frozen GenPO.

    :param critic: the latent critic becomes a trainable copy of the GenPO value network (its layers and
        activation; the optimizer is rebuilt over the new parameters)
    :param normalization: the stage-2 VecNormalize continues the base run's observation and return
        statistics (the critic's inputs and reward scale as it learnt them)
    :param zero_mean: the latent actor's mean layer is zeroed, so mu(s) = 0: stage 2 starts exactly at
        GenPO-zero and every change is learnt
    """

    def __init__(self, critic: bool = True, normalization: bool = True, zero_mean: bool = True, verbose: int = 0):
        super().__init__(verbose)
        self.critic, self.normalization, self.zero_mean = critic, normalization, zero_mean

    def _on_training_start(self) -> None:
        if self.model.num_timesteps > 0:  # a resumed run already learnt from its start
            return
        latent_env = find_latent_steering(self.training_env)
        if latent_env is None:
            raise ValueError(
                "LatentWarmStart needs a LatentSteerVecEnv in the training env (it starts stage 2 from the frozen GenPO)"
            )
        policy = self.model.policy
        if not isinstance(policy, ActorCriticPolicy):
            raise TypeError(f"LatentWarmStart starts an actor-critic latent policy, got {type(policy).__name__}")
        if self.critic:
            base: GenPOPolicy = latent_env.steering.generator
            base_value = copy.deepcopy(base.value_net).requires_grad_(True).to(policy.device)
            policy.mlp_extractor.value_net = th.nn.Sequential(*list(base_value)[:-1])
            policy.value_net = base_value[-1]  # type: ignore[assignment]  # the GenPO's last value layer, a Linear
            optimizer_class, lr = policy.optimizer_class, self.model.lr_schedule(1.0)
            policy.optimizer = optimizer_class(policy.parameters(), lr=lr, **policy.optimizer_kwargs)  # type: ignore[call-arg]
            self._record_critic(base)
        if self.zero_mean:
            with th.no_grad():
                assert isinstance(policy.action_net, th.nn.Linear)  # a Gaussian policy's mean head
                policy.action_net.weight.zero_()
                policy.action_net.bias.zero_()
        if self.normalization:
            self._continue_base_statistics(latent_env)

    def _record_critic(self, base: GenPOPolicy) -> None:
        """Make the saved model rebuild this critic: its layer sizes go into the policy_kwargs that SB3 saves (PPO.load
        builds the policy from them, then loads the weights). SB3's MlpExtractor has one activation for actor and
        critic: if the GenPO's differs, a reloaded model's critic runs with the actor's (only a resumed training uses
        the critic; predict does not), which is said here."""
        arch = base.net_arch if isinstance(base.net_arch, dict) else {"pi": base.net_arch, "vf": base.net_arch}
        policy = self.model.policy
        assert isinstance(policy, ActorCriticPolicy)  # checked in _on_training_start
        kwargs = dict(self.model.policy_kwargs or {})
        given = kwargs.get("net_arch") or policy.net_arch
        latent_arch = dict(given) if isinstance(given, dict) else {"pi": list(given), "vf": list(given)}
        latent_arch["vf"] = list(arch.get("vf", []))
        kwargs["net_arch"] = latent_arch
        self.model.policy_kwargs = kwargs
        policy.net_arch = latent_arch
        latent_activation = policy.activation_fn
        if base.activation_fn is not latent_activation:
            warnings.warn(
                f"LatentWarmStart: the critic copied from the frozen GenPO uses {base.activation_fn.__name__}, the latent "
                "actor "
                f"{latent_activation.__name__}; a saved and reloaded model rebuilds the critic with "
                f"{latent_activation.__name__} "
                "(resumed training continues from that critic; predict is unaffected). Give the latent PPO the GenPO's "
                "activation_fn to keep them equal.",
                stacklevel=2,
            )

    def _continue_base_statistics(self, latent_env) -> None:
        source = latent_env.base_normalization
        normalizer = self.model.get_vec_normalize_env()
        if source is None or normalizer is None:
            warnings.warn(
                "LatentWarmStart(normalization=True): the base run or stage 2 has no VecNormalize; statistics not carried "
                "over",
                stacklevel=2,
            )
            return
        base = source if isinstance(source, VecNormalize) else load_vecnormalize_statistics(source)
        if normalizer.norm_obs and base.norm_obs:
            normalizer.obs_rms = copy.deepcopy(base.obs_rms)  # type: ignore[arg-type]  # SB3 declares a dict and assigns either
        if normalizer.norm_reward and base.norm_reward:
            normalizer.ret_rms = copy.deepcopy(base.ret_rms)
        # the first action is taken from an observation normalised before the statistics changed
        self.model._last_obs = normalizer.normalize_obs(normalizer.get_original_obs())

    def _on_step(self) -> bool:
        return True
