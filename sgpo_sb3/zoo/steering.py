"""Stage 2 on rl-zoo3: the latent wrapper's arguments for a frozen run, and the controller of a steer run."""

from pathlib import Path
from typing import Any

from sgpo_sb3.common.files import atomic_write, file_sha256
from sgpo_sb3.steer.frozen_genpo import load_frozen_genpo
from sgpo_sb3.steer.steer_genpo import SteerGenPO
from sgpo_sb3.steer.validation import VALIDATION_FILE, VALIDATION_SEED, validation_entry, validation_table
from sgpo_sb3.zoo.runs import (
    check_run_env,
    checkpoints,
    env_name,
    read_run_config,
    recorded_env_kwargs,
    recorded_env_wrapper,
    recorded_run,
    run_model,
    run_vecnormalize,
    saved_timesteps,
)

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
    """Refuse (a ValueError naming ``TRUST_FLAG``) a steer run's base that could be any file: a base model or base
    statistics outside the steer run's log folder (``<log>`` of ``<log>/steergenpo/<ENV>_<id>``), or a base without a
    recorded SHA-256. SB3 model zips and VecNormalize pickles are unpickled, so a run folder must not lead sgpo to a
    file it was not trained on."""
    if trust:
        return
    log_folder = Path(steer_run).resolve().parent.parent
    for key, what in (("base", "base"), ("base_normalization", "base statistics")):
        if wrapper.get(key) is not None and not Path(wrapper[key]).resolve().is_relative_to(log_folder):
            raise ValueError(
                f"{steer_run}: its {what} {wrapper[key]} lies outside its log folder {log_folder}; SB3 model zips and "
                f"VecNormalize pickles can run code when loaded: pass {TRUST_FLAG} if you trust it"
            )
    if not wrapper.get("base_sha256"):
        raise ValueError(
            f"{steer_run}: its config.yml records no SHA-256 of its base {wrapper['base']} (a run from before sgpo recorded "
            f"it); pass {TRUST_FLAG} if you trust the run folder"
        )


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


BUNDLE_FILE = "steergenpo.zip"  # in a steer run folder: the controller deployed (the validated one, or the last model)


def checkpoint_controller(controller: SteerGenPO, run: Path, env_id: str, latent_model: Path) -> SteerGenPO:
    """The steer run's controller with the latent actor of ``latent_model`` (a checkpoint) and its statistics."""
    return SteerGenPO(
        base=controller.base_policy,
        latent=latent_model,
        base_normalization=controller.latent_mdp.normalizer,
        latent_normalization=run_vecnormalize(run, env_id, latent_model),
        latent_bound=controller.latent_mdp.latent_bound,
        device="cpu",
    )


def steer_candidates(steer_run: Path, env_id: str) -> list[tuple[int, Path]]:
    """(env steps, model) of every checkpoint and of the final model of a steer run, oldest first: what validation
    ranks beside the zero latent."""
    found = dict(checkpoints(steer_run))
    final = Path(steer_run) / f"{env_name(env_id)}.zip"
    if final.is_file():
        found[saved_timesteps(final)] = final
    return sorted(found.items())


def validate_steer_run(steer_run: Path, env_id: str, episodes: int, trust: bool = False) -> tuple[dict[str, Any], SteerGenPO]:
    """Stage 2 checked on validation start states (:mod:`sgpo_sb3.steer.validation`): the zero latent (step 0) and
    the steered controller of every checkpoint and of the final model, each on the same ``episodes`` episodes.
    Returns the validation table (also written to ``<run>/validation.json``; a table of the same episodes and models
    already there is reused) and the winning controller (rule ``"zero"`` when no checkpoint beat the zero latent).
    The episodes run on the task as the run trained on it (its recorded ``env_kwargs`` and ``env_wrapper``)."""
    import json

    import gymnasium as gym
    import torch as th

    steer_run = Path(steer_run)
    controller, _ = controller_from_steer_run(steer_run, env_id, trust)
    candidates = steer_candidates(steer_run, env_id)
    protocol = {"episodes": episodes, "seed": VALIDATION_SEED, "models": [[steps, path.name] for steps, path in candidates]}
    env_kwargs = recorded_env_kwargs(steer_run)
    if env_kwargs:
        protocol["env_kwargs"] = env_kwargs
    wrap = recorded_env_wrapper(steer_run)
    if wrap is not None:
        protocol["env_wrapper"] = recorded_run(steer_run)[1]["env_wrapper"]
    record = steer_run / VALIDATION_FILE
    table = saved_table(record, protocol)
    if table is None:
        env = gym.make(env_id, **env_kwargs)
        env = env if wrap is None else wrap(env)
        controller.latent_rule = "zero"
        threads = th.get_num_threads()
        th.set_num_threads(1)  # single-observation inference
        try:
            entries = [validation_entry(0, "zero", deterministic(controller), env, episodes, VALIDATION_SEED)]
            for steps, model in candidates:
                steered = checkpoint_controller(controller, steer_run, env_id, model)
                entries.append(validation_entry(steps, "steer", deterministic(steered), env, episodes, VALIDATION_SEED))
        finally:
            th.set_num_threads(threads)
            env.close()
        table = {**validation_table(entries, episodes, VALIDATION_SEED), "protocol": protocol}
        atomic_write(record, json.dumps(table, indent=1) + "\n")
    selected = table["selected"]
    models = dict(candidates)
    winner = (
        controller
        if selected["rule"] == "zero"
        else checkpoint_controller(controller, steer_run, env_id, models[selected["steps"]])
    )
    winner.latent_rule = selected["rule"]
    return table, winner


def deploy_steer_run(steer_run: Path, env_id: str, validation_episodes: int | None, trust: bool = False) -> Path:
    """Write the steer run's controller to ``<run>/steergenpo.zip``: the validated winner (``validate_steer_run``,
    its table printed with a plain sentence on whether steering beat the zero latent), or with
    ``validation_episodes=None`` the paper's recipe, the last model steered with no selection. Returns the bundle."""
    from sgpo_sb3.steer.validation import format_validation, verdict_line

    steer_run = Path(steer_run)
    if validation_episodes is None:
        controller = controller_from_steer_run(steer_run, env_id, trust)[0]
        print(f"{steer_run}: the last model, steered (the paper's recipe: no validation, no selection)")
    else:
        table, controller = validate_steer_run(steer_run, env_id, validation_episodes, trust)
        print(f"{env_id}: stage 2 validated, {steer_run / VALIDATION_FILE}")
        print(format_validation(table))
        print(verdict_line(table))
    return write_steer_bundle(steer_run, controller)


def saved_table(record: Path, protocol: dict[str, Any]) -> dict[str, Any] | None:
    """The validation table in ``record`` if it was made under ``protocol`` (the same episodes, models, task), else
    None: a validation is run once per protocol."""
    if not record.is_file():
        return None
    import json

    saved = json.loads(record.read_text())
    return saved if saved.get("protocol") == protocol else None


def write_steer_bundle(steer_run: Path, controller: SteerGenPO) -> Path:
    """The deployed controller written to ``<run>/steergenpo.zip``, said in one line; returns the bundle."""
    bundle = Path(steer_run) / BUNDLE_FILE
    controller.save(bundle)
    print(f"SteerGenPO bundle: {bundle} (latent rule {controller.latent_rule!r})")
    return bundle


def deterministic(controller: SteerGenPO):
    """``controller`` as obs -> action with its deterministic rule."""
    return lambda obs: controller.predict(obs, deterministic=True)[0]
