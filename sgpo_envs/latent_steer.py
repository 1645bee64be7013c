"""Stage-2 environments: the latent z of a frozen GenPO as the action space, latent penalty in the reward."""

from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium.utils import RecordConstructorArgs
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecNormalize, unwrap_vec_normalize
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from sgpo_envs.tasks.symmetry import SignedPermutation
from sgpo_sb3.common.normalization import Normalizer
from sgpo_sb3.steer.frozen_genpo import BaseSource
from sgpo_sb3.steer.latent_mdp import DEFAULT_LATENT_BOUND, DEFAULT_LATENT_PENALTY, LatentSteering
from sgpo_sb3.steer.observation_batch import Observation, stack_one


def steering_info(info: dict[str, Any], env_reward: float, action: np.ndarray, penalty: float) -> dict[str, Any]:
    """``info`` plus the env reward, the executed action and the latent penalty of one step."""
    return {**info, "env_reward": env_reward, "action": action, "latent_penalty": penalty}


def latent_symmetry(maps: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """An env's mirror maps (``symmetry()``) for its latent-action MDP: the observations' as they are, the latent
    z = (x, y) mirrored half by half by the action map, so that h(M_z z) = M_a h(z). Steering mirror images this way
    holds for a generator trained with mirror images (``sgpo_sb3.MirrorAugmentation``), which maps M_z z near M_a a."""
    action = SignedPermutation(np.asarray(maps["action_index"]), np.asarray(maps["action_sign"]))
    latent = SignedPermutation.concatenate([action, action])
    return {**maps, "action_index": latent.index, "action_sign": latent.sign}


def raw_observation(obs: VecEnvObs) -> Observation:
    """A VecEnv's observations as the latent steering takes them: an array, or a dict of arrays (not a tuple)."""
    if isinstance(obs, tuple):
        raise TypeError("the latent steering takes Box or Dict observations, not Tuple ones")
    return obs


class LatentSteerWrapper(gym.Wrapper, RecordConstructorArgs):
    """Expose the latent z of a frozen GenPO as the action space of ``env`` (one env).

    ``step(z)`` clips z to ``[-latent_bound, latent_bound]``, executes ``a = D(s, z)`` with the
    frozen policy on the current observation, and returns ``r - latent_penalty * ||z||^2``;
    ``info`` holds ``env_reward``, ``action`` and ``latent_penalty``. Observations are passed on
    unchanged (raw); the frozen policy sees them normalised with ``base_normalization``. Box observations, or a
    Dict of Box entries (the base then a MultiInputPolicy; statistics per key, as VecNormalize's ``norm_obs_keys``).

    Monitor placed inside this wrapper (as ``make_vec_env(..., wrapper_class=...)`` does) records
    env returns without the penalty; placed outside, it records the penalised reward.

    :param env: environment with a Box action space, the one the base model was trained on
    :param base: trained GenPO model, GenPOPolicy, or path of its saved zip (loaded once, frozen)
    :param latent_penalty: lambda_z
    :param latent_bound: bound of the finite latent Box
    :param base_normalization: the base run's VecNormalize statistics (object or file), if any
    :param device: torch device for the frozen policy
    :param base_sha256: SHA-256 of the saved base (``sgpo steer`` records it): a different file is refused
    """

    def __init__(
        self,
        env: gym.Env,
        base: BaseSource,
        latent_penalty: float = DEFAULT_LATENT_PENALTY,
        latent_bound: float = DEFAULT_LATENT_BOUND,
        base_normalization: VecNormalize | Normalizer | str | Path | None = None,
        device: th.device | str = "auto",
        base_sha256: str | None = None,
    ):
        # recorded by reference: a deep copy of a model is costly, and of a VecNormalize recurses through its __getattr__
        RecordConstructorArgs.__init__(
            self,
            base=base,
            latent_penalty=latent_penalty,
            latent_bound=latent_bound,
            base_normalization=base_normalization,
            device=device,
            base_sha256=base_sha256,
            _disable_deepcopy=True,
        )
        gym.Wrapper.__init__(self, env)
        self.steering = LatentSteering(base, latent_penalty, latent_bound, base_normalization, device, base_sha256)
        self.steering.check_env_spaces(env.observation_space, env.action_space)
        self.action_space = self.steering.latent_space
        self._last_obs: np.ndarray | None = None

    def symmetry(self) -> dict[str, np.ndarray]:
        """The wrapped env's mirror maps with the latent as the action (:func:`latent_symmetry`)."""
        return latent_symmetry(self.env.get_wrapper_attr("symmetry")())

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._last_obs = obs
        return obs, info

    def step(self, action: np.ndarray) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._last_obs is None:
            raise RuntimeError("call reset() before step()")
        actions, penalty = self.steering.step_inputs(stack_one(self._last_obs), action, self.steering.latent_space.shape)
        obs, reward, terminated, truncated, info = self.env.step(actions[0])
        self._last_obs = obs
        info = steering_info(info, float(reward), actions[0], float(penalty[0]))
        return obs, float(reward) - float(penalty[0]), terminated, truncated, info


class LatentSteerVecEnv(VecEnvWrapper):
    """Batched :class:`LatentSteerWrapper`: one forward of the frozen policy for all envs per step.

    Same arguments as :class:`LatentSteerWrapper`, with a VecEnv of raw (not yet normalised)
    observations; put the latent run's own VecNormalize outside this wrapper. rl-zoo3 applies it
    through the ``vec_env_wrapper`` hyper-parameter (before VecNormalize).
    """

    def __init__(
        self,
        venv: VecEnv,
        base: BaseSource,
        latent_penalty: float = DEFAULT_LATENT_PENALTY,
        latent_bound: float = DEFAULT_LATENT_BOUND,
        base_normalization: VecNormalize | Normalizer | str | Path | None = None,
        device: th.device | str = "auto",
        base_sha256: str | None = None,
    ):
        if unwrap_vec_normalize(venv) is not None:
            raise ValueError(
                "LatentSteerVecEnv needs raw observations: put VecNormalize outside it, and pass the frozen run's statistics "
                "as base_normalization"
            )
        self.steering = LatentSteering(base, latent_penalty, latent_bound, base_normalization, device, base_sha256)
        self.steering.check_env_spaces(venv.observation_space, venv.action_space)
        self.base_normalization = base_normalization  # the source, for LatentWarmStart's statistics
        super().__init__(venv, action_space=self.steering.latent_space)
        self._last_obs: Observation | None = None
        self._pending: tuple[np.ndarray, np.ndarray] | None = None

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        """The wrapped envs' methods; ``symmetry`` gives their mirror maps with the latent as the action."""
        results = self.venv.env_method(method_name, *method_args, indices=indices, **method_kwargs)
        return [latent_symmetry(maps) for maps in results] if method_name == "symmetry" else results

    def reset(self) -> VecEnvObs:
        self._last_obs = raw_observation(self.venv.reset())
        return self._last_obs

    def step_async(self, actions: np.ndarray) -> None:
        if self._last_obs is None:
            raise RuntimeError("call reset() before step()")
        env_actions, penalty = self.steering.step_inputs(self._last_obs, actions, (self.num_envs, self.steering.latent_dim))
        self._pending = (env_actions, penalty)
        self.venv.step_async(env_actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._pending is None:
            raise RuntimeError("call step_async() before step_wait()")
        obs, rewards, dones, infos = self.venv.step_wait()
        env_actions, penalty = self._pending
        self._pending = None
        self._last_obs = raw_observation(obs)  # after an auto-reset this is the new episode's first observation
        infos = [steering_info(info, float(r), a, float(p)) for info, r, a, p in zip(infos, rewards, env_actions, penalty)]
        return obs, (rewards - penalty).astype(np.float32), dones, infos
