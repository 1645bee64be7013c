"""The project's rl-zoo3 hyper-parameter files and the algorithms they are for."""

import copy
import functools
import hashlib
import inspect
import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm

from sgpo_sb3.common.files import atomic_write
from sgpo_sb3.genpo import GenPO
from sgpo_sb3.zoo.literals import LiteralError, finite_numbers, parse_literal, render_literal
from sgpo_sb3.zoo.names import check_names

# algo name (rl-zoo3 --algo) -> (algorithm class, config file). steergenpo is stock PPO on the
# latent wrapper; its own name keeps its runs apart from the PPO baseline's in logs/.
ALGORITHMS: dict[str, tuple[type[BaseAlgorithm], str]] = {
    "ppo": (PPO, "ppo.yml"),
    "genpo": (GenPO, "genpo.yml"),
    "steergenpo": (PPO, "steergenpo.yml"),
}
# Baselines trained with rl-zoo3's own tuned hyper-parameters (its packaged ``hyperparams/<file>``): algo name ->
# (algorithm class, packaged file). rl-zoo3 tuned the MuJoCo tasks on their -v4 versions; each -v4 entry also
# serves the task's -v5 version (same robot and reward, a newer MuJoCo binding), unless the file has a -v5 entry.
RL_ZOO3_TUNED: dict[str, tuple[type, str]] = {"ppo_zoo": (PPO, "ppo.yml")}


def algorithm_class(algo: str) -> type[BaseAlgorithm]:
    """The SB3 class an algo name trains (``ppo``, ``genpo``, ``steergenpo``, ``ppo_zoo``)."""
    if algo in ALGORITHMS:
        return ALGORITHMS[algo][0]
    if algo in RL_ZOO3_TUNED:
        return RL_ZOO3_TUNED[algo][0]
    raise ValueError(f"unknown algo {algo!r}; choose one of {sorted({*ALGORITHMS, *RL_ZOO3_TUNED})}")


def config_folder() -> Path:
    """The project's ``zoo_configs/`` (shipped as package data, ``sgpo_sb3/zoo_configs``; in the source tree a
    link to the top-level folder), or the folder named by ``SGPO_ZOO_CONFIGS``."""
    folder = Path(os.environ.get("SGPO_ZOO_CONFIGS", Path(__file__).resolve().parents[1] / "zoo_configs"))
    if not folder.is_dir():
        raise FileNotFoundError(
            f"zoo_configs folder not found at {folder}; reinstall sgpo (pip install .) or set SGPO_ZOO_CONFIGS"
        )
    return folder


@functools.lru_cache(maxsize=32)
def _parsed_yaml(path: Path, stamp: tuple[int, int]) -> Any:
    with path.open() as file:
        return yaml.safe_load(file)


def read_yaml(path: Path) -> Any:
    """A YAML file's content, parsed once per process while the file is unchanged (its modification time and size);
    each caller gets its own copy to change."""
    status = path.stat()
    return copy.deepcopy(_parsed_yaml(path, (status.st_mtime_ns, status.st_size)))


def rl_zoo3_tuned_config(algo: str) -> dict[str, dict[str, Any]]:
    """rl-zoo3's packaged hyper-parameters of ``algo``'s file, each ``<Task>-v4`` entry also keyed ``<Task>-v5``."""
    import rl_zoo3

    configs = read_yaml(Path(rl_zoo3.__file__).parent / "hyperparams" / RL_ZOO3_TUNED[algo][1])
    for key in [key for key in configs if key.endswith("-v4")]:
        configs.setdefault(key[: -len("v4")] + "v5", configs[key])
    return configs


def config_path(algo: str) -> Path:
    """The config file rl-zoo3 trains ``algo`` with (an rl-zoo3-tuned algo's: its re-keyed copy, written once)."""
    algorithm_class(algo)
    if algo in ALGORITHMS:
        return config_folder() / ALGORITHMS[algo][1]
    text = yaml.safe_dump(rl_zoo3_tuned_config(algo), sort_keys=True)
    path = Path(tempfile.gettempdir()) / f"sgpo-{algo}-{hashlib.sha256(text.encode()).hexdigest()[:12]}.yml"
    if not path.is_file():
        atomic_write(path, text)
    return path


def load_config(algo: str) -> dict[str, dict[str, Any]]:
    if algo in RL_ZOO3_TUNED:
        return rl_zoo3_tuned_config(algo)
    return read_yaml(config_path(algo))


def env_config(algo: str, env_id: str) -> dict[str, Any]:
    configs = load_config(algo)
    if env_id not in configs:
        raise ValueError(f"no {algo} hyper-parameters for {env_id!r} in {config_path(algo)}; configured: {sorted(configs)}")
    return configs[env_id]


def register_algorithms() -> None:
    """Add genpo and steergenpo to rl-zoo3's ALGOS (before its argument parsers are built), and their
    hyper-parameter samplers to its ``-optimize`` tables."""
    from rl_zoo3.utils import ALGOS

    from sgpo_sb3.zoo.tuning import register_samplers

    for name, (algorithm, _) in {**ALGORITHMS, **RL_ZOO3_TUNED}.items():
        ALGOS.setdefault(name, algorithm)
    register_samplers()


MAX_TIMESTEPS = 10**10  # env steps: a budget above this is a typo (1e300 would train without end)


MAX_CHECKPOINTS = 1000  # checkpoints one run may write: more fills a disk (each holds the model and its statistics)


def check_checkpoint_count(config: dict, params: dict, budget: int, save_freq: int) -> None:
    """A ValueError when the run would write more than MAX_CHECKPOINTS checkpoints: SB3 trains whole rollouts, so
    one rollout (n_steps x n_envs, after ``-params``) far above the budget runs past it, a checkpoint every
    ``save_freq`` steps."""
    n_steps = int(params.get("n_steps", config.get("n_steps", 2048)))
    n_envs = int(params.get("n_envs", config.get("n_envs", 1)))
    steps = max(budget, n_steps * n_envs)
    if steps // save_freq > MAX_CHECKPOINTS:
        raise ValueError(
            f"one rollout is {n_steps} x {n_envs} = {n_steps * n_envs} env steps against a budget of {budget}: with a "
            f"checkpoint every {save_freq} steps the run would write {steps // save_freq} (at most {MAX_CHECKPOINTS}); "
            "lower n_steps or raise --save-freq"
        )


def parse_entry(entry: str, flag: str) -> tuple[str, Any]:
    """One ``key:value`` entry of ``-params`` or ``--env-kwargs`` as rl-zoo3 reads it, its value parsed as a literal (a
    ValueError naming ``flag`` and the entry otherwise)."""
    key, separator, text = entry.partition(":")
    if not separator or not key:
        raise ValueError(f"{flag} {entry!r}: expected key:value")
    try:
        return key, parse_literal(text)
    except LiteralError as error:
        raise ValueError(f"{flag} {entry!r}: {error}") from None


def parse_entries(entries: Sequence[str], flag: str) -> dict[str, Any]:
    """``key:value`` entries (``parse_entry``) as a dict."""
    return dict(parse_entry(entry, flag) for entry in entries)


POLICY_SPACE_ARGUMENTS = {"self", "observation_space", "action_space", "lr_schedule"}  # set by the algorithm, not configs


def policy_arguments(algo: str) -> set[str]:
    """The ``policy_kwargs`` the policy class of ``algo`` takes (GenPOPolicy for genpo, SB3's ActorCriticPolicy else)."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    from sgpo_sb3.common.flow.policies import GenPOPolicy

    policy_class = GenPOPolicy if algo == "genpo" else ActorCriticPolicy
    return set(inspect.signature(policy_class.__init__).parameters) - POLICY_SPACE_ARGUMENTS


def algorithm_arguments(algorithm: type[BaseAlgorithm]) -> set[str]:
    """The constructor arguments of an algorithm a config may set (the env is rl-zoo3's)."""
    return set(inspect.signature(algorithm.__init__).parameters) - {"self", "env", "_init_setup_model"}


def check_hyperparams(algo: str, hyperparams: dict[str, Any]) -> None:
    """Refuse ``-params`` values that rl-zoo3 would fail on later (after creating the run folder) or that are not plain
    values: a string rl-zoo3 would ``eval`` (``LITERAL_KEYS``) must parse as a literal, numbers finite, names only of
    trusted classes, and ``policy_kwargs`` a dict of arguments the algorithm's policy takes."""
    for key, value in hyperparams.items():
        entry = f"-params {key}:{render_literal(value)}"
        try:
            kwargs = parse_literal(value) if key in LITERAL_KEYS and isinstance(value, str) else value
        except LiteralError as error:
            raise ValueError(f"{entry}: {error}") from None
        if not finite_numbers(kwargs):
            raise ValueError(f"{entry}: numbers must be finite")
        check_hyperparameter_value(key, kwargs, entry)
        check_names({key: kwargs}, entry)
        if key == "policy_kwargs":
            if not isinstance(kwargs, dict):
                raise ValueError(f"{entry}: policy_kwargs must be a dict, got {type(kwargs).__name__}")
            known = policy_arguments(algo)
            unknown = sorted(set(kwargs) - known)
            if unknown:
                policy = "GenPOPolicy" if algo == "genpo" else "ActorCriticPolicy"
                raise ValueError(f"{entry}: {policy} takes no {unknown}; it takes {sorted(known)}")


# Hyper-parameters whose strings rl-zoo3 evaluates as Python: sgpo parses them as literals first.
LITERAL_KEYS = (
    "policy_kwargs",
    "replay_buffer_class",
    "replay_buffer_kwargs",
    "monitor_kwargs",
    "normalize",
    "normalize_kwargs",
)
# (smallest, largest) of the integer hyper-parameters every on-policy config has
INTEGER_RANGES: dict[str, tuple[int, int]] = {
    "n_envs": (1, 100_000),
    "n_steps": (1, 10**7),
    "batch_size": (1, 10**8),
    "n_epochs": (1, 10_000),
    "n_timesteps": (1, MAX_TIMESTEPS),
}
# (exclusive lower, inclusive upper) of the numbers whose meaning bounds them
NUMBER_RANGES: dict[str, tuple[float, float]] = {
    "gamma": (0.0, 1.0),
    "gae_lambda": (0.0, 1.0),
    "learning_rate": (0.0, 1.0),
    "clip_range": (0.0, 10.0),
    "max_grad_norm": (0.0, 1e6),
}


SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")  # a number, or rl-zoo3's "lin_<number>" schedule
MAX_LAYER_WIDTH = 65_536  # units of one hidden layer: wider is a typo (and gigabytes of parameters)


def check_net_arch(net_arch: Any, where: str) -> None:
    """A ValueError naming ``where`` for a ``net_arch`` that is not a list (or ``{pi: [...], vf: [...]}``) of layer widths
    in [1, MAX_LAYER_WIDTH]."""
    layers = [*net_arch.get("pi", []), *net_arch.get("vf", [])] if isinstance(net_arch, dict) else net_arch
    if not isinstance(layers, (list, tuple)) or not all(
        isinstance(width, int) and not isinstance(width, bool) and 1 <= width <= MAX_LAYER_WIDTH for width in layers
    ):
        raise ValueError(f"{where}: net_arch must list layer widths in [1, {MAX_LAYER_WIDTH}], got {net_arch!r}")


def check_hyperparameter_value(key: str, value: Any, where: str) -> None:
    """A ValueError naming ``where`` for an integer setting that is not a whole number in its range, a bounded number
    out of its range, a schedule that is neither a number nor rl-zoo3's ``lin_<number>``, or a policy_kwargs net_arch
    of widths out of range."""
    if isinstance(value, bool):
        return
    if key in SCHEDULE_KEYS and isinstance(value, str):
        try:
            rate = float(value[4:]) if value.startswith("lin_") else None
        except ValueError:
            rate = None
        if rate is None or not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"{where}: {key} is a number or rl-zoo3's schedule 'lin_<number>', got {value!r}")
        return
    if key == "policy_kwargs" and isinstance(value, dict) and "net_arch" in value:
        check_net_arch(value["net_arch"], where)
    if key in INTEGER_RANGES:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        low, high = INTEGER_RANGES[key]
        if not isinstance(value, int) or not low <= value <= high:
            raise ValueError(f"{where}: {key} must be a whole number in [{low}, {high:g}], got {value!r}")
    elif key in NUMBER_RANGES and isinstance(value, (int, float)):
        bottom, top = NUMBER_RANGES[key]
        if not (math.isfinite(value) and bottom < value <= top):
            raise ValueError(f"{where}: {key} must be a number in ({bottom:g}, {top:g}], got {value!r}")
