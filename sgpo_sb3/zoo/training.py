"""Training through rl-zoo3 with the project's defaults: one typed entry, ``train(TrainSpec)``, that the ``sgpo train`` /
``sgpo steer`` commands, the pipeline and the study cells (local or Ray) build and pass. rl-zoo3's argv is built in
one place (``zoo_argv``) from the spec; hyper-parameters and the latent wrapper's settings reach the experiment
manager as values."""

import argparse
import contextlib
import dataclasses
import sys
import types
from collections.abc import Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from sgpo_sb3.steer.frozen_genpo import load_frozen_genpo
from sgpo_sb3.zoo.configs import (
    MAX_TIMESTEPS,
    check_checkpoint_count,
    check_hyperparams,
    config_path,
    env_config,
    parse_entries,
    register_algorithms,
)
from sgpo_sb3.zoo.literals import plain_data, render_literal
from sgpo_sb3.zoo.runs import env_name, latest_complete_checkpoint, recorded_run, run_lock, run_model, run_vecnormalize
from sgpo_sb3.zoo.steering import latent_wrapper_with, saved_latent_wrapper, wrappers_with_base


@dataclasses.dataclass(frozen=True)
class TrainSpec:
    """One training run.

    :param algo: ``ppo``, ``genpo``, ``steergenpo`` (stage 2) or an rl-zoo3-tuned entry (``ppo_zoo``)
    :param env_id: the Gymnasium id
    :param seed: None: rl-zoo3's (a random one), or the recorded one when resuming
    :param n_timesteps: the budget in env steps; None: the config's (resuming: the recorded one)
    :param log_folder: rl-zoo3's ``-f``: runs go to ``<log_folder>/<algo>/<ENV>_<id>``
    :param hyperparams: values set over the config's (rl-zoo3's ``-params``)
    :param base_run: stage 2: the run folder of the frozen GenPO
    :param latent_wrapper: stage 2: latent wrapper arguments over the config's (``latent_penalty``, ``latent_bound``)
    :param resume: continue this run folder from its newest complete checkpoint, with its recorded settings
    :param env_kwargs: keyword arguments of the env (rl-zoo3's ``--env-kwargs``), values
    :param save_freq: env steps between checkpoints; None: a tenth of the budget (resuming: the recorded one)
    :param eval_freq: rl-zoo3's evaluation frequency (-1: none); None: rl-zoo3's default or the recorded one
    :param eval_episodes: rl-zoo3's evaluation episodes; None as ``eval_freq``
    :param n_eval_envs: rl-zoo3's evaluation envs; None as ``eval_freq``
    :param num_threads: torch threads; None: rl-zoo3's default
    :param tensorboard_log: None: ``<log_folder>/tensorboard``
    :param progress: the progress bar; None: on a terminal
    :param storage: ``-optimize``'s Optuna storage
    :param zoo_flags: any other rl-zoo3 train flags, passed on as given
    """

    algo: str
    env_id: str
    seed: int | None = None
    n_timesteps: int | None = None
    log_folder: Path = Path("logs")
    hyperparams: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    base_run: Path | None = None
    latent_wrapper: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    resume: Path | None = None
    env_kwargs: Mapping[str, Any] | None = None
    save_freq: int | None = None
    eval_freq: int | None = None
    eval_episodes: int | None = None
    n_eval_envs: int | None = None
    num_threads: int | None = None
    tensorboard_log: str | None = None
    progress: bool | None = None
    storage: str | None = None
    zoo_flags: tuple[str, ...] = ()


# the spec's fields a resumed run takes from its args.yml where the spec does not set them
RECORDED_FIELDS = ("seed", "save_freq", "eval_freq", "eval_episodes", "n_eval_envs")


@contextmanager
def command_line(argv: list[str]):
    """``sys.argv`` set to ``argv`` for the duration (rl-zoo3's entry points parse it)."""
    saved = sys.argv
    sys.argv = argv
    try:
        yield
    finally:
        sys.argv = saved


def spec_from_command_line(
    algo: str, env_id: str, rest: list[str], resume: Path | None = None, base_run: Path | None = None
) -> TrainSpec:
    """The spec of ``sgpo train`` / ``sgpo steer``: the rl-zoo3 train flags sgpo sets defaults for, read into the spec
    (``-params`` and ``--env-kwargs`` parsed as literals); every other flag passes on to rl-zoo3 untouched."""
    parser = argparse.ArgumentParser(prog=f"sgpo {'steer' if algo == 'steergenpo' else 'train'}", add_help=False)
    parser.add_argument("-f", "--log-folder", default="logs")
    parser.add_argument("-n", "--n-timesteps", type=int, default=-1)
    parser.add_argument("-tb", "--tensorboard-log", default=None)
    parser.add_argument("-params", "--hyperparams", nargs="+", default=[])
    parser.add_argument("-P", "--progress", action="store_true", default=None)
    parser.add_argument("--no-progress", action="store_true")
    for name in (*RECORDED_FIELDS, "num_threads"):  # rl-zoo3's own defaults unless given (or recorded, for a resume)
        parser.add_argument("--" + name.replace("_", "-"), type=int, default=None)
    parser.add_argument("--env-kwargs", nargs="+", default=None)
    parser.add_argument("--storage", default=None)  # -optimize's Optuna storage: checked before anything is written
    flags, passthrough = parser.parse_known_args(rest)
    return TrainSpec(
        algo=algo,
        env_id=env_id,
        n_timesteps=None if flags.n_timesteps == -1 else flags.n_timesteps,
        log_folder=Path(flags.log_folder),
        hyperparams=parse_entries(flags.hyperparams, "-params"),
        base_run=base_run,
        resume=resume,
        env_kwargs=None if flags.env_kwargs is None else parse_entries(flags.env_kwargs, "--env-kwargs"),
        progress=False if flags.no_progress else flags.progress,
        zoo_flags=tuple(passthrough),
        **{name: getattr(flags, name) for name in (*RECORDED_FIELDS, "num_threads", "tensorboard_log", "storage")},
    )


def resumed_spec(spec: TrainSpec) -> TrainSpec:
    """``spec`` completed from the ``args.yml`` its run was started with, so the run trains on as it started: its seed,
    env kwargs, checkpoint and evaluation frequencies and budget (a budget in the spec sets a new total). A seed, env
    kwargs or hyper-parameter other than the recorded one is refused: a resumed run keeps its ``config.yml`` (start a
    new run with ``-i`` to change them)."""
    assert spec.resume is not None
    run = Path(spec.resume)
    args, config = recorded_run(run)
    if spec.seed is not None and args.get("seed") is not None and spec.seed != args["seed"]:
        raise ValueError(f"cannot resume {run} with --seed {spec.seed}: it was started with --seed {args['seed']}")
    recorded: dict[str, Any] = {
        name: int(args[name]) for name in RECORDED_FIELDS if getattr(spec, name) is None and args.get(name) is not None
    }
    if spec.n_timesteps is None and int(args.get("n_timesteps") or -1) > 0:
        recorded["n_timesteps"] = int(args["n_timesteps"])
    recorded_env_kwargs = args.get("env_kwargs") or {}
    if spec.env_kwargs is None:
        recorded["env_kwargs"] = recorded_env_kwargs or None
    elif plain_data(dict(spec.env_kwargs)) != plain_data(recorded_env_kwargs):
        given = " ".join(f"{key}:{render_literal(value)}" for key, value in spec.env_kwargs.items())
        raise ValueError(f"cannot resume {run} with --env-kwargs {given}: it was started with {recorded_env_kwargs}")
    for key, value in spec.hyperparams.items():
        if key not in config or config[key] != value:
            was = f"{key}:{render_literal(config[key])}" if key in config else f"no {key}"
            raise ValueError(
                f"cannot resume {run} with -params {key}:{render_literal(value)}: it was started with {was} (a resumed run "
                "keeps its config.yml; start a new run with -i to change it)"
            )
    return dataclasses.replace(spec, **recorded)


def remove_stale_temporaries(run: Path) -> None:
    """Remove the ``.<name>.<pid>.tmp`` files a killed write left in a run folder (``sgpo_sb3.common.files``), those of
    processes that no longer run."""
    import os

    for temporary in Path(run).rglob(".*.tmp"):
        pid = temporary.name.rsplit(".", 2)[-2]
        if pid.isdigit() and int(pid) != os.getpid():
            try:
                os.kill(int(pid), 0)
            except ProcessLookupError:
                temporary.unlink(missing_ok=True)
            except PermissionError:  # another user's live process
                pass


def remove_unstarted_run(run: Path, env_id: str) -> None:
    """Remove the run folder a failed start created if it holds no model and no checkpoint (set-up failed before any
    training was saved): a failed command leaves nothing behind."""
    import shutil

    if run.is_dir() and not (run / f"{env_name(env_id)}.zip").exists() and not any(run.glob("rl_model_*_steps.zip")):
        shutil.rmtree(run, ignore_errors=True)


def latest_trained_steps(run: Path) -> int | None:
    """The env steps of a run's newest complete checkpoint (None without one)."""
    checkpoint = latest_complete_checkpoint(run)
    return None if checkpoint is None else checkpoint[1]


def check_env_kwargs(env_id: str, kwargs: dict) -> None:
    """A ValueError naming ``--env-kwargs`` when the env cannot be made with ``kwargs`` (an argument it does not take, a
    value it refuses), before any run folder exists."""
    import gymnasium as gym

    import sgpo_envs  # noqa: F401  (registers the project's tasks)

    try:
        gym.make(env_id, **kwargs).close()
    except (TypeError, ValueError) as error:
        raise ValueError(f"--env-kwargs {kwargs}: {env_id} refuses them: {error}") from None


def zoo_argv(spec: TrainSpec, save_freq: int) -> list[str]:
    """rl-zoo3's train argv for a spec: the one place it is built (its hyper-parameters go to the manager as values)."""
    budget = -1 if spec.n_timesteps is None else spec.n_timesteps  # -1: rl-zoo3 takes the config's
    argv = ["sgpo", "--algo", spec.algo, "--env", spec.env_id, "--conf-file", str(config_path(spec.algo))]
    argv += ["--gym-packages", "sgpo_envs", "-f", str(spec.log_folder), "-n", str(budget), "--save-freq", str(save_freq)]
    argv += ["-tb", spec.tensorboard_log or str(Path(spec.log_folder) / "tensorboard")]
    for name in ("seed", "eval_freq", "eval_episodes", "n_eval_envs", "num_threads"):
        if getattr(spec, name) is not None:
            argv += ["--" + name.replace("_", "-"), str(getattr(spec, name))]
    if spec.env_kwargs:
        argv += ["--env-kwargs", *(f"{key}:{render_literal(value)}" for key, value in spec.env_kwargs.items())]
    if spec.storage is not None:
        argv += ["--storage", spec.storage]
    if spec.progress or (spec.progress is None and sys.stdout.isatty()):
        argv.append("-P")
    return argv + list(spec.zoo_flags)


def stage2_spec(spec: TrainSpec) -> TrainSpec:
    """A stage-2 spec with the latent wrapper of its config, its settings and the frozen base (model path, SHA-256 and
    statistics) set over it as the ``vec_env_wrapper`` hyper-parameter; the base is checked before any run folder
    exists."""
    assert spec.base_run is not None
    base_model = run_model(Path(spec.base_run), spec.env_id).resolve()
    load_frozen_genpo(base_model, "cpu")  # a run of another algorithm is refused here, before a run folder exists
    if spec.resume is not None and Path(spec.resume).is_dir():
        steered = saved_latent_wrapper(Path(spec.resume), spec.env_id).get("base")
        if steered is not None and (Path(spec.resume) / steered).resolve() != base_model:  # shipped runs record it relative
            raise ValueError(f"cannot resume {spec.resume} with --base {spec.base_run}: it steers {steered}")
    statistics = run_vecnormalize(Path(spec.base_run), spec.env_id, base_model)
    if statistics is not None:  # unreadable statistics fail here, before a run folder exists
        from sgpo_sb3.common.normalization import ObservationNormalizer

        ObservationNormalizer.from_vecnormalize(statistics)
    wrappers = latent_wrapper_with(env_config("steergenpo", spec.env_id).get("vec_env_wrapper"), dict(spec.latent_wrapper))
    wrappers = wrappers_with_base(wrappers, base_model, statistics and statistics.resolve())
    return dataclasses.replace(spec, hyperparams={**spec.hyperparams, "vec_env_wrapper": wrappers})


def run_rl_zoo3_train(spec: TrainSpec, argv: list[str]) -> Path:
    """rl-zoo3's ``train()`` on ``argv`` with sgpo's experiment manager for ``spec``; returns the run folder.

    rl-zoo3 builds the manager under its module-level name ``ExperimentManager``: its function runs here with that one
    name bound to sgpo's manager, and rl-zoo3's module is left as it is."""
    import rl_zoo3.train

    from sgpo_sb3.zoo.experiment import SgpoExperimentManager

    managers: list[SgpoExperimentManager] = []

    def experiment_manager(*args: Any, **kwargs: Any) -> SgpoExperimentManager:
        managers.append(SgpoExperimentManager(*args, spec=spec, **kwargs))
        return managers[-1]

    zoo_globals = {**vars(rl_zoo3.train), "ExperimentManager": experiment_manager}
    zoo_train = types.FunctionType(rl_zoo3.train.train.__code__, zoo_globals, "train")
    try:
        with command_line(argv):
            zoo_train()
    except Exception:
        if managers and managers[-1].claimed_run is not None:  # this training's folder, not one another started since
            remove_unstarted_run(managers[-1].claimed_run, spec.env_id)
        raise
    if not managers:
        raise RuntimeError("rl-zoo3 trained no model (no experiment manager was built)")
    return Path(managers[-1].save_path)


def train(spec: TrainSpec) -> Path:
    """Train (or resume) the run ``spec`` describes through rl-zoo3 with the project's defaults; returns its folder.

    Defaults unless the spec sets them: the project's config file, ``--gym-packages sgpo_envs``, TensorBoard under
    ``<log-folder>/tensorboard``, a checkpoint (with VecNormalize statistics) every tenth of the budget, and the
    progress bar on a terminal. Everything the spec could get wrong is refused before a run folder exists.
    """
    from sgpo_sb3.zoo.experiment import check_resumable, check_storage, finished_model

    register_algorithms()
    check_hyperparams(spec.algo, dict(spec.hyperparams))
    if spec.env_kwargs:  # rl-zoo3 evaluates them: each must be an argument the env takes
        check_env_kwargs(spec.env_id, dict(spec.env_kwargs))
    check_storage(spec.storage)
    if spec.resume is not None:
        check_resumable(Path(spec.resume), spec.algo, env_name(spec.env_id))
        remove_stale_temporaries(Path(spec.resume))
        finished = finished_model(Path(spec.resume), env_name(spec.env_id))
        if finished is not None:
            print(f"{spec.resume} finished training ({finished.name} is its final model): nothing to resume, nothing changed")
            return Path(spec.resume)
    if spec.algo == "steergenpo":
        spec = stage2_spec(spec)
    if spec.resume is not None:
        spec = resumed_spec(spec)
    if spec.n_timesteps is not None and not 1 <= spec.n_timesteps <= MAX_TIMESTEPS:
        raise ValueError(
            f"-n {spec.n_timesteps}: the budget must be a whole number of env steps in [1, {MAX_TIMESTEPS:g}] (omit -n for "
            "the config's)"
        )
    config = env_config(spec.algo, spec.env_id)  # clear error for an env without hyper-parameters
    budget = spec.n_timesteps if spec.n_timesteps is not None else int(float(config["n_timesteps"]))
    if spec.save_freq is not None and spec.save_freq < 1:
        raise ValueError(
            f"--save-freq {spec.save_freq}: checkpoints every N >= 1 env steps (a run without them cannot resume)"
        )
    if spec.resume is not None:
        trained = latest_trained_steps(Path(spec.resume))
        if trained is not None and budget < trained:
            raise ValueError(
                f"-n {budget}: {spec.resume} has trained {trained} env steps already; give a total budget >= that"
            )
    save_freq = spec.save_freq if spec.save_freq is not None else max(budget // 10, 1)
    check_checkpoint_count(config, dict(spec.hyperparams), budget, save_freq)
    argv = zoo_argv(spec, save_freq)
    holder = "another sgpo train or steer"
    lock = contextlib.nullcontext() if spec.resume is None else run_lock(Path(spec.resume), holder=holder)
    with lock:
        return run_rl_zoo3_train(spec, argv)
