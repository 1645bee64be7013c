"""The latent-action MDP of stage 2: z -> a = D(s, clip(z)) with the frozen GenPO, reward r - lambda_z ||clip(z)||^2."""

from pathlib import Path

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecNormalize

from sgpo_sb3.common.normalization import Normalizer, ObservationNormalizer, check_normalizer_fits, normalize_observation
from sgpo_sb3.steer.frozen_genpo import BaseSource, load_frozen_genpo
from sgpo_sb3.steer.observation_batch import Observation, observation_tensor, reshape_batch
from sgpo_sb3.steer.space_checks import check_same_space

DEFAULT_LATENT_PENALTY = 0.001  # lambda_z, the paper's benchmarks (G1: 0.03)
DEFAULT_LATENT_BOUND = 3.0  # three prior standard deviations (the paper states no bound)
MAX_LATENT_PENALTY = 1e6  # lambda_z above this makes the penalty, not the task, the whole reward
MAX_LATENT_BOUND = 1e3


def _number(value) -> bool:
    return (
        isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool) and bool(np.isfinite(value))
    )


def check_latent_setting(name: str, value) -> None:
    """A ValueError unless ``value`` is a valid ``latent_penalty`` (a number in [0, MAX_LATENT_PENALTY]) or
    ``latent_bound`` (in (0, MAX_LATENT_BOUND]): the latent MDP's rule, which study files and configs are checked by."""
    if name == "latent_penalty" and not (_number(value) and 0 <= value <= MAX_LATENT_PENALTY):
        raise ValueError(f"latent_penalty must be a number in [0, {MAX_LATENT_PENALTY:g}], got {value!r}")
    if name == "latent_bound" and not (_number(value) and 0 < value <= MAX_LATENT_BOUND):
        raise ValueError(f"latent_bound must be a number in (0, {MAX_LATENT_BOUND:g}], got {value!r}")
    if name not in ("latent_penalty", "latent_bound"):
        raise ValueError(f"{name!r} is not a setting of the latent MDP (latent_penalty, latent_bound)")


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
        check_latent_setting("latent_penalty", latent_penalty)
        check_latent_setting("latent_bound", latent_bound)
        self.generator = load_frozen_genpo(base, device, base_sha256)
        self.latent_penalty = float(latent_penalty)
        self.latent_bound = float(latent_bound)
        self.normalizer = ObservationNormalizer.from_vecnormalize(base_normalization)
        self.latent_dim = self.generator.latent_dim
        self.latent_space = spaces.Box(-self.latent_bound, self.latent_bound, shape=(self.latent_dim,), dtype=np.float32)

    def check_env_spaces(self, observation_space: spaces.Space, action_space: spaces.Space) -> None:
        check_same_space(self.generator.observation_space, observation_space, "observation")
        check_same_space(self.generator.action_space, action_space, "action")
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
        """Raw observations ``(n, *obs_shape)``, or a dict of them -> the frozen policy's (normalised) input."""
        return observation_tensor(normalize_observation(self.normalizer, obs), self.generator.device)

    @th.no_grad()
    def decode(self, obs: Observation, z: np.ndarray) -> np.ndarray:
        """Executable actions D(s, z) for raw observations: ``(n, *obs_shape)``, (n, 2d) -> (n, d)."""
        latent = th.as_tensor(z, device=self.generator.device, dtype=self.generator.flow.velocity_input.weight.dtype)
        return self.generator.decode(self.generator_input(obs), latent).cpu().numpy().astype(np.float32)

    def step_inputs(self, obs: Observation, z: np.ndarray, expected_shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Env actions D(s, clip(z)) (n, d) and penalties lambda_z ||clip(z)||^2 (n,) for n raw states."""
        clipped = self.clip_latent(z, expected_shape)
        penalty = self.latent_penalty * np.sum(np.square(clipped, dtype=np.float64), axis=-1)
        return self.decode(reshape_batch(obs, len(clipped), self.generator.observation_space), clipped), penalty
