"""Frozen observation normalisation, read from a VecNormalize object or its saved statistics."""

import copy
import os
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from stable_baselines3.common.running_mean_std import RunningMeanStd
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
        if not isinstance(source, (VecNormalize, NormalizerStatistics)):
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


STATISTICS_KEYS = (
    "obs_mean",
    "obs_var",
    "obs_count",
    "ret_mean",
    "ret_var",
    "ret_count",
    "clip_obs",
    "clip_reward",
    "gamma",
    "epsilon",
    "norm_obs",
    "norm_reward",
)


@dataclass
class NormalizerStatistics:
    """A VecNormalize's running statistics and settings without its env, saved as npz: read back without pickle.

    sgpo writes ``vecnormalize.npz`` beside every ``vecnormalize.pkl`` (SB3's pickle, kept for rl-zoo3's tools)
    and reads the npz wherever it finds one.
    """

    obs_rms: RunningMeanStd
    ret_rms: RunningMeanStd
    clip_obs: float
    clip_reward: float
    gamma: float
    epsilon: float
    norm_obs: bool
    norm_reward: bool

    @classmethod
    def of(cls, source: "VecNormalize") -> "NormalizerStatistics":
        if isinstance(source.obs_rms, dict):
            raise ValueError("saving statistics of dict observations as npz is not supported")
        return cls(source.obs_rms, source.ret_rms, float(source.clip_obs), float(source.clip_reward), float(source.gamma),
                   float(source.epsilon), bool(source.norm_obs), bool(source.norm_reward))  # fmt: skip

    def save(self, path: str | Path) -> Path:
        """Write to a temporary name and rename (a kill never leaves half a file at ``path``)."""
        path = Path(path)
        arrays = {
            "obs_mean": self.obs_rms.mean, "obs_var": self.obs_rms.var, "obs_count": np.array(self.obs_rms.count),
            "ret_mean": self.ret_rms.mean, "ret_var": self.ret_rms.var, "ret_count": np.array(self.ret_rms.count),
            "clip_obs": np.array(self.clip_obs), "clip_reward": np.array(self.clip_reward), "gamma": np.array(self.gamma),
            "epsilon": np.array(self.epsilon), "norm_obs": np.array(self.norm_obs), "norm_reward": np.array(self.norm_reward),
        }  # fmt: skip
        temporary = path.with_name(path.name + ".tmp")
        with open(temporary, "wb") as file:
            np.savez(file, **arrays)
        os.replace(temporary, path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "NormalizerStatistics":
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {key: np.array(data[key]) for key in STATISTICS_KEYS}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
            raise ValueError(f"{path} is not an npz of VecNormalize statistics ({error})") from None

        def rms(prefix: str) -> RunningMeanStd:
            running = RunningMeanStd(shape=arrays[f"{prefix}_mean"].shape)
            running.mean, running.var, running.count = arrays[f"{prefix}_mean"], arrays[f"{prefix}_var"], float(arrays[f"{prefix}_count"])
            return running

        return cls(rms("obs"), rms("ret"), float(arrays["clip_obs"]), float(arrays["clip_reward"]), float(arrays["gamma"]),
                   float(arrays["epsilon"]), bool(arrays["norm_obs"]), bool(arrays["norm_reward"]))  # fmt: skip

    def restore(self, venv) -> VecNormalize:
        """A VecNormalize around ``venv`` that continues these statistics (what VecNormalize.load does, unpickled)."""
        wrapper = VecNormalize(venv, norm_obs=self.norm_obs, norm_reward=self.norm_reward, clip_obs=self.clip_obs,
                               clip_reward=self.clip_reward, gamma=self.gamma, epsilon=self.epsilon)  # fmt: skip
        wrapper.obs_rms, wrapper.ret_rms = copy.deepcopy(self.obs_rms), copy.deepcopy(self.ret_rms)
        return wrapper


def statistics_npz(pickle_path: Path) -> Path:
    """The npz that sgpo writes beside a ``*.pkl`` of VecNormalize statistics."""
    return Path(pickle_path).with_suffix(".npz")


def load_vecnormalize_statistics(path: str | Path) -> "VecNormalize | NormalizerStatistics":
    """Saved statistics: an ``.npz`` read without pickle, else (trusted input) an SB3 ``.pkl`` unpickled; errors name
    the file."""
    path = Path(path)
    if path.suffix == ".npz":
        return NormalizerStatistics.load(path)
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
