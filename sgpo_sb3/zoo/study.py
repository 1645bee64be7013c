"""Multi-seed studies: tasks x methods x seeds x settings, run as cells on the train / steer / eval pieces.

A study file (YAML, see ``studies/``) names the tasks, the methods (``ppo``, ``genpo``, ``steergenpo``),
the seeds, the budgets and optional setting sweeps, as overrides of the project's zoo configs::

    study: paper_tables
    tasks: [Hopper-v5, HalfCheetah-v5]
    seeds: [0, 1, 2]
    task_seeds: {HalfCheetah-v5: [0, 1]}   # optional: other seeds for some tasks
    episodes: 10                # evaluation episodes per latent rule, seeds eval_seed .. eval_seed + 9
    eval_seed: 1000
    eval_env_kwargs: {HalfCheetah-v5: {forward_reward_weight: 1.0}}   # optional: gym.make kwargs of a task's evaluation
    methods:
      ppo: {n_timesteps: 150000, eval_at: [100000]}
      genpo: {n_timesteps: 100000}
      steergenpo:
        n_timesteps: 50000
        settings: {latent_penalty: 0.001}
        sweep: {latent_init_std: [0.01, 0.1]}

A cell is one training run (task, method, seed, settings) followed by its evaluation; a steergenpo cell
steers the genpo cell of its task and seed. Cells run as worker processes (one torch thread each). Each
finished cell writes ``<results>/cells/<cell>.json``; a rerun skips those and resumes interrupted runs
from their checkpoints. Run folders (checkpoints, monitor files) live under ``--runs-folder``, keyed by
the cell's effective configuration, so studies that need the same base share it. The results folder's
``study.json`` records every cell's effective configuration (the zoo entry and defaults it resolves to): a
rerun after a zoo config changed is refused, naming the cells and the settings that changed.
"""

import hashlib
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sgpo_sb3.common.files import atomic_write
from sgpo_sb3.steer.latent_mdp import check_latent_setting
from sgpo_sb3.steer.steer_genpo import LATENT_RULES, LatentRule
from sgpo_sb3.steer.validation import MAX_VALIDATION_EPISODES, VALIDATION_SEED
from sgpo_sb3.zoo.configs import (
    LITERAL_KEYS,
    MAX_TIMESTEPS,
    algorithm_arguments,
    algorithm_class,
    check_checkpoint_count,
    check_hyperparameter_value,
    check_net_arch,
    env_config,
    policy_arguments,
)
from sgpo_sb3.zoo.literals import ACTIVATIONS, LiteralError, NoAliases, parse_literal
from sgpo_sb3.zoo.runs import env_name

# In the order a task and seed's cells run: the GenPO base first (the longest run, which its steergenpo cell waits
# for), then stage 2 as soon as it can. ppo_zoo: PPO with rl-zoo3's packaged tuned hyper-parameters.
METHODS = ("genpo", "steergenpo", "ppo", "ppo_zoo")
STUDY_KEYS = {"study", "description", "tasks", "seeds", "task_seeds", "episodes", "eval_seed", "eval_env_kwargs", "methods"}
METHOD_KEYS = {"n_timesteps", "eval_at", "settings", "sweep", "validation"}
# Evaluation rules per method: one protocol (same episodes, same episode seeds) for every cell.
RULES = {
    "ppo": ("deterministic",),
    "ppo_zoo": ("deterministic",),
    "genpo": (LatentRule.RANDOM.value, LatentRule.ZERO.value),
    "steergenpo": LATENT_RULES,
}
# a steergenpo cell with methods.steergenpo.validation: the controller selected on validation, evaluated beside the rules
VALIDATED_RULE = "validated"
# Named settings that are not plain hyper-parameters of the algorithm.
WRAPPER_SETTINGS = ("latent_penalty", "latent_bound")  # arguments of the latent wrapper (stage 2)
POLICY_SETTING = "policy_kwargs."  # prefix: one entry of policy_kwargs, e.g. policy_kwargs.latent_std
LATENT_INIT_STD = "latent_init_std"  # stage 2's initial latent std: policy_kwargs log_std_init = ln(std)
WARM_START = "warm_start"  # true: stage 2 starts from the frozen GenPO (the sgpo_sb3.LatentWarmStart callback)
WARM_START_CALLBACK = "sgpo_sb3.LatentWarmStart"


IN_USE_EXIT = 75  # a cell worker's exit code when another study holds its cell (EX_TEMPFAIL: try again later)


class StudyError(ValueError):
    """A study file or results folder that cannot be run; the message names the offending entry."""


@dataclass(frozen=True)
class Cell:
    """One training run and its evaluation.

    :param task: env id
    :param method: ``ppo``, ``genpo`` or ``steergenpo``
    :param seed: training seed
    :param n_timesteps: env steps of this run (a steergenpo cell: stage 2 only)
    :param settings: the cell's overrides of the zoo config (fixed settings and the sweep's values)
    :param eval_at: further checkpoints (env steps) evaluated besides the final model (ppo)
    :param base: the genpo cell a steergenpo cell steers
    :param validation_episodes: a steergenpo cell also evaluates its validated controller (the best of step 0 and its
        checkpoints on this many validation episodes, :mod:`sgpo_sb3.steer.validation`); None: the last model only
    """

    task: str
    method: str
    seed: int
    n_timesteps: int
    settings: tuple[tuple[str, Any], ...] = ()
    eval_at: tuple[int, ...] = ()
    base: "Cell | None" = None
    swept: tuple[str, ...] = field(default=(), compare=False)
    validation_episodes: int | None = field(default=None, compare=False)  # evaluation only: not part of the run's key

    @property
    def name(self) -> str:
        """File-safe, human-readable id: ``Hopper-v5__steergenpo__latent_init_std=0.1__seed0``."""
        swept = dict(self.settings)
        parts = [env_name(self.task), self.method, *(f"{key}={swept[key]}" for key in self.swept), f"seed{self.seed}"]
        return "__".join(re.sub(r"[^A-Za-z0-9_.=+-]", "-", part) for part in parts)

    def key(self) -> str:
        """Hash of everything that determines the run: its effective config entry, budget, seed and base."""
        payload = {
            "task": self.task,
            "method": self.method,
            "seed": self.seed,
            "n_timesteps": self.n_timesteps,
            "config": effective_config(self),
            "base": None if self.base is None else self.base.key(),
        }
        return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:12]

    def run_folder(self, runs_folder: Path) -> Path:
        """rl-zoo3 log folder of this run (``<runs>/<task>/<method>/<seed>-<key>``)."""
        return Path(runs_folder) / env_name(self.task) / self.method / f"seed{self.seed}-{self.key()}"


@dataclass(frozen=True)
class Study:
    """A validated study file."""

    name: str
    path: Path
    spec: dict[str, Any]
    cells: tuple[Cell, ...]
    episodes: int
    eval_seed: int
    # task -> gym.make kwargs of every evaluation episode of its cells (e.g. a legged task's full command ranges,
    # command_curriculum False, where training follows a curriculum); tasks not named evaluate as gym.make(task)
    eval_env_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)

    def fingerprint(self) -> str:
        """What makes two study files the same study: the validated spec, comments and order aside."""
        return hashlib.sha256(json.dumps(self.spec, sort_keys=True).encode()).hexdigest()


def _fail(path: Path, message: str) -> StudyError:
    return StudyError(f"{path}: {message}")


def _integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _positive_budget(path: Path, where: str, value: Any) -> int:
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if not _integer(value) or not 1 <= value <= MAX_TIMESTEPS:
        raise _fail(path, f"{where} must be a whole number of env steps in [1, {MAX_TIMESTEPS:g}], got {value!r}")
    return value


class StudyLoader(NoAliases, yaml.SafeLoader):
    """yaml.safe_load that refuses a mapping with a key given twice (YAML would keep the last one silently) and
    aliases."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _positive_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0


def check_setting(path: Path, method: str, key: str, value: Any) -> None:
    """Refuse a setting that the method's config has no place for, naming it."""
    if key in (WARM_START, LATENT_INIT_STD, *WRAPPER_SETTINGS):
        _check_steering_setting(path, method, key, value)
    elif key.startswith(POLICY_SETTING):
        _check_policy_setting(path, method, key, value)
    else:
        _check_algorithm_setting(path, method, key, value)


def _check_steering_setting(path: Path, method: str, key: str, value: Any) -> None:
    """Stage 2's own settings: the warm start, the initial latent std and the latent wrapper's."""
    if key == WARM_START:
        if method != "steergenpo" or not isinstance(value, bool):
            raise _fail(path, f"setting {key!r} is true or false, for steergenpo only (got {value!r} for {method})")
    elif key == LATENT_INIT_STD:
        if method != "steergenpo":
            raise _fail(path, f"setting {key!r} is stage 2's initial latent std (steergenpo only), not a {method} setting")
        if not _positive_number(value):
            raise _fail(path, f"setting {key} must be a positive number, got {value!r}")
    else:
        if method != "steergenpo":
            raise _fail(path, f"setting {key!r} belongs to the latent wrapper (steergenpo only), not to {method}")
        try:
            check_latent_setting(key, value)
        except ValueError as error:
            raise _fail(path, f"setting {error}") from None


def _check_policy_setting(path: Path, method: str, key: str, value: Any) -> None:
    """``policy_kwargs.<name>``: an argument of the method's policy class."""
    name = key[len(POLICY_SETTING) :]
    if name not in policy_arguments(method):
        policy = "GenPOPolicy" if method == "genpo" else "ActorCriticPolicy"
        raise _fail(path, f"unknown setting {key!r} for {method}: {name!r} is not an argument of {policy}")
    if name == "activation_fn" and not (isinstance(value, str) and value in ACTIVATIONS):
        raise _fail(path, f"setting {key} names a torch.nn activation, one of {sorted(ACTIVATIONS)}; got {value!r}")
    if name == "net_arch":
        try:
            check_net_arch(value, f"setting {key}")
        except ValueError as error:
            raise _fail(path, str(error)) from None
    if name.endswith("_class"):  # features_extractor_class, optimizer_class: classes, which a study file cannot give
        raise _fail(path, f"setting {key}: a class cannot be set from a study file (set it in a zoo config you trust)")


DEVICES = ("auto", "cpu", "cuda", "mps")


def _check_algorithm_setting(path: Path, method: str, key: str, value: Any) -> None:
    """A constructor argument of the method's algorithm, with the value checks of the zoo configs and the training
    commands: names only of trusted classes of their kind, schedules as numbers or ``lin_<number>``, a device this
    machine has, a writable TensorBoard folder; so every setting a study accepts trains."""
    algorithm = algorithm_class(method)
    known = algorithm_arguments(algorithm) - {"policy", "seed"}  # a study sets the seed; the policy is the method's
    _check_setting_value(path, key, value)
    if key in LITERAL_KEYS and isinstance(value, str):
        try:
            parse_literal(value)
        except LiteralError as error:
            raise _fail(path, f"setting {key}: {error}") from None
    try:
        check_hyperparameter_value(key, value, f"setting {key}")
    except ValueError as error:
        raise _fail(path, str(error)) from None
    if key not in known:
        raise _fail(
            path,
            f"unknown setting {key!r} for {method} ({algorithm.__name__}); known: {sorted(known)} and "
            f"{sorted({LATENT_INIT_STD, WARM_START, *WRAPPER_SETTINGS, POLICY_SETTING + '<name>'})}",
        )


def _check_setting_value(path: Path, key: str, value: Any) -> None:
    from sgpo_sb3.zoo.names import check_names

    if key == "policy_kwargs" and not isinstance(value, str):
        raise _fail(path, 'setting policy_kwargs is a string ("dict(...)"), or set entries as policy_kwargs.<name>')
    try:
        check_names({key: value}, f"setting {key}")
    except ValueError as error:
        raise _fail(path, str(error)) from None
    if key == "device":
        _check_device(path, value)
    if key == "tensorboard_log" and value is not None:
        folder = Path(str(value))
        parent = next((p for p in (folder, *folder.parents) if p.exists()), Path("."))
        if not (parent.is_dir() and os.access(parent, os.W_OK)) or str(folder).startswith(("/proc", "/sys", "/dev")):
            raise _fail(path, f"setting tensorboard_log {value!r} is not a folder sgpo can write")


def _check_device(path: Path, value: Any) -> None:
    import torch as th

    name, _, index = str(value).partition(":")
    if name not in DEVICES or (index and not index.isdigit()):
        raise _fail(path, f"setting device {value!r}: one of {DEVICES}, or cuda:<index>")
    if name == "cuda" and index and int(index) >= th.cuda.device_count():
        raise _fail(path, f"setting device {value!r}: this machine has {th.cuda.device_count()} CUDA device(s)")


def load_study(path: Path) -> Study:
    """Read and validate a study file; every problem is a StudyError naming the entry, before anything runs."""
    path = Path(path)
    spec = _read_spec(path)
    name, tasks, seeds, task_seeds = _check_grid(path, spec)
    episodes = spec.get("episodes", 10)
    if not _integer(episodes) or episodes < 1:
        raise _fail(path, f"episodes must be an integer >= 1, got {episodes!r}")
    eval_seed = spec.get("eval_seed", 1000)
    if not _integer(eval_seed) or eval_seed < 0:
        raise _fail(path, f"eval_seed must be an integer >= 0, got {eval_seed!r}")
    if eval_seed < VALIDATION_SEED + MAX_VALIDATION_EPISODES and VALIDATION_SEED < eval_seed + episodes:
        raise _fail(
            path,
            f"eval_seed {eval_seed}..{eval_seed + episodes - 1} overlaps the validation start states "
            f"{VALIDATION_SEED}..{VALIDATION_SEED + MAX_VALIDATION_EPISODES - 1} (stage 2 selects on those)",
        )
    eval_env_kwargs = _eval_env_kwargs(path, spec.get("eval_env_kwargs"), tasks)
    methods = spec["methods"]
    if not isinstance(methods, dict) or not methods:
        raise _fail(path, "methods must map method names (ppo, genpo, steergenpo) to their budgets")
    for method in methods:
        if method not in METHODS:
            raise _fail(path, f"unknown method {method!r}; known: {list(METHODS)}")
    if "steergenpo" in methods and "genpo" not in methods:
        raise _fail(path, "method steergenpo steers a frozen genpo base: the study needs a genpo entry too")
    plans = {method: _method_plan(path, method, entry, "steergenpo" in methods) for method, entry in methods.items()}
    for task in tasks:
        for method in plans:
            try:
                env_config(method, task)
            except ValueError as error:
                raise _fail(path, f"unknown task {task!r} for {method}: {error}") from None
    cells = _cells(tasks, seeds, task_seeds, plans)
    for cell in cells:
        config = effective_config(cell)  # a setting the config cannot take (e.g. policy_kwargs not a dict) fails here
        save_freq = math.gcd(cell.n_timesteps, *cell.eval_at) if cell.eval_at else max(cell.n_timesteps // 10, 1)
        try:
            check_checkpoint_count(config, {}, cell.n_timesteps, save_freq)  # as the cell's training will
        except ValueError as error:
            raise _fail(path, f"{cell.name}: {error}") from None
    normalized = {
        "study": name,
        "tasks": tasks,
        "seeds": seeds,
        "episodes": episodes,
        "eval_seed": eval_seed,
        "methods": plans,
    }
    if task_seeds:
        normalized["task_seeds"] = task_seeds
    if eval_env_kwargs:
        normalized["eval_env_kwargs"] = eval_env_kwargs
    return Study(name, path, normalized, tuple(cells), episodes, eval_seed, eval_env_kwargs)


def _eval_env_kwargs(path: Path, spec: Any, tasks: list[str]) -> dict[str, dict[str, Any]]:
    """``eval_env_kwargs`` checked: a mapping of the study's tasks to keyword arguments their env takes (each task
    built once with them, so a misspelt argument fails here, before anything runs)."""
    if spec is None:
        return {}
    import gymnasium as gym

    import sgpo_envs  # noqa: F401  (registers the project's tasks)

    if not isinstance(spec, dict) or not all(isinstance(kwargs, dict) for kwargs in spec.values()):
        raise _fail(path, f"eval_env_kwargs must map tasks to mappings of env arguments, got {spec!r}")
    for task, kwargs in spec.items():
        if task not in tasks:
            raise _fail(path, f"eval_env_kwargs names {task!r}, which is not one of the study's tasks {tasks}")
        try:
            gym.make(task, **kwargs).close()
        except Exception as error:  # the env's own message (an unexpected keyword, a value out of range) names it
            raise _fail(path, f"eval_env_kwargs.{task}: {type(error).__name__}: {error}") from None
    return {task: dict(kwargs) for task, kwargs in spec.items() if kwargs}


def _read_spec(path: Path) -> dict[str, Any]:
    """The study file as a mapping with only known keys and every required one."""
    if not path.is_file():
        raise StudyError(f"study file {path} does not exist")
    try:
        with path.open() as file:
            spec = yaml.load(file, Loader=StudyLoader)
    except yaml.YAMLError as error:
        raise _fail(path, f"not a study file sgpo reads (plain YAML, no tags, no repeated keys): {error}") from None
    if not isinstance(spec, dict):
        raise _fail(path, "a study file is a mapping with the keys study, tasks, seeds, methods")
    unknown = sorted(set(spec) - STUDY_KEYS)
    if unknown:
        raise _fail(path, f"unknown key(s) {unknown}; known: {sorted(STUDY_KEYS)}")
    for required in ("study", "tasks", "seeds", "methods"):
        if required not in spec:
            raise _fail(path, f"missing key {required!r}")
    return spec


def _check_grid(path: Path, spec: dict[str, Any]) -> tuple[str, list[str], list[int], dict[str, list[int]]]:
    """(name, tasks, seeds, per-task seeds) of a study file, each checked."""
    name = spec["study"]
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise _fail(path, f"study must be a name of letters, digits, '_', '.', '-', got {name!r}")
    seeds = spec["seeds"]
    if not isinstance(seeds, list) or not seeds or not all(_integer(s) for s in seeds):
        raise _fail(path, f"seeds must be a non-empty list of integers, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise _fail(path, f"seeds has repeats: {seeds}")
    tasks = spec["tasks"]
    if not isinstance(tasks, list) or not tasks or not all(isinstance(t, str) for t in tasks):
        raise _fail(path, f"tasks must be a non-empty list of env ids, got {tasks!r}")
    if len(set(tasks)) != len(tasks):
        raise _fail(path, f"tasks has repeats: {tasks}")
    task_seeds = spec.get("task_seeds") or {}
    if not isinstance(task_seeds, dict) or not all(isinstance(task, str) for task in task_seeds):
        raise _fail(path, f"task_seeds must map tasks to their own seed lists, got {task_seeds!r}")
    for task, own in task_seeds.items():
        if task not in tasks:
            raise _fail(path, f"task_seeds names {task!r}, which is not one of the study's tasks {tasks}")
        if not isinstance(own, list) or not own or not all(_integer(s) for s in own) or len(set(own)) != len(own):
            raise _fail(path, f"task_seeds.{task} must be a non-empty list of distinct integers, got {own!r}")
    return name, tasks, seeds, task_seeds


def _method_plan(path: Path, method: str, entry: Any, with_stage_two: bool) -> dict[str, Any]:
    """A method's entry checked: its budget, checkpoints to evaluate, fixed settings and sweep."""
    entry = entry or {}
    if not isinstance(entry, dict):
        raise _fail(path, f"methods.{method} must be a mapping, got {entry!r}")
    unknown = sorted(set(entry) - METHOD_KEYS)
    if unknown:
        raise _fail(path, f"unknown key(s) {unknown} in methods.{method}; known: {sorted(METHOD_KEYS)}")
    if "n_timesteps" not in entry:
        raise _fail(path, f"methods.{method} needs n_timesteps")
    budget = _positive_budget(path, f"methods.{method}.n_timesteps", entry["n_timesteps"])
    eval_at = entry.get("eval_at", [])
    if not isinstance(eval_at, list):
        raise _fail(path, f"methods.{method}.eval_at must be a list of env steps")
    eval_at = [_positive_budget(path, f"methods.{method}.eval_at", steps) for steps in eval_at]
    if any(steps >= budget for steps in eval_at):
        raise _fail(path, f"methods.{method}.eval_at {eval_at} must be below its n_timesteps {budget}")
    validation = _validation_plan(path, method, entry.get("validation"))
    settings = entry.get("settings") or {}
    sweep = entry.get("sweep") or {}
    if not isinstance(settings, dict) or not isinstance(sweep, dict):
        raise _fail(path, f"methods.{method}.settings and .sweep must be mappings")
    if method == "genpo" and sweep and with_stage_two:
        raise _fail(path, "a sweep over genpo settings would give each steergenpo cell several bases: sweep stage 2 instead")
    for key, value in settings.items():
        check_setting(path, method, key, value)
    for key, values in sweep.items():
        if not isinstance(values, list) or not values:
            raise _fail(path, f"methods.{method}.sweep.{key} must be a non-empty list of values")
        if key in settings:
            raise _fail(path, f"{key} is both a fixed setting and swept in methods.{method}")
        for value in values:
            check_setting(path, method, key, value)
    plan = {"n_timesteps": budget, "eval_at": eval_at, "settings": settings, "sweep": sweep}
    return plan if validation is None else {**plan, "validation": validation}


def _validation_plan(path: Path, method: str, validation: Any) -> dict[str, int] | None:
    """``methods.steergenpo.validation``: ``{episodes: N}`` (stage 2's checkpoint selection on validation start states)."""
    if validation is None:
        return None
    if method != "steergenpo":
        raise _fail(path, f"methods.{method}.validation: only stage 2 (steergenpo) selects a checkpoint on validation")
    if not isinstance(validation, dict) or set(validation) != {"episodes"}:
        raise _fail(path, f"methods.steergenpo.validation must be {{episodes: N}}, got {validation!r}")
    episodes = validation["episodes"]
    if not _integer(episodes) or not 1 <= episodes <= MAX_VALIDATION_EPISODES:
        raise _fail(path, f"methods.steergenpo.validation.episodes must be an integer in [1, {MAX_VALIDATION_EPISODES}]")
    return {"episodes": episodes}


def _cells(
    tasks: list[str], seeds: list[int], task_seeds: dict[str, list[int]], plans: dict[str, dict[str, Any]]
) -> list[Cell]:
    """Every (task, seed, method, sweep value) cell; a steergenpo cell steers the genpo cell of its task and seed."""
    cells = []
    for task in tasks:
        for seed in task_seeds.get(task, seeds):
            base: Cell | None = None
            for method in sorted(plans, key=METHODS.index):
                plan = plans[method]
                swept = tuple(sorted(plan["sweep"]))
                for combo in _combinations([(key, plan["sweep"][key]) for key in swept]):
                    settings = tuple(sorted({**plan["settings"], **dict(combo)}.items()))
                    steered = base if method == "steergenpo" else None  # a PPO cell trains from scratch: no base
                    validation = plan.get("validation", {}).get("episodes")
                    cell = Cell(
                        task, method, seed, plan["n_timesteps"], settings, tuple(plan["eval_at"]), steered, swept, validation
                    )
                    if method == "genpo":
                        base = cell
                    cells.append(cell)
    return cells


def _combinations(axes: list[tuple[str, list[Any]]]) -> list[tuple[tuple[str, Any], ...]]:
    combos: list[tuple[tuple[str, Any], ...]] = [()]
    for key, values in axes:
        combos = [(*combo, (key, value)) for combo in combos for value in values]
    return combos


# --- the cell's config: zoo config entry with the cell's settings applied ---------------------------------


def _with_policy_kwargs(policy_kwargs: Any, updates: dict[str, Any]) -> str:
    """rl-zoo3's policy_kwargs string with entries replaced: ``dict(<old>, key=value, ...)`` (later keys win)."""
    if policy_kwargs is None:
        policy_kwargs = "dict()"
    if not isinstance(policy_kwargs, str):
        policy_kwargs = repr(policy_kwargs)
    rendered = {key: f"nn.{value}" if key == "activation_fn" else repr(value) for key, value in updates.items()}
    return f"dict({policy_kwargs}, " + ", ".join(f"{key}={value}" for key, value in rendered.items()) + ")"


def split_settings(cell: Cell) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """(hyper-parameters, policy_kwargs entries, latent wrapper arguments) of the cell's settings."""
    hyperparams, policy_kwargs, wrapper = {}, {}, {}
    for key, value in cell.settings:
        if key == WARM_START:  # the callback added to (or taken out of) the config's callback list
            callbacks = env_config(cell.method, cell.task).get("callback") or []
            callbacks = [c for c in (callbacks if isinstance(callbacks, list) else [callbacks]) if c != WARM_START_CALLBACK]
            hyperparams["callback"] = [*callbacks, WARM_START_CALLBACK] if value else callbacks
        elif key == LATENT_INIT_STD:
            policy_kwargs["log_std_init"] = math.log(value)
        elif key in WRAPPER_SETTINGS:
            wrapper[key] = value
        elif key.startswith(POLICY_SETTING):
            policy_kwargs[key[len(POLICY_SETTING) :]] = value
        else:
            hyperparams[key] = value
    return hyperparams, policy_kwargs, wrapper


def effective_config(cell: Cell) -> dict[str, Any]:
    """The zoo config entry of the cell with its settings applied (what its run is trained with)."""
    config = dict(env_config(cell.method, cell.task))
    hyperparams, policy_kwargs, wrapper = split_settings(cell)
    config.update(hyperparams)
    if policy_kwargs:
        config["policy_kwargs"] = _with_policy_kwargs(config.get("policy_kwargs"), policy_kwargs)
    if wrapper:
        from sgpo_sb3.zoo.steering import latent_wrapper_with

        config["vec_env_wrapper"] = latent_wrapper_with(config.get("vec_env_wrapper"), wrapper)
    config["n_timesteps"] = cell.n_timesteps
    return config


def _json_form(value: Any) -> Any:
    """A parsed literal as JSON data: activation classes as ``nn.<Name>``, tuples as lists."""
    if isinstance(value, type):
        return f"nn.{value.__name__}"
    if isinstance(value, dict):
        return {str(key): _json_form(element) for key, element in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_form(element) for element in value]
    return value


def comparable_config(config: dict[str, Any]) -> dict[str, Any]:
    """A cell's configuration in the form two runs are compared in: ``policy_kwargs`` parsed (two strings that
    write the same dict compare equal) and the latent wrapper's own arguments (``latent_wrapper``) in place of the
    ``vec_env_wrapper`` list. Takes an effective config or the ``config`` a cell's result file recorded."""
    from sgpo_sb3.zoo.steering import BASE_ARGUMENTS, LATENT_WRAPPER

    comparable = {key: value for key, value in config.items() if key != "vec_env_wrapper"}
    if isinstance(comparable.get("policy_kwargs"), str):
        try:
            comparable["policy_kwargs"] = _json_form(parse_literal(comparable["policy_kwargs"]))
        except LiteralError as error:
            raise StudyError(f"policy_kwargs: {error}") from None
    if isinstance(comparable.get("latent_wrapper"), dict):  # a result file's record: the same base arguments left out
        comparable["latent_wrapper"] = {k: v for k, v in comparable["latent_wrapper"].items() if k not in BASE_ARGUMENTS}
    if config.get("vec_env_wrapper"):
        for wrapper in config["vec_env_wrapper"]:
            if isinstance(wrapper, dict) and LATENT_WRAPPER in wrapper:
                kwargs = wrapper[LATENT_WRAPPER] or {}
                comparable["latent_wrapper"] = {k: v for k, v in kwargs.items() if k not in BASE_ARGUMENTS}
    return json.loads(json.dumps(comparable, sort_keys=True, default=str))


def config_changes(recorded: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """``key: old -> new`` for every setting that differs between two comparable configs."""
    return [
        f"{key}: {recorded.get(key, '<unset>')!r} -> {current.get(key, '<unset>')!r}"
        for key in sorted(set(recorded) | set(current))
        if recorded.get(key) != current.get(key)
    ]


# --- results folder -----------------------------------------------------------------------------------------


def cell_result_path(results_folder: Path, cell: Cell) -> Path:
    return Path(results_folder) / "cells" / f"{cell.name}.json"


def drifted_cells(study: Study, results_folder: Path) -> list[str]:
    """The cells whose effective configuration is not what the results folder recorded for them (``study.json``'s
    ``cells``, and the ``config`` each finished cell's result file holds), each with the settings that changed."""
    results_folder = Path(results_folder)
    marker = results_folder / "study.json"
    recorded = json.loads(marker.read_text()).get("cells", {}) if marker.is_file() else {}
    problems = []
    for cell in study.cells:
        current = comparable_config(effective_config(cell))
        result_path = cell_result_path(results_folder, cell)
        sources = [("study.json", recorded.get(cell.name))]
        if result_path.is_file():
            sources.append((result_path.name, json.loads(result_path.read_text()).get("config")))
        for source, config in sources:
            if config is None:
                continue
            changes = config_changes(comparable_config(config), current)
            if changes:
                problems.append(f"{cell.name} (as {source} recorded it): " + "; ".join(changes))
                break
    return problems


def claim_results_folder(study: Study, results_folder: Path) -> None:
    """Mark ``results_folder`` as this study's (``study.json``: the spec and each cell's effective configuration),
    or refuse one made by a different study file or under zoo configs that have changed since, naming what changed."""
    results_folder = Path(results_folder)
    marker = results_folder / "study.json"
    if marker.is_file():
        recorded = json.loads(marker.read_text())
        if recorded.get("fingerprint") != study.fingerprint():
            raise StudyError(
                f"{results_folder} holds the results of a different study file (recorded in {marker}); nothing was changed. "
                "Give this study another name or --results-folder"
            )
        drifted = drifted_cells(study, results_folder)
        if drifted:
            raise StudyError(
                f"{results_folder}: the configuration of {len(drifted)} cell(s) changed since the study started (zoo_configs "
                "edited?); nothing was changed. Restore the configs, or give the study another name:\n  "
                + "\n  ".join(drifted)
            )
        if "cells" not in recorded:  # a folder from before study.json kept the cells' configs: record them now
            _write_marker(study, marker)
        return
    if results_folder.exists() and any(results_folder.iterdir()):
        raise StudyError(f"{results_folder} exists and is not a study's results folder (no study.json); nothing was changed")
    results_folder.mkdir(parents=True, exist_ok=True)
    _write_marker(study, marker)


def _write_marker(study: Study, marker: Path) -> None:
    cells = {cell.name: comparable_config(effective_config(cell)) for cell in study.cells}
    text = json.dumps({"fingerprint": study.fingerprint(), "spec": study.spec, "cells": cells}, indent=1) + "\n"
    atomic_write(marker, text)
