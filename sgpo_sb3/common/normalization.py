"""Frozen observation normalisation, read from a VecNormalize object or its saved statistics."""

import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from stable_baselines3.common.vec_env import VecNormalize


@dataclass(frozen=True)
class ObservationNormalizer:
    """``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)``, as VecNormalize computes it.

    :param mean: running mean of the observations, shape ``obs_shape``
    :param var: running variance, shape ``obs_shape``
    :param clip_obs: clipping bound after normalisation
    :param epsilon: variance offset
    """

    mean: np.ndarray
    var: np.ndarray
    clip_obs: float
    epsilon: float

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Normalise raw observations (..., *obs_shape) -> float32 of the same shape."""
        normalized = np.clip((obs - self.mean) / np.sqrt(self.var + self.epsilon), -self.clip_obs, self.clip_obs)
        return normalized.astype(np.float32)

    @classmethod
    def from_vecnormalize(cls, source: "ObservationNormalizer | VecNormalize | str | Path | None") -> "ObservationNormalizer | None":
        """Statistics of a VecNormalize (object or ``vecnormalize.pkl`` path); None when there are none or it
        does not normalise observations. An ObservationNormalizer is returned as it is."""
        if source is None or isinstance(source, ObservationNormalizer):
            return source
        if isinstance(source, (str, Path)):
            source = load_vecnormalize_statistics(Path(source))
        if not isinstance(source, VecNormalize):
            raise TypeError(f"expected a VecNormalize or the path of its saved statistics, got {type(source).__name__}")
        if not source.norm_obs:
            return None
        if isinstance(source.obs_rms, dict):
            raise ValueError("dict observation spaces are not supported by the latent steering wrappers")
        rms = source.obs_rms
        return cls(np.array(rms.mean, dtype=np.float64), np.array(rms.var, dtype=np.float64), float(source.clip_obs), float(source.epsilon))

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"mean": self.mean, "var": self.var, "clip_obs": np.array(self.clip_obs), "epsilon": np.array(self.epsilon)}

    @classmethod
    def from_arrays(cls, arrays) -> "ObservationNormalizer":
        return cls(np.array(arrays["mean"]), np.array(arrays["var"]), float(arrays["clip_obs"]), float(arrays["epsilon"]))


def normalize_observation(normalizer: ObservationNormalizer | None, obs: np.ndarray) -> np.ndarray:
    """``normalizer(obs)``, or ``obs`` unchanged when there is no normaliser."""
    return obs if normalizer is None else normalizer(obs)


def load_vecnormalize_statistics(path: str | Path) -> VecNormalize:
    """Unpickle a saved VecNormalize (without an env), with errors that name the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no VecNormalize statistics at {path}")
    try:
        with path.open("rb") as file:
            statistics = pickle.load(file)
    except Exception as error:  # truncated or not a pickle
        raise ValueError(f"{path} is not a readable VecNormalize file ({error})") from error
    if not isinstance(statistics, VecNormalize):
        raise ValueError(f"{path} holds a {type(statistics).__name__}, not VecNormalize statistics")
    return statistics
