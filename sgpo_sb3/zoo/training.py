"""Training through rl-zoo3 with the project's defaults: stage 1 (``zoo_train``) and stage 2 (``steer``), the pieces the
``sgpo train`` / ``sgpo steer`` commands, the pipeline and the study cells share."""

import argparse
import contextlib
import sys
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path

from sgpo_sb3.steer.frozen_genpo import load_frozen_genpo
from sgpo_sb3.zoo.configs import (
    MAX_TIMESTEPS,
    check_checkpoint_count,
    check_params,
    config_path,
    env_config,
    parse_entries,
    register_algorithms,
)
from sgpo_sb3.zoo.literals import render_literal
from sgpo_sb3.zoo.runs import env_name, latest_complete_checkpoint, recorded_run, run_lock, run_model, run_vecnormalize
from sgpo_sb3.zoo.steering import latent_wrapper_with, saved_latent_wrapper, wrappers_with_base


@contextmanager
def command_line(argv: list[str]):
    """``sys.argv`` set to ``argv`` for the duration (rl-zoo3's entry points parse it)."""
    saved = sys.argv
    sys.argv = argv
    try:
        yield
    finally:
        sys.argv = saved


def _zoo_flags(rest: list[str], command: str = "train") -> tuple[argparse.Namespace, list[str]]:
    """The rl-zoo3 train flags sgpo sets defaults for; everything else passes through untouched."""
    parser = argparse.ArgumentParser(prog=f"sgpo {command}", add_help=False)
    parser.add_argument("-f", "--log-folder", default="logs")
    parser.add_argument("-n", "--n-timesteps", type=int, default=-1)
    parser.add_argument("-tb", "--tensorboard-log", default=None)
    parser.add_argument("-params", "--hyperparams", nargs="+", default=[])
    parser.add_argument("-P", "--progress", action="store_true", default=None)
    parser.add_argument("--no-progress", action="store_true")
    for flag, kind in RECORDED_FLAGS.values():  # rl-zoo3's own defaults unless given (or recorded, for a resume)
        parser.add_argument(flag, type=kind, default=None)
    parser.add_argument("--env-kwargs", nargs="+", default=None)
    parser.add_argument("--storage", default=None)  # -optimize's Optuna storage: checked before anything is written
    return parser.parse_known_args(rest)


# args.yml entries a resumed run takes from its record where the command line does not give them
RECORDED_FLAGS = {
    "seed": ("--seed", int),
    "save_freq": ("--save-freq", int),
    "eval_freq": ("--eval-freq", int),
    "eval_episodes": ("--eval-episodes", int),
    "n_eval_envs": ("--n-eval-envs", int),
}


def _resumed_flags(run: Path, flags: argparse.Namespace, params: Sequence[str]) -> None:
    """Complete ``flags`` for resuming ``run`` from the ``args.yml`` it was started with, so the run trains on as it
    started: its seed, env kwargs, checkpoint and evaluation frequencies and budget (``-n`` on the resume sets a new
    total budget). A seed, env kwargs or ``-params`` value other than the recorded one is refused: a resumed run keeps
    its ``config.yml`` (start a new run with ``-i`` to change them)."""
    args, config = recorded_run(run)
    if flags.seed is not None and args.get("seed") is not None and flags.seed != args["seed"]:
        raise ValueError(f"cannot resume {run} with --seed {flags.seed}: it was started with --seed {args['seed']}")
    for name in RECORDED_FLAGS:
        if getattr(flags, name) is None and args.get(name) is not None:
            setattr(flags, name, int(args[name]))
    if flags.n_timesteps == -1 and int(args.get("n_timesteps") or -1) > 0:
        flags.n_timesteps = int(args["n_timesteps"])
    recorded_env_kwargs = args.get("env_kwargs") or {}
    if flags.env_kwargs is None:
        flags.env_kwargs = [f"{key}:{render_literal(value)}" for key, value in recorded_env_kwargs.items()] or None
    elif parse_entries(flags.env_kwargs, "--env-kwargs") != recorded_env_kwargs:
        raise ValueError(
            f"cannot resume {run} with --env-kwargs {' '.join(flags.env_kwargs)}: it was started with {recorded_env_kwargs}"
        )
    for key, value in parse_entries(params, "-params").items():
        if key not in config or config[key] != value:
            was = f"{key}:{render_literal(config[key])}" if key in config else f"no {key}"
            raise ValueError(
                f"cannot resume {run} with -params {key}:{render_literal(value)}: it was started with {was} (a resumed run "
                "keeps its config.yml; start a new run with -i to change it)"
            )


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


def remove_unstarted_runs(runs: set[Path], env_id: str) -> None:
    """Remove the run folders a failed start created that hold no model and no checkpoint (set-up failed before any
    training was saved): a failed command leaves nothing behind."""
    import shutil

    for run in runs:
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


def _zoo_argv(
    algo: str, env_id: str, flags: argparse.Namespace, save_freq: int, params: list[str], passthrough: list[str]
) -> list[str]:
    """rl-zoo3's train argv for these flags: the one place it is built."""
    argv = ["sgpo", "--algo", algo, "--env", env_id, "--conf-file", str(config_path(algo)), "--gym-packages", "sgpo_envs"]
    argv += ["-f", flags.log_folder, "-n", str(flags.n_timesteps), "--save-freq", str(save_freq)]
    argv += ["-tb", flags.tensorboard_log or str(Path(flags.log_folder) / "tensorboard")]
    for name, (flag, _) in RECORDED_FLAGS.items():
        if name != "save_freq" and getattr(flags, name) is not None:
            argv += [flag, str(getattr(flags, name))]
    if flags.env_kwargs:
        argv += ["--env-kwargs", *flags.env_kwargs]
    if flags.storage is not None:
        from sgpo_sb3.zoo.experiment import check_storage

        check_storage(flags.storage)
        argv += ["--storage", flags.storage]
    if flags.progress or (flags.progress is None and not flags.no_progress and sys.stdout.isatty()):
        argv.append("-P")
    if params:
        argv += ["-params", *params]
    return argv + passthrough


def zoo_train(algo: str, env_id: str, rest: list[str], resume: Path | None = None, extra_params: Sequence[str] = ()) -> Path:
    """Run rl_zoo3.train for ``algo`` on ``env_id`` with the project's defaults; returns the run folder.

    Defaults added unless given: the project's config file, ``--gym-packages sgpo_envs``, TensorBoard
    under ``<log-folder>/tensorboard``, a checkpoint (with VecNormalize statistics) every tenth of the
    budget, and the progress bar on a terminal.
    """
    import rl_zoo3.train

    from sgpo_sb3.zoo.experiment import SgpoExperimentManager, check_resumable, finished_model

    register_algorithms()
    flags, passthrough = _zoo_flags(rest, "steer" if algo == "steergenpo" else "train")
    params = [*flags.hyperparams, *extra_params]
    check_params(algo, flags.hyperparams)
    if flags.env_kwargs:  # rl-zoo3 evaluates them: each must be a plain literal, and an argument the env takes
        check_env_kwargs(env_id, parse_entries(flags.env_kwargs, "--env-kwargs"))
    if resume is not None:
        check_resumable(Path(resume), algo, env_name(env_id))
        remove_stale_temporaries(Path(resume))
        finished = finished_model(Path(resume), env_name(env_id))
        if finished is not None:
            print(f"{resume} finished training ({finished.name} is its final model): nothing to resume, nothing changed")
            return Path(resume)
        _resumed_flags(Path(resume), flags, params)
    if flags.n_timesteps != -1 and not 1 <= flags.n_timesteps <= MAX_TIMESTEPS:
        raise ValueError(
            f"-n {flags.n_timesteps}: the budget must be a whole number of env steps in [1, {MAX_TIMESTEPS:g}] (omit -n for "
            "the config's)"
        )
    config = env_config(algo, env_id)  # clear error for an env without hyper-parameters
    budget = flags.n_timesteps if flags.n_timesteps > 0 else int(float(config["n_timesteps"]))
    if flags.save_freq is not None and flags.save_freq < 1:
        raise ValueError(
            f"--save-freq {flags.save_freq}: checkpoints every N >= 1 env steps (a run without them cannot resume)"
        )
    if resume is not None:
        trained = latest_trained_steps(Path(resume))
        if trained is not None and budget < trained:
            raise ValueError(f"-n {budget}: {resume} has trained {trained} env steps already; give a total budget >= that")
    save_freq = flags.save_freq if flags.save_freq is not None else max(budget // 10, 1)
    check_checkpoint_count(config, parse_entries(params, "-params"), budget, save_freq)
    argv = _zoo_argv(algo, env_id, flags, save_freq, params, passthrough)
    SgpoExperimentManager.resume_dir = None if resume is None else Path(resume)
    saved_manager = rl_zoo3.train.ExperimentManager
    rl_zoo3.train.ExperimentManager = SgpoExperimentManager  # type: ignore[misc]  # rl-zoo3's train() builds this name
    lock = contextlib.nullcontext() if resume is None else run_lock(Path(resume), holder="another sgpo train or steer")
    before = set((Path(flags.log_folder) / algo).glob(f"{env_name(env_id)}_*"))
    try:
        with lock, command_line(argv):
            rl_zoo3.train.train()
    except Exception:
        remove_unstarted_runs(set((Path(flags.log_folder) / algo).glob(f"{env_name(env_id)}_*")) - before, env_id)
        raise
    finally:
        rl_zoo3.train.ExperimentManager = saved_manager  # type: ignore[misc]
        SgpoExperimentManager.resume_dir = None
    if SgpoExperimentManager.last_save_path is None:
        raise RuntimeError("rl-zoo3 trained no model (no run folder was recorded)")
    return Path(SgpoExperimentManager.last_save_path)


def steer(
    env_id: str, base_run: Path, rest: list[str], resume: Path | None = None, wrapper_settings: dict | None = None
) -> Path:
    """Stage 2: stock PPO on LatentSteerVecEnv around the frozen run in ``base_run``; returns the steer run folder.

    ``wrapper_settings``: latent wrapper arguments (``latent_penalty``, ``latent_bound``) replacing the config's.
    """
    base_model = run_model(Path(base_run), env_id).resolve()
    load_frozen_genpo(base_model, "cpu")  # a run of another algorithm is refused here, before a run folder exists
    if resume is not None and Path(resume).is_dir():
        steered = saved_latent_wrapper(Path(resume), env_id).get("base")
        if steered is not None and (Path(resume) / steered).resolve() != base_model:  # shipped runs record it relative
            raise ValueError(f"cannot resume {resume} with --base {base_run}: it steers {steered}")
    statistics = run_vecnormalize(Path(base_run), env_id, base_model)
    if statistics is not None:  # unreadable statistics fail here, before a run folder exists
        from sgpo_sb3.common.normalization import ObservationNormalizer

        ObservationNormalizer.from_vecnormalize(statistics)
    wrappers = latent_wrapper_with(env_config("steergenpo", env_id).get("vec_env_wrapper"), wrapper_settings or {})
    wrappers = wrappers_with_base(wrappers, base_model, statistics and statistics.resolve())
    return zoo_train("steergenpo", env_id, rest, resume=resume, extra_params=[f"vec_env_wrapper:{wrappers!r}"])
