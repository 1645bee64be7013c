"""Names that come from strings resolve only to classes of the expected kind, in packages sgpo trusts.

rl-zoo3 imports a hyper-parameter's dotted name (``callback``, ``env_wrapper``, ``vec_env_wrapper``, ``policy``) and
calls what it finds with the given keyword arguments: from ``-params``, a study file or a run's ``config.yml`` that
would run any function of any module (``os.system``). Every such name is checked here first, before anything is
imported or written: its top-level package must be one of :data:`TRUSTED_PACKAGES` (or named by the user with
``--trust-package``, which sets ``SGPO_TRUSTED_PACKAGES``), and what it names must be a class of the key's kind
(:data:`KINDS`). Importing a module of a trusted package is safe; the kind check then keeps a trusted package's
functions (``gymnasium.make``) out of places that call classes.
"""

import importlib
import os
from typing import Any

# packages whose modules sgpo imports by name: its own, SB3's, Gymnasium's, torch's, rl-zoo3's
TRUSTED_PACKAGES = ("sgpo_sb3", "sgpo_envs", "stable_baselines3", "sb3_contrib", "gymnasium", "gymnasium_robotics", "rl_zoo3")
TRUST_VARIABLE = "SGPO_TRUSTED_PACKAGES"  # comma-separated further packages, set by --trust-package
# SB3's registered policy aliases: plain names that import nothing
POLICY_ALIASES = ("MlpPolicy", "CnnPolicy", "MultiInputPolicy", "MlpLstmPolicy", "CnnLstmPolicy", "MultiInputLstmPolicy")


def _kinds() -> dict[str, type]:
    import gymnasium as gym
    from stable_baselines3.common.buffers import BaseBuffer
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.policies import BasePolicy
    from stable_baselines3.common.vec_env import VecEnvWrapper

    return {
        "callback": BaseCallback,
        "env_wrapper": gym.Wrapper,
        "vec_env_wrapper": VecEnvWrapper,
        "policy": BasePolicy,
        "rollout_buffer_class": BaseBuffer,
        "replay_buffer_class": BaseBuffer,
    }


def trusted_packages() -> tuple[str, ...]:
    extra = [name.strip() for name in os.environ.get(TRUST_VARIABLE, "").split(",") if name.strip()]
    return (*TRUSTED_PACKAGES, *extra)


def entry_names(value: Any) -> list[str]:
    """The dotted names of a hyper-parameter in rl-zoo3's forms: ``"pkg.Class"``, ``{"pkg.Class": kwargs}``, or a list
    of those. A value of another form is a ValueError."""
    entries = value if isinstance(value, list) else [value]
    names = []
    for entry in entries:
        if isinstance(entry, dict) and len(entry) == 1 and isinstance(next(iter(entry)), str):
            names.append(next(iter(entry)))
        elif isinstance(entry, str):
            names.append(entry)
        else:
            raise ValueError(f"expected a class name or {{name: kwargs}}, got {entry!r}")
    return names


def check_name(key: str, name: str, where: str) -> type | None:
    """The class ``name`` names for hyper-parameter ``key`` (None for a policy alias such as ``MlpPolicy``), or a
    ValueError naming ``where``, the key and the name: outside the trusted packages (nothing imported), missing, or
    not a class of the key's kind."""
    if key == "policy" and name in POLICY_ALIASES:
        return None
    module, _, attribute = name.rpartition(".")
    packages = trusted_packages()
    if not module or module.split(".")[0] not in packages:
        raise ValueError(
            f"{where}: {key} {name!r}: sgpo imports names only from {', '.join(packages)} (pass --trust-package PACKAGE to "
            "add one you trust)"
        )
    try:
        found = getattr(importlib.import_module(module), attribute, None)
    except ImportError as error:
        raise ValueError(f"{where}: {key} {name!r}: cannot import {module}: {error}") from None
    kind = _kinds()[key]
    if not (isinstance(found, type) and issubclass(found, kind)):
        raise ValueError(f"{where}: {key} {name!r} is not a {kind.__module__}.{kind.__name__} class")
    return found


def check_names(hyperparams: dict[str, Any], where: str) -> None:
    """Every name-valued hyper-parameter of ``hyperparams`` checked by :func:`check_name` (and its kwargs a mapping)."""
    for key in _kinds():
        if key not in hyperparams or hyperparams[key] is None:
            continue
        value = hyperparams[key]
        if key == "policy" and not isinstance(value, str):
            raise ValueError(f"{where}: policy must be a class name, got {value!r}")
        try:
            names = entry_names(value)
        except ValueError as error:
            raise ValueError(f"{where}: {key}: {error}") from None
        for entry in value if isinstance(value, list) else [value]:
            if isinstance(entry, dict) and not isinstance(next(iter(entry.values())), (dict, type(None))):
                raise ValueError(f"{where}: {key}: the arguments of {next(iter(entry))!r} must be a mapping")
        for name in names:
            check_name(key, name, where)
