"""Stage 2 on rl-zoo3: the latent wrapper's arguments for a frozen run, and the controller of a steer run."""

from pathlib import Path
from typing import Any

import yaml

from sgpo_sb3.steer.frozen import file_sha256, load_frozen_genpo
from sgpo_sb3.steer.steer_genpo import SteerGenPO
from sgpo_sb3.zoo.runs import check_run_env, env_name, run_model, run_vecnormalize

LATENT_WRAPPER = "sgpo_envs.LatentSteerVecEnv"
# the latent wrapper's arguments that `sgpo steer` adds for one base run (not settings of the method)
BASE_ARGUMENTS = ("base", "base_sha256", "base_normalization", "device")


def latent_wrapper_with(wrappers: Any, updates: dict[str, Any]) -> list:
    """The config's ``vec_env_wrapper`` list with ``updates`` merged into the latent wrapper's arguments."""
    wrappers = list(wrappers) if isinstance(wrappers, list) else [wrappers] if wrappers else []
    found = False
    for index, wrapper in enumerate(wrappers):
        name = next(iter(wrapper)) if isinstance(wrapper, dict) else wrapper
        if name == LATENT_WRAPPER:
            kwargs = dict(wrapper[name] or {}) if isinstance(wrapper, dict) else {}
            kwargs.update(updates)
            wrappers[index] = {LATENT_WRAPPER: kwargs}
            found = True
    if not found:
        raise ValueError(f"the steergenpo config has no {LATENT_WRAPPER} in vec_env_wrapper")
    return wrappers


def wrappers_with_base(wrappers: Any, base_model: Path, base_statistics: Path | None) -> list:
    """The config's ``vec_env_wrapper`` list with the frozen run's model (path and SHA-256) and statistics added to the
    latent wrapper."""
    base = dict(
        base=str(base_model),
        base_sha256=file_sha256(base_model),
        base_normalization=None if base_statistics is None else str(base_statistics),
    )
    return latent_wrapper_with(wrappers, base)


TRUST_FLAG = "--trust-pickles"


def check_trusted_base(steer_run: Path, wrapper: dict[str, Any], trust: bool) -> None:
    """Refuse (a ValueError naming ``TRUST_FLAG``) a steer run's base that could be any file: one outside the steer run's
    log folder (``<log>`` of ``<log>/steergenpo/<ENV>_<id>``) or one without a recorded SHA-256. SB3 model zips are
    unpickled, so a run folder must not lead sgpo to a file it was not trained on."""
    if trust:
        return
    base = Path(wrapper["base"]).resolve()
    log_folder = Path(steer_run).resolve().parent.parent
    if not base.is_relative_to(log_folder):
        raise ValueError(
            f"{steer_run}: its base {wrapper['base']} lies outside its log folder {log_folder}; SB3 model zips can run code "
            f"when loaded: pass {TRUST_FLAG} if you trust it"
        )
    if not wrapper.get("base_sha256"):
        raise ValueError(
            f"{steer_run}: its config.yml records no SHA-256 of its base {wrapper['base']} (a run from before sgpo recorded "
            f"it); pass {TRUST_FLAG} if you trust the run folder"
        )


class RunConfigLoader(yaml.SafeLoader):
    """yaml.safe_load plus the one Python tag rl-zoo3 writes into a run's config.yml (an OrderedDict, read as a
    dict); any other Python tag is refused, so reading a run folder runs no code."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict:
    """rl-zoo3's ``!!python/object/apply:collections.OrderedDict [[[key, value], ...]]`` as a dict; any other shape under
    the tag is refused."""
    if not (isinstance(node, yaml.SequenceNode) and len(node.value) == 1 and isinstance(node.value[0], yaml.SequenceNode)):
        raise yaml.constructor.ConstructorError(
            None, None, "an OrderedDict tag must hold one list of [key, value] pairs", node.start_mark
        )
    pairs = loader.construct_sequence(node.value[0], deep=True)
    if not all(isinstance(pair, list) and len(pair) == 2 for pair in pairs):
        raise yaml.constructor.ConstructorError(None, None, "an OrderedDict tag must hold [key, value] pairs", node.start_mark)
    return dict(pairs)


RunConfigLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)


def read_run_config(config_file: Path) -> dict[str, Any]:
    """A run's ``config.yml`` as a dict, read without executing anything (clear error otherwise)."""
    try:
        with Path(config_file).open() as file:
            config = yaml.load(file, Loader=RunConfigLoader)
    except yaml.YAMLError as error:
        raise ValueError(f"{config_file} is not a config this sgpo reads safely: {error}") from None
    if not isinstance(config, dict):
        raise ValueError(f"{config_file} does not hold a mapping of hyper-parameters")
    return config


def saved_latent_wrapper(steer_run: Path, env_id: str) -> dict[str, Any]:
    """The latent wrapper's arguments recorded in a steer run's config.yml."""
    check_run_env(steer_run, env_id)
    config_file = Path(steer_run) / env_name(env_id) / "config.yml"
    if not config_file.is_file():
        raise FileNotFoundError(f"{steer_run} is not a steer run: {config_file} is missing")
    config = read_run_config(config_file)
    for wrapper in config.get("vec_env_wrapper") or []:
        if isinstance(wrapper, dict) and LATENT_WRAPPER in wrapper:
            return dict(wrapper[LATENT_WRAPPER])
    raise ValueError(f"{steer_run} is not a steer run: its config.yml has no {LATENT_WRAPPER}")


def controller_from_steer_run(steer_run: Path, env_id: str, trust: bool = False) -> tuple[SteerGenPO, dict[str, Any]]:
    """The SteerGenPO controller of a finished (or checkpointed) steer run (its latent PPO and its frozen
    base), and the latent wrapper's recorded arguments (``base``, ``base_normalization``, ...).

    :param trust: load a base outside the run's log folder, or one without a recorded SHA-256 (``check_trusted_base``)
    """
    steer_run = Path(steer_run)
    wrapper = saved_latent_wrapper(steer_run, env_id)
    for key in ("base", "base_normalization"):  # `sgpo steer` records absolute paths; a relative one is the run folder's
        if wrapper.get(key) is not None and not Path(wrapper[key]).is_absolute():
            wrapper[key] = str(steer_run / wrapper[key])
    if not isinstance(wrapper.get("base"), str):
        raise ValueError(f"{steer_run}: its config.yml names no base model of the latent wrapper")
    check_trusted_base(steer_run, wrapper, trust)
    latent_model = run_model(steer_run, env_id)
    base = load_frozen_genpo(wrapper["base"], "cpu", wrapper.get("base_sha256"))
    controller = SteerGenPO(
        base=base,
        latent=latent_model,
        base_normalization=wrapper.get("base_normalization"),
        latent_normalization=run_vecnormalize(steer_run, env_id, latent_model),
        latent_bound=wrapper.get("latent_bound"),
        device="cpu",
    )
    return controller, wrapper
