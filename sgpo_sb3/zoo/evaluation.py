"""The controllers of a run folder, and their evaluation on seeded episodes (the latent rules, a PPO run)."""

import csv
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import sgpo_envs  # noqa: F401  (registers the project's tasks for gym.make)
from sgpo_sb3.common.normalization import ObservationNormalizer, normalize_observation
from sgpo_sb3.steer.steer_genpo import LATENT_RULES, SteerGenPO
from sgpo_sb3.steer.validation import Controller, rollout_episodes
from sgpo_sb3.zoo.configs import algorithm_class
from sgpo_sb3.zoo.runs import env_name, run_algo, run_model, run_vecnormalize


def controller_from_model(algo: str, model_path: Path, statistics: Path | None, deterministic: bool = True) -> Controller:
    """Actions of a saved ppo or genpo model on raw observations, normalised with ``statistics`` if given.

    GenPO: ``deterministic=True`` is GenPO-zero, ``False`` GenPO-random (z ~ N(0, sigma^2 I), torch's RNG).
    """
    return controllers_from_model(algo, model_path, statistics, (deterministic,))[0]


def controllers_from_model(
    algo: str, model_path: Path, statistics: Path | None, deterministic: tuple[bool, ...]
) -> list[Controller]:
    """The controllers of one saved model, loaded once: one per ``deterministic`` flag (``controller_from_model``)."""
    model = algorithm_class(algo).load(model_path, device="cpu")
    normalizer = ObservationNormalizer.from_vecnormalize(statistics)

    def controller(flag: bool) -> Controller:
        return lambda obs: model.predict(normalize_observation(normalizer, obs), deterministic=flag)[0]

    return [controller(flag) for flag in deterministic]


def rule_controller(steered: SteerGenPO, rule: str) -> Controller:
    """The deterministic controller of one latent rule of a SteerGenPO (the rule set on each call, so that the
    controllers of several rules can share one loaded model)."""

    def act(obs: np.ndarray) -> np.ndarray:
        steered.latent_rule = rule
        return steered.predict(obs, deterministic=True)[0]

    return act


def rule_label(algo: str, rule: str) -> str:
    """A controller's label: ``ppo``; ``genpo-zero``, ``genpo-random``; ``steergenpo`` (the steer rule) or
    ``steergenpo-zero``, ``steergenpo-random``."""
    return algo if rule in ("deterministic", "steer") else f"{algo}-{rule}"


def controller_file(run: Path, env_id: str, every_rule: bool = False, checkpoint_steps: int | None = None) -> Path:
    """The file ``controllers_of_run`` measures: a steergenpo run's bundle where it has one (unless ``every_rule``),
    else the run's model (``run_model``: its final zip, an unfinished run's newest checkpoint, or a ppo or genpo run's
    checkpoint of ``checkpoint_steps`` env steps)."""
    from sgpo_sb3.zoo.steering import BUNDLE_FILE

    steer = run_algo(Path(run)) == "steergenpo"
    if steer and checkpoint_steps is not None:
        raise ValueError(f"{run} is a steer run: its deployed controller is its validation's choice among its checkpoints")
    bundle = Path(run) / BUNDLE_FILE
    if not every_rule and steer and bundle.is_file():
        return bundle
    return run_model(Path(run), env_id, checkpoint_steps)


def controllers_of_run(
    run: Path, env_id: str, trust: bool = False, every_rule: bool = False, checkpoint_steps: int | None = None
) -> dict[str, Controller]:
    """The deterministic controllers of one run folder, by label (``rule_label``): a ppo run's policy; a genpo run's
    zero and random latent rules; a steergenpo run's deployed controller, its bundle (``steergenpo.zip``: what
    validation chose, or the last model), or without one its last model steered; with ``every_rule``, the last
    model's three latent rules on its frozen generator (what the studies and ``sgpo eval`` compare).

    :param trust: load a steer run's base outside its log folder, or one without a recorded SHA-256
    :param checkpoint_steps: a ppo or genpo run: its checkpoint of this many env steps instead of its model
    """
    run = Path(run)
    if not run.is_dir():
        raise FileNotFoundError(f"run folder {run} does not exist")
    recorded = [p.name for p in run.iterdir() if p.is_dir() and (p / "config.yml").is_file()]
    if recorded and env_name(env_id) not in recorded:
        raise ValueError(f"run {run} was made for another env ({', '.join(recorded)}), not {env_id}")
    algo = run_algo(run)
    if algo == "steergenpo":
        from sgpo_sb3.zoo.steering import BUNDLE_FILE, controller_from_steer_run

        if (measured := controller_file(run, env_id, every_rule, checkpoint_steps)).name == BUNDLE_FILE:
            deployed = SteerGenPO.load(measured, device="cpu")
            return {algo: rule_controller(deployed, deployed.latent_rule)}
        steered = controller_from_steer_run(run, env_id, trust)[0]
        rules = LATENT_RULES if every_rule else ("steer",)
        return {rule_label(algo, rule): rule_controller(steered, rule) for rule in rules}
    if algo not in ("ppo", "genpo"):
        raise ValueError(
            f"{run} is a {algo!r} run (its args.yml, or the folder it lies in): not ppo, genpo or steergenpo (a run folder "
            "of an rl-zoo3 log is <log>/<algo>/<ENV>_<id>)"
        )
    model = controller_file(run, env_id, checkpoint_steps=checkpoint_steps)
    statistics = run_vecnormalize(run, env_id, model)
    if algo == "ppo":
        return {"ppo": controller_from_model("ppo", model, statistics)}
    zero, random = controllers_from_model("genpo", model, statistics, (True, False))
    return {rule_label(algo, "zero"): zero, rule_label(algo, "random"): random}


def controllers_of_runs(runs: list[Path], env_id: str, trust: bool = False) -> tuple[dict[str, Controller], dict[str, str]]:
    """Every controller of every run (``controllers_of_run``), a label taken twice named with its run folder; and the
    run folder of each label (what a result file records)."""
    controllers: dict[str, Controller] = {}
    sources: dict[str, str] = {}
    for run in runs:
        for label, controller in controllers_of_run(run, env_id, trust).items():
            label = label if label not in controllers else f"{label} ({Path(run).name})"
            controllers[label], sources[label] = controller, str(run)
    return controllers, sources


def run_episodes(
    controller: Controller,
    env_id: str,
    episodes: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    wrap: Callable[[gym.Env], gym.Env] | None = None,
) -> dict[str, Any]:
    """Mean/std of the env return, mean action smoothness ||a_t - a_{t-1}||^2 and each episode's return.

    Episode i is reset with seed ``seed + i``, so every controller meets the same initial states.
    ``env_kwargs`` go to ``gym.make`` and ``wrap`` around its env (a run's recorded ``--env-kwargs`` and
    ``env_wrapper``: the task as it trained on it).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    env = gym.make(env_id, **(env_kwargs or {}))
    env = env if wrap is None else wrap(env)
    try:
        returns, smoothness = rollout_episodes(controller, env, episodes, seed)
    finally:
        env.close()
    figures: dict[str, Any] = {
        "mean": float(np.mean(returns)),
        "std": float(np.std(returns)),
        "smoothness": float(np.mean(smoothness)),
        "episodes": episodes,
        "returns": returns,
    }
    return figures


def format_table(results: dict[str, dict[str, float]], title: str) -> str:
    lines = [title, f"{'rule':<8} {'return mean':>12} {'return std':>11} {'||a_t - a_t-1||^2':>18}"]
    for rule, figures in results.items():
        lines.append(f"{rule:<8} {figures['mean']:>12.2f} {figures['std']:>11.2f} {figures['smoothness']:>18.4f}")
    return "\n".join(lines)


def verdict(results: dict[str, dict[str, float]]) -> list[str]:
    """Plain statements of how the rules compare in this run (nothing hidden)."""
    notes = []
    if "random" in results and "zero" in results and results["random"]["mean"] >= results["zero"]["mean"]:
        notes.append("note: the random latent rule did not fall below the zero rule in this run")
    if "steer" in results and "zero" in results:
        gain = results["steer"]["mean"] - results["zero"]["mean"]
        word = "improved on" if gain >= 0 else "did NOT improve on"
        notes.append(f"steer {word} zero by {gain:+.2f} return")
    if "deployed" in results and "zero" in results:
        gain = results["deployed"]["mean"] - results["zero"]["mean"]
        notes.append(f"the deployed controller (steergenpo.zip) is {gain:+.2f} return from zero on these episodes")
    return notes


def unique_path(path: Path) -> Path:
    """``path`` if free, else ``stem_2``, ``stem_3``, ...: results already written are never overwritten."""
    candidate, index = path, 2
    while candidate.exists():
        candidate = path.with_name(f"{path.stem}_{index}{path.suffix}")
        index += 1
    return candidate


def write_results(results: dict[str, dict[str, float]], folder: Path, stem: str = "latent_rules") -> tuple[Path, Path]:
    """Write the figures as JSON ({"random": {"mean":..., "std":...}, ...}) and CSV; returns both paths."""
    folder.mkdir(parents=True, exist_ok=True)
    json_path = unique_path(folder / f"{stem}.json")
    csv_path = json_path.with_suffix(".csv")
    json_path.write_text(json.dumps(results, indent=2) + "\n")
    with csv_path.open("w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(["rule", "mean", "std", "smoothness", "episodes"])
        for rule, figures in results.items():
            writer.writerow([rule, figures["mean"], figures["std"], figures["smoothness"], figures["episodes"]])
    return json_path, csv_path
