"""The frozen GenPO generator D(s, z) and the latent-action MDP built on it (stage 2)."""

import copy
from pathlib import Path

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.utils import get_device
from stable_baselines3.common.vec_env import VecNormalize

from sgpo_sb3.common.files import file_sha256
from sgpo_sb3.common.flow.policies import GenPOPolicy
from sgpo_sb3.common.normalization import Normalizer, ObservationNormalizer, check_normalizer_fits, normalize_observation

BaseSource = BaseAlgorithm | GenPOPolicy | str | Path
DEFAULT_LATENT_PENALTY = 0.001  # lambda_z, the paper's benchmarks (G1: 0.03)
DEFAULT_LATENT_BOUND = 3.0  # three prior standard deviations (the paper states no bound)
MAX_LATENT_PENALTY = 1e6  # lambda_z above this makes the penalty, not the task, the whole reward
MAX_LATENT_BOUND = 1e3


def zip_path(path: str | Path) -> Path:
    """``path``, or ``path.zip`` when only that exists (SB3's convention for saved models)."""
    path = Path(path)
    return path.with_suffix(".zip") if not path.is_file() and path.with_suffix(".zip").is_file() else path


def load_frozen_genpo(base: BaseSource, device: th.device | str = "auto", sha256: str | None = None) -> GenPOPolicy:
    """A GenPOPolicy in eval mode with gradients off, from a model, a policy or a saved model zip.

    A zip saved by GenPO or by PPO(GenPOPolicy) is read once; only its policy is rebuilt. A model or policy given
    in memory is copied: freezing it must not switch off the gradients of a model its owner still trains.
    ``sha256``: the file's recorded hash; a file that does not match is refused before it is read.
    """
    if isinstance(base, BaseAlgorithm):
        policy = copy.deepcopy(base.policy)
    elif isinstance(base, (str, Path)):
        path = zip_path(base)
        if not path.is_file():
            raise FileNotFoundError(f"no saved GenPO model at {base}")
        if sha256 is not None and file_sha256(path) != sha256:
            raise ValueError(
                f"{path} is not the frozen GenPO this run recorded (its SHA-256 differs from {sha256}); nothing was loaded"
            )
        data, params, _ = load_from_zip_file(path, device=get_device(device))
        policy_class = data.get("policy_class") if data else None
        if data is None or not (isinstance(policy_class, type) and issubclass(policy_class, GenPOPolicy)):
            raise ValueError(f"{path} does not hold a GenPO policy (policy class: {policy_class})")
        policy = policy_class(data["observation_space"], data["action_space"], lambda _: 0.0, **data.get("policy_kwargs", {}))
        policy.load_state_dict(params["policy"])  # type: ignore[arg-type]  # SB3 types its params as tensors; they are state dicts
    else:
        policy = copy.deepcopy(base) if isinstance(base, GenPOPolicy) else base
    if not isinstance(policy, GenPOPolicy):
        raise TypeError(
            f"base must be a GenPO model, a GenPOPolicy or the path of a saved GenPO model, got {type(policy).__name__}"
        )
    policy = policy.to(get_device(device))
    policy.set_training_mode(False)
    policy.requires_grad_(False)
    return policy


def _number(value) -> bool:
    return (
        isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool) and bool(np.isfinite(value))
    )


def check_same_space(expected: spaces.Space, actual: spaces.Space, what: str) -> None:
    """Raise a ValueError if two spaces differ: Box in shape or bounds, Dict (of Boxes) in keys or any key's Box."""
    if isinstance(expected, spaces.Dict) or isinstance(actual, spaces.Dict):
        check_dict_of_boxes(actual, what)
        if (
            not isinstance(expected, spaces.Dict)
            or not isinstance(actual, spaces.Dict)
            or set(expected.spaces) != set(actual.spaces)
        ):
            raise ValueError(
                f"the frozen GenPO model was trained for another {what} space: model has {expected}, env has {actual}"
            )
        for key, space in expected.spaces.items():
            check_same_space(space, actual.spaces[key], f"{what}[{key!r}]")
        return
    same = (
        isinstance(expected, spaces.Box)
        and isinstance(actual, spaces.Box)
        and expected.shape == actual.shape
        and np.allclose(expected.low, actual.low)
        and np.allclose(expected.high, actual.high)
    )
    if not same:
        raise ValueError(
            f"the frozen GenPO model was trained for another {what} space: model has {expected}, env has {actual}"
        )


def check_dict_of_boxes(space: spaces.Space, what: str) -> None:
    """A Dict observation space for stage 2 must be one level of Box entries."""
    if not isinstance(space, spaces.Dict):
        return
    for key, entry in space.spaces.items():
        if isinstance(entry, spaces.Dict):
            raise ValueError(
                f"nested Dict {what} spaces are not supported (key {key!r} holds a Dict); flatten it to one level of Box "
                "entries"
            )
        if not isinstance(entry, spaces.Box):
            raise ValueError(f"{what} key {key!r} is {entry}; the latent steering needs Box entries")


Observation = np.ndarray | dict[str, np.ndarray]


def stack_one(obs: Observation) -> Observation:
    """One observation as a batch of one: (*shape) -> (1, *shape), per key for Dict observations."""
    if isinstance(obs, dict):
        return {key: np.asarray(value)[None] for key, value in obs.items()}
    return np.asarray(obs)[None]


def space_shape(space: spaces.Space) -> tuple[int, ...]:
    """The shape of one element of a space with one (Box, Discrete, ...); a TypeError for one without (Dict)."""
    if space.shape is None:
        raise TypeError(f"{space} has no one shape (its observations are not one array)")
    return space.shape


def reshape_batch(obs: Observation, n: int, space: spaces.Space) -> Observation:
    """(n * ..., ) observations as (n, *shape) for the space (per key for Dict)."""
    if isinstance(space, spaces.Dict):
        if not isinstance(obs, dict):
            raise TypeError(f"Dict observations come as a dict of arrays, got {type(obs).__name__}")
        return {key: np.asarray(obs[key]).reshape(n, *space_shape(entry)) for key, entry in space.spaces.items()}
    return np.asarray(obs).reshape(n, *space_shape(space))


def observation_tensor(obs: Observation, device: th.device) -> th.Tensor | dict[str, th.Tensor]:
    """Normalised observations as the policy's input: float arrays as float32 tensors, others as they are (images)."""

    def tensor(value: np.ndarray) -> th.Tensor:
        value = np.asarray(value)
        return th.as_tensor(value.astype(np.float32) if np.issubdtype(value.dtype, np.floating) else value, device=device)

    return {key: tensor(value) for key, value in obs.items()} if isinstance(obs, dict) else tensor(obs)


class LatentSteering:
    """The latent-action MDP of a frozen GenPO: z -> a = D(s, clip(z)), reward r - lambda_z ||clip(z)||^2.

    Shared by :class:`~sgpo_envs.LatentSteerWrapper` (one env) and
    :class:`~sgpo_envs.LatentSteerVecEnv` (all envs in one forward pass).

    :param base: trained GenPO model, GenPOPolicy, or path of a saved model
    :param latent_penalty: lambda_z (paper: 0.001; G1: 0.03)
    :param latent_bound: z is clipped to [-latent_bound, latent_bound]^(2d)
    :param base_normalization: the base run's VecNormalize (or its ``vecnormalize.pkl``), if it
        was trained with observation normalisation
    :param device: torch device of the frozen policy
    :param base_sha256: the saved base's SHA-256, if recorded: a different file is refused
    """

    def __init__(
        self,
        base: BaseSource,
        latent_penalty: float = DEFAULT_LATENT_PENALTY,
        latent_bound: float = DEFAULT_LATENT_BOUND,
        base_normalization: VecNormalize | Normalizer | str | Path | None = None,
        device: th.device | str = "auto",
        base_sha256: str | None = None,
    ):
        if not _number(latent_penalty) or not 0 <= latent_penalty <= MAX_LATENT_PENALTY:
            raise ValueError(f"latent_penalty must be a number in [0, {MAX_LATENT_PENALTY:g}], got {latent_penalty!r}")
        if not _number(latent_bound) or not 0 < latent_bound <= MAX_LATENT_BOUND:
            raise ValueError(f"latent_bound must be a number in (0, {MAX_LATENT_BOUND:g}], got {latent_bound!r}")
        self.policy = load_frozen_genpo(base, device, base_sha256)
        self.latent_penalty = float(latent_penalty)
        self.latent_bound = float(latent_bound)
        self.normalizer = ObservationNormalizer.from_vecnormalize(base_normalization)
        self.latent_dim = self.policy.latent_dim
        self.latent_space = spaces.Box(-self.latent_bound, self.latent_bound, shape=(self.latent_dim,), dtype=np.float32)

    def check_env_spaces(self, observation_space: spaces.Space, action_space: spaces.Space) -> None:
        check_same_space(self.policy.observation_space, observation_space, "observation")
        check_same_space(self.policy.action_space, action_space, "action")
        check_normalizer_fits(self.normalizer, observation_space, "base_normalization")

    def clip_latent(self, z: np.ndarray, expected_shape: tuple[int, ...]) -> np.ndarray:
        """Validate latents of ``expected_shape`` ((2d,) or (n, 2d)) and clip them to the bound: -> (n, 2d)."""
        z = np.asarray(z, dtype=np.float32)
        if z.shape != expected_shape:
            raise ValueError(f"latent action must have shape {expected_shape}, got {z.shape}")
        if not np.all(np.isfinite(z)):
            raise ValueError("latent action contains NaN or inf")
        return np.clip(z, -self.latent_bound, self.latent_bound).reshape(-1, self.latent_dim)

    def generator_input(self, obs: Observation) -> th.Tensor | dict[str, th.Tensor]:
        """Raw observations (n, *obs_shape), or a dict of them -> the frozen policy's (normalised) input."""
        return observation_tensor(normalize_observation(self.normalizer, obs), self.policy.device)

    @th.no_grad()
    def decode(self, obs: Observation, z: np.ndarray) -> np.ndarray:
        """Executable actions D(s, z) for raw observations: (n, *obs_shape), (n, 2d) -> (n, d)."""
        latent = th.as_tensor(z, device=self.policy.device, dtype=self.policy.flow.velocity_input.weight.dtype)
        return self.policy.decode(self.generator_input(obs), latent).cpu().numpy().astype(np.float32)

    def step_inputs(self, obs: Observation, z: np.ndarray, expected_shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Env actions D(s, clip(z)) (n, d) and penalties lambda_z ||clip(z)||^2 (n,) for n raw states."""
        clipped = self.clip_latent(z, expected_shape)
        penalty = self.latent_penalty * np.sum(np.square(clipped, dtype=np.float64), axis=-1)
        return self.decode(reshape_batch(obs, len(clipped), self.policy.observation_space), clipped), penalty
