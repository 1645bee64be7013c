"""Observations (arrays, or one level of Dict entries) batched and turned into the frozen policy's input."""

import numpy as np
import torch as th
from gymnasium import spaces

Observation = np.ndarray | dict[str, np.ndarray]


def stack_one(obs: Observation) -> Observation:
    """One observation as a batch of one: ``(*shape) -> (1, *shape)``, per key for Dict observations."""
    if isinstance(obs, dict):
        return {key: np.asarray(value)[None] for key, value in obs.items()}
    return np.asarray(obs)[None]


def space_shape(space: spaces.Space) -> tuple[int, ...]:
    """The shape of one element of a space with one (Box, Discrete, ...); a TypeError for one without (Dict)."""
    if space.shape is None:
        raise TypeError(f"{space} has no one shape (its observations are not one array)")
    return space.shape


def reshape_batch(obs: Observation, n: int, space: spaces.Space) -> Observation:
    """``(n * ..., )`` observations as ``(n, *shape)`` for the space (per key for Dict)."""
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
