"""Frozen observation normalisation, read from a VecNormalize object or its saved statistics."""

import copy
import math
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecNormalize

from sgpo_sb3.common.files import atomic_path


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

    def __post_init__(self):
        mean, var = np.asarray(self.mean), np.asarray(self.var)
        if mean.dtype.kind != "f" or var.dtype.kind != "f" or mean.shape != var.shape:
            raise ValueError(
                f"normaliser mean and var must be float arrays of one shape, got {mean.dtype}{mean.shape} and "
                f"{var.dtype}{var.shape}"
            )
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(var))):
            raise ValueError("normaliser mean and var must be finite (NaN or inf statistics would give NaN observations)")
        if np.any(var < 0):
            raise ValueError(f"normaliser variances must be >= 0, got a minimum of {var.min()}")
        if not (math.isfinite(self.epsilon) and self.epsilon > 0):
            raise ValueError(f"normaliser epsilon must be a positive finite number, got {self.epsilon}")
        if not (self.clip_obs > 0):  # inf (no clipping) is allowed; NaN and <= 0 are not
            raise ValueError(f"normaliser clip_obs must be positive, got {self.clip_obs}")

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Normalise raw observations (..., *obs_shape) -> float32 of the same shape."""
        normalized = np.clip((obs - self.mean) / np.sqrt(self.var + self.epsilon), -self.clip_obs, self.clip_obs)
        return normalized.astype(np.float32)

    @classmethod
    def from_vecnormalize(cls, source: "Normalizer | VecNormalize | str | Path | None") -> "Normalizer | None":
        """Statistics of a VecNormalize (object or saved statistics' path); None when there are none or it does not
        normalise observations; per key (a DictObservationNormalizer) for Dict observations. A normaliser is returned
        as it is."""
        if source is None or isinstance(source, (ObservationNormalizer, DictObservationNormalizer)):
            return source
        statistics = load_vecnormalize_statistics(Path(source)) if isinstance(source, (str, Path)) else source
        if not isinstance(statistics, (VecNormalize, NormalizerStatistics)):
            raise TypeError(f"expected a VecNormalize or the path of its saved statistics, got {type(statistics).__name__}")
        if not statistics.norm_obs:
            return None
        clip_obs, epsilon = float(statistics.clip_obs), float(statistics.epsilon)

        def of(rms: RunningMeanStd) -> "ObservationNormalizer":
            return cls(np.array(rms.mean, dtype=np.float64), np.array(rms.var, dtype=np.float64), clip_obs, epsilon)

        if isinstance(statistics.obs_rms, dict):  # Dict observations: VecNormalize keeps statistics per key of norm_obs_keys
            return DictObservationNormalizer({key: of(rms) for key, rms in statistics.obs_rms.items()})
        return of(statistics.obs_rms)

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"mean": self.mean, "var": self.var, "clip_obs": np.array(self.clip_obs), "epsilon": np.array(self.epsilon)}

    @classmethod
    def from_arrays(cls, arrays) -> "ObservationNormalizer | DictObservationNormalizer":
        """From ``to_arrays``' output (of either normaliser)."""
        if "keys" in arrays:
            return DictObservationNormalizer.from_arrays(arrays)
        return cls.from_flat_arrays(arrays)

    @classmethod
    def from_flat_arrays(cls, arrays) -> "ObservationNormalizer":
        """From the ``to_arrays`` output of an ObservationNormalizer."""
        return cls(np.array(arrays["mean"]), np.array(arrays["var"]), float(arrays["clip_obs"]), float(arrays["epsilon"]))


@dataclass(frozen=True)
class DictObservationNormalizer:
    """Per-key normalisation of Dict observations, as VecNormalize with ``norm_obs_keys`` computes it: the keys
    listed are normalised (float32), the others pass unchanged.

    :param normalizers: key -> that key's normaliser
    """

    normalizers: dict[str, ObservationNormalizer]

    def __call__(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {key: self.normalizers[key](value) if key in self.normalizers else value for key, value in obs.items()}

    def to_arrays(self) -> dict[str, np.ndarray]:
        arrays = {"keys": np.array(list(self.normalizers), dtype=np.str_)}
        for index, normalizer in enumerate(self.normalizers.values()):
            arrays.update({f"{name}_{index}": value for name, value in normalizer.to_arrays().items()})
        return arrays

    @classmethod
    def from_arrays(cls, arrays) -> "DictObservationNormalizer":
        names = ("mean", "var", "clip_obs", "epsilon")
        return cls(
            {
                str(key): ObservationNormalizer.from_flat_arrays({name: arrays[f"{name}_{i}"] for name in names})
                for i, key in enumerate(arrays["keys"])
            }
        )


Normalizer = ObservationNormalizer | DictObservationNormalizer


def normalize_observation(
    normalizer: Normalizer | None, obs: "np.ndarray | dict[str, np.ndarray]"
) -> "np.ndarray | dict[str, np.ndarray]":
    """``normalizer(obs)``, or ``obs`` unchanged when there is no normaliser."""
    if normalizer is None:
        return obs
    if isinstance(normalizer, DictObservationNormalizer) != isinstance(obs, dict):
        raise TypeError(f"{type(normalizer).__name__} cannot normalise a {type(obs).__name__} observation")
    return normalizer(obs)  # type: ignore[arg-type]  # the check above pairs the two kinds


def flat_normalizer(normalizer: Normalizer | None, what: str) -> ObservationNormalizer | None:
    """``normalizer`` where flat statistics are needed (a Box observation); a TypeError naming ``what`` for per-key
    statistics of a Dict observation."""
    if isinstance(normalizer, DictObservationNormalizer):
        raise TypeError(f"{what} takes flat (Box) observations; these statistics are per key of a Dict observation")
    return normalizer


def check_normalizer_fits(normalizer: Normalizer | None, observation_space, what: str) -> None:
    """Raise a ValueError naming ``what`` if the statistics do not fit the observation space (shape, or keys)."""
    if normalizer is None:
        return
    if isinstance(normalizer, DictObservationNormalizer) != isinstance(observation_space, spaces.Dict):
        raise ValueError(
            f"{what} holds {'per-key' if isinstance(normalizer, DictObservationNormalizer) else 'flat'} statistics; "
            f"observations are {observation_space}"
        )
    pairs = (
        [(f"{what}[{key!r}]", n, observation_space.spaces.get(key)) for key, n in normalizer.normalizers.items()]
        if isinstance(normalizer, DictObservationNormalizer)
        else [(what, normalizer, observation_space)]
    )
    for name, single, space in pairs:
        if space is None:
            raise ValueError(f"{name}: the observations have no such key (keys: {sorted(observation_space.spaces)})")
        if single.mean.shape != space.shape:
            raise ValueError(f"{name} has statistics of shape {single.mean.shape}, observations have {space.shape}")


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


MAX_STATISTICS_ELEMENTS = 10_000_000  # entries of one statistics array: an observation of more is not sgpo's


def _bounded_member(data, key: str) -> np.ndarray:
    """``data[key]`` of an open npz, its size read from the member's header first: a header claiming more than
    MAX_STATISTICS_ELEMENTS entries is refused before anything is allocated."""
    with data.zip.open(f"{key}.npy") as member:
        version = np.lib.format.read_magic(member)
        header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, _, _ = header(member)
    if int(np.prod(shape, dtype=np.float64)) > MAX_STATISTICS_ELEMENTS:
        raise ValueError(f"{key} claims {shape} entries, more than {MAX_STATISTICS_ELEMENTS:,}")
    return np.array(data[key])


@dataclass
class NormalizerStatistics:
    """A VecNormalize's running statistics and settings without its env, saved as npz: read back without pickle.

    sgpo writes ``vecnormalize.npz`` beside every ``vecnormalize.pkl`` (SB3's pickle, kept for rl-zoo3's tools)
    and reads the npz wherever it finds one.
    """

    obs_rms: RunningMeanStd | dict[str, RunningMeanStd]  # a dict for Dict observations: per key of norm_obs_keys
    ret_rms: RunningMeanStd
    clip_obs: float
    clip_reward: float
    gamma: float
    epsilon: float
    norm_obs: bool
    norm_reward: bool

    @classmethod
    def of(cls, source: "VecNormalize") -> "NormalizerStatistics":
        return cls(
            source.obs_rms,
            source.ret_rms,
            float(source.clip_obs),
            float(source.clip_reward),
            float(source.gamma),
            float(source.epsilon),
            bool(source.norm_obs),
            bool(source.norm_reward),
        )

    def save(self, path: str | Path) -> Path:
        """Write to a temporary name and rename (a kill never leaves half a file at ``path``)."""
        path = Path(path)
        observation: dict[str, np.ndarray]
        if isinstance(self.obs_rms, dict):  # key i's statistics as obs_mean_i, ...; the keys in order as obs_keys
            observation = {"obs_keys": np.array(list(self.obs_rms), dtype=np.str_)}
            for i, rms in enumerate(self.obs_rms.values()):
                observation.update({f"obs_mean_{i}": rms.mean, f"obs_var_{i}": rms.var, f"obs_count_{i}": np.array(rms.count)})
        else:
            observation = {
                "obs_mean": self.obs_rms.mean,
                "obs_var": self.obs_rms.var,
                "obs_count": np.array(self.obs_rms.count),
            }
        arrays = {
            **observation,
            "ret_mean": self.ret_rms.mean,
            "ret_var": self.ret_rms.var,
            "ret_count": np.array(self.ret_rms.count),
            "clip_obs": np.array(self.clip_obs),
            "clip_reward": np.array(self.clip_reward),
            "gamma": np.array(self.gamma),
            "epsilon": np.array(self.epsilon),
            "norm_obs": np.array(self.norm_obs),
            "norm_reward": np.array(self.norm_reward),
        }
        with atomic_path(path) as temporary, open(temporary, "wb") as file:
            np.savez(file, **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds as bool
        return path

    @classmethod
    def load(cls, path: str | Path) -> "NormalizerStatistics":
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                keys = [str(key) for key in data["obs_keys"]] if "obs_keys" in data else None
                wanted = [key for key in STATISTICS_KEYS if keys is None or not key.startswith("obs_")]
                wanted += [f"obs_{name}_{i}" for i in range(len(keys or [])) for name in ("mean", "var", "count")]
                arrays = {key: _bounded_member(data, key) for key in wanted}

                def rms(prefix: str, suffix: str = "") -> RunningMeanStd:
                    mean, var, count = (arrays[f"{prefix}_{name}{suffix}"] for name in ("mean", "var", "count"))
                    running = RunningMeanStd(shape=mean.shape)
                    running.mean, running.var, running.count = mean, var, float(count)
                    return running

                obs_rms = rms("obs") if keys is None else {key: rms("obs", f"_{i}") for i, key in enumerate(keys)}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
            raise ValueError(f"{path} is not an npz of VecNormalize statistics ({error})") from None
        return cls(
            obs_rms,
            rms("ret"),
            float(arrays["clip_obs"]),
            float(arrays["clip_reward"]),
            float(arrays["gamma"]),
            float(arrays["epsilon"]),
            bool(arrays["norm_obs"]),
            bool(arrays["norm_reward"]),
        )

    def restore(self, venv) -> VecNormalize:
        """A VecNormalize around ``venv`` that continues these statistics (what VecNormalize.load does, unpickled)."""
        keys = list(self.obs_rms) if isinstance(self.obs_rms, dict) else None
        wrapper = VecNormalize(
            venv,
            norm_obs=self.norm_obs,
            norm_reward=self.norm_reward,
            norm_obs_keys=keys,
            clip_obs=self.clip_obs,
            clip_reward=self.clip_reward,
            gamma=self.gamma,
            epsilon=self.epsilon,
        )
        wrapper.obs_rms = copy.deepcopy(self.obs_rms)  # type: ignore[arg-type]  # SB3 declares a dict and assigns either
        wrapper.ret_rms = copy.deepcopy(self.ret_rms)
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
