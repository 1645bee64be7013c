"""The project's rl-zoo3 hyper-parameter files and the algorithms they are for."""

import os
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3 import PPO

from sgpo_sb3.genpo import GenPO

# algo name (rl-zoo3 --algo) -> (algorithm class, config file). steergenpo is stock PPO on the
# latent wrapper; its own name keeps its runs apart from the PPO baseline's in logs/.
ALGORITHMS: dict[str, tuple[type, str]] = {
    "ppo": (PPO, "ppo.yml"),
    "genpo": (GenPO, "genpo.yml"),
    "steergenpo": (PPO, "steergenpo.yml"),
}


def config_folder() -> Path:
    """The project's ``zoo_configs/`` (shipped as package data, ``sgpo_sb3/zoo_configs``; in the source tree a
    link to the top-level folder), or the folder named by ``SGPO_ZOO_CONFIGS``."""
    folder = Path(os.environ.get("SGPO_ZOO_CONFIGS", Path(__file__).resolve().parents[1] / "zoo_configs"))
    if not folder.is_dir():
        raise FileNotFoundError(f"zoo_configs folder not found at {folder}; reinstall sgpo (pip install .) or set SGPO_ZOO_CONFIGS")
    return folder


def config_path(algo: str) -> Path:
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algo {algo!r}; choose one of {sorted(ALGORITHMS)}")
    return config_folder() / ALGORITHMS[algo][1]


def load_config(algo: str) -> dict[str, dict[str, Any]]:
    with config_path(algo).open() as file:
        return yaml.safe_load(file)


def env_config(algo: str, env_id: str) -> dict[str, Any]:
    configs = load_config(algo)
    if env_id not in configs:
        raise ValueError(f"no {algo} hyper-parameters for {env_id!r} in {config_path(algo)}; configured: {sorted(configs)}")
    return configs[env_id]


def register_algorithms() -> None:
    """Add genpo and steergenpo to rl-zoo3's ALGOS (before its argument parsers are built)."""
    from rl_zoo3.utils import ALGOS

    for name, (algorithm, _) in ALGORITHMS.items():
        ALGOS.setdefault(name, algorithm)
