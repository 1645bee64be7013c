"""The frozen GenPO generator D(s, z) of stage 2, loaded from a model, a policy or a saved model zip."""

import copy
from pathlib import Path

import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.utils import get_device

from sgpo_sb3.common.files import file_sha256
from sgpo_sb3.common.flow.policies import GenPOPolicy

BaseSource = BaseAlgorithm | GenPOPolicy | str | Path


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
