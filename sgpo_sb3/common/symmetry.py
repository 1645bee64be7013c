"""Symmetry augmentation for on-policy training (rsl_rl's ``use_data_augmentation``), as a callback for SB3's PPO and
for GenPO.

A left-right symmetric robot has a mirror map of its observations ``s -> M_s s`` and actions ``a -> M_a a``, each a
signed permutation ``x -> sign * x[index]``. After each rollout the callback adds the mirror image of every sample to
the rollout buffer, with the sample's advantage, return, value and old log-likelihood:

    (s, a, A, R, V, log pi_old(a | s))  ->  also  (M_s s, M_a a, A, R, V, log pi_old(a | s))

so each update sees every state with its mirror image, and a policy that turns left learns to turn right alike (in
twice the minibatches by default; ``larger_minibatches=True`` keeps rsl_rl's number of minibatches). The
old log-likelihood of a mirrored sample is its original's, exact for a symmetric policy (rsl_rl's choice). It is meant
for training from the start, where the policy begins symmetric and the mirror images keep it so: a controller trained
without them gives its mirror images ratios near 0, which PPO's clipped objective does not learn from; and with their
log-likelihoods recomputed under the old policy instead, far-off-policy samples make the clipped objective's negative
side unbounded and the update diverges (both tried on H1). GenPO's augmented actions a~ = (x, y) mirror half by
half, so h(M a~) = M_a h(a~). Observations normalised by VecNormalize are mirrored in the raw space and normalised
again with the same statistics.

The env says its maps through a ``symmetry()`` method (found through wrappers) that returns ``observation_index``,
``observation_sign``, ``action_index`` and ``action_sign`` arrays; the legged tasks of ``sgpo_envs`` have one.
"""

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import DictRolloutBuffer, RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecEnv

MIRROR_KEYS = ("observation_index", "observation_sign", "action_index", "action_sign")
# the buffer's per-sample arrays, (buffer_size, n_envs, ...): what the mirror image copies or maps
_COPIED = ("rewards", "returns", "episode_starts", "values", "log_probs", "advantages")


Mirror = tuple[np.ndarray, np.ndarray]  # (index, sign): x -> sign * x[..., index], each (n,)


def checked_mirror(maps: dict[str, Any], name: str, size: int) -> Mirror:
    """``maps[name + '_index']``, ``maps[name + '_sign']`` checked to be a signed permutation of ``size`` entries (an env's
    maps are foreign input: a ValueError names what is wrong)."""
    index, sign = np.asarray(maps[f"{name}_index"]), np.asarray(maps[f"{name}_sign"], dtype=np.float64)
    if index.shape != (size,) or sign.shape != (size,) or not np.array_equal(np.sort(index), np.arange(size)):
        raise ValueError(
            f"MirrorAugmentation: the env's {name} mirror must be a permutation of {size} entries with {size} signs, got "
            f"index {index.tolist()} and sign {sign.tolist()}"
        )
    if not np.all(np.abs(sign) == 1.0):
        raise ValueError(f"MirrorAugmentation: the env's {name} mirror signs must be +1 or -1, got {sign.tolist()}")
    return index.astype(np.int64), sign


class MirrorAugmentation(BaseCallback):
    """Adds the mirror image of every rollout sample to the rollout buffer before each update (module docstring).

    The update then runs over twice the samples. Works with SB3's PPO on a Box observation space and with
    :class:`~sgpo_sb3.GenPO`; the env must define ``symmetry()``.

    :param larger_minibatches: False (the default): the mirror images make twice the minibatches of ``batch_size``,
        so each epoch takes twice the optimizer steps. True: rsl_rl's way, the same number of minibatches each twice as
        large (``batch_size`` doubled for the update; rsl_rl appends each minibatch's mirror images to it, here the
        doubled minibatches draw originals and mirror images shuffled together)
    """

    def __init__(self, larger_minibatches: bool = False, verbose: int = 0):
        super().__init__(verbose)
        self.larger_minibatches = bool(larger_minibatches)
        self.observation_mirror: Mirror | None = None
        self.action_mirror: Mirror | None = None
        self._n_envs: int | None = None  # the buffer's own n_envs while it holds mirror images
        self._batch_size: int | None = None  # the model's own batch_size while the update runs on doubled minibatches

    def _init_callback(self) -> None:
        self.observation_mirror, self.action_mirror = self._checked_maps(type(self.model), self.training_env)

    @staticmethod
    def mirror_maps(algorithm: type, env: VecEnv) -> tuple[Mirror, Mirror]:
        """The observation and action mirrors of ``env`` for training ``algorithm`` on it, or a ValueError naming what
        does not fit."""
        if not (isinstance(algorithm, type) and issubclass(algorithm, OnPolicyAlgorithm)):
            raise ValueError(f"MirrorAugmentation needs an on-policy algorithm (PPO, GenPO), got {algorithm.__name__}")
        observation_space, action_space = env.observation_space, env.action_space
        if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
            raise ValueError(f"MirrorAugmentation needs a flat Box observation space, got {observation_space}")
        if not isinstance(action_space, spaces.Box) or len(action_space.shape) != 1:
            raise ValueError(f"MirrorAugmentation needs a 1-D Box action space, got {action_space}")
        try:
            maps = env.env_method("symmetry", indices=[0])[0]
        except AttributeError:
            raise ValueError(
                "MirrorAugmentation: the env has no symmetry() method giving its mirror maps (sgpo_envs' legged tasks do)"
            ) from None
        missing = [key for key in MIRROR_KEYS if key not in maps]
        if missing:
            raise ValueError(f"MirrorAugmentation: the env's symmetry() lacks {missing}")
        return (
            checked_mirror(maps, "observation", observation_space.shape[0]),
            checked_mirror(maps, "action", action_space.shape[0]),
        )

    def check_setup(self, algorithm: type, env: VecEnv) -> None:
        """Raise the ValueError ``_init_callback`` would, before training starts (the sgpo command's pre-flight)."""
        self._checked_maps(algorithm, env)

    def _checked_maps(self, algorithm: type, env: VecEnv) -> tuple[Mirror, Mirror]:
        maps = self.mirror_maps(algorithm, env)
        if self.larger_minibatches and not issubclass(algorithm, PPO):
            raise ValueError(f"MirrorAugmentation(larger_minibatches=True) needs PPO's minibatches, got {algorithm.__name__}")
        return maps

    def _on_rollout_start(self) -> None:
        self._restore_buffer()

    def _on_training_end(self) -> None:
        self._restore_buffer()  # a later learn() call collects into a buffer of the env's size

    def _restore_buffer(self) -> None:
        """After an update on mirror images: the buffer back to the env's number of envs, emptied."""
        if self._batch_size is not None:
            self._ppo().batch_size, self._batch_size = self._batch_size, None
        if self._n_envs is not None:
            buffer = self._buffer()
            buffer.n_envs, self._n_envs = self._n_envs, None
            buffer.reset()

    def _ppo(self) -> PPO:
        assert isinstance(self.model, PPO)  # checked in _init_callback where larger_minibatches is set
        return self.model

    def _buffer(self) -> RolloutBuffer:
        assert isinstance(self.model, OnPolicyAlgorithm)  # checked in _init_callback
        return self.model.rollout_buffer

    def _on_rollout_end(self) -> None:
        buffer = self._buffer()
        if isinstance(buffer, DictRolloutBuffer) or not isinstance(buffer, RolloutBuffer):
            raise ValueError(f"MirrorAugmentation needs a RolloutBuffer of flat observations, got {type(buffer).__name__}")
        buffer.observations = np.concatenate([buffer.observations, self.mirror_observations(buffer.observations)], axis=1)
        buffer.actions = np.concatenate([buffer.actions, self.mirror_actions(buffer.actions)], axis=1)
        for name in _COPIED:
            values = getattr(buffer, name)
            setattr(buffer, name, np.concatenate([values, values], axis=1))
        self._n_envs, buffer.n_envs = buffer.n_envs, 2 * buffer.n_envs
        if self.larger_minibatches:
            ppo = self._ppo()
            self._batch_size, ppo.batch_size = ppo.batch_size, 2 * ppo.batch_size

    def mirror_observations(self, observations: np.ndarray) -> np.ndarray:
        """M_s of stored observations (..., n), through the raw space where VecNormalize normalised them."""
        assert self.observation_mirror is not None  # set in _init_callback
        index, sign = self.observation_mirror
        normalizer = self.model.get_vec_normalize_env()
        if normalizer is None or not normalizer.norm_obs:
            return (observations[..., index] * sign).astype(observations.dtype)
        rms = normalizer.obs_rms
        assert isinstance(rms, RunningMeanStd)  # a Box observation space: one set of statistics
        scale = np.sqrt(rms.var + normalizer.epsilon)
        mirrored = ((observations * scale + rms.mean)[..., index] * sign - rms.mean) / scale
        return np.clip(mirrored, -normalizer.clip_obs, normalizer.clip_obs).astype(observations.dtype)

    def mirror_actions(self, actions: np.ndarray) -> np.ndarray:
        """M_a of stored actions (..., d), or of GenPO's augmented actions (..., 2d) half by half."""
        assert self.action_mirror is not None  # set in _init_callback
        index, sign = self.action_mirror
        if actions.shape[-1] == 2 * len(index):
            index, sign = np.concatenate([index, index + len(index)]), np.concatenate([sign, sign])
        return (actions[..., index] * sign).astype(actions.dtype)

    def _on_step(self) -> bool:
        return True
