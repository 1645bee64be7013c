"""rl-zoo3's ExperimentManager with the project's additions: config validation, checkpoints that
carry their VecNormalize statistics, and resuming a killed run inside its own folder."""

import contextlib
import io
import pickle
import time
from collections import OrderedDict
from pathlib import Path
from pprint import pprint
from typing import Any

import gymnasium as gym
import numpy as np
from rl_zoo3.exp_manager import ExperimentManager
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
from stable_baselines3.common.monitor import ResultsWriter
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

from sgpo_sb3.common.files import atomic_write
from sgpo_sb3.common.normalization import NormalizerStatistics, statistics_npz
from sgpo_sb3.zoo.configs import LITERAL_KEYS, algorithm_arguments, check_hyperparameter_value
from sgpo_sb3.zoo.literals import LiteralError, parse_literal, plain_data
from sgpo_sb3.zoo.names import check_names
from sgpo_sb3.zoo.runs import (
    checkpoint_curriculum,
    checkpoint_manifest,
    checkpoint_vecnormalize,
    checkpoint_wall_s,
    env_name,
    latest_complete_checkpoint,
    recorded_run,
    run_algo,
    write_manifest,
)

# Keys that rl-zoo3 consumes itself instead of passing them to the algorithm.
ZOO_KEYS = {
    "n_envs",
    "n_timesteps",
    "policy",
    "normalize",
    "normalize_kwargs",
    "env_wrapper",
    "vec_env_wrapper",
    "callback",
    "frame_stack",
    "monitor_kwargs",
    "env_kwargs",
    "policy_kwargs",
}


def check_hyperparameter_keys(algorithm: type[BaseAlgorithm], hyperparams: dict[str, Any], where: str) -> None:
    """Raise a ValueError naming the keys that are neither rl-zoo3 keys nor arguments of the algorithm."""
    known = algorithm_arguments(algorithm)
    unknown = sorted(set(hyperparams) - known - ZOO_KEYS)
    if unknown:
        raise ValueError(
            f"{where}: unknown hyper-parameter(s) {unknown} for {algorithm.__name__}; known: {sorted(known | ZOO_KEYS)}"
        )


def literal_hyperparams(hyperparams: dict[str, Any], where: str) -> dict[str, Any]:
    """The hyper-parameters with every string rl-zoo3 would ``eval`` (policy_kwargs, normalize, ...) parsed as a literal
    instead (a ValueError naming ``where`` if it is not one), and the integer and bounded settings range-checked."""
    checked = dict(hyperparams)
    for key in LITERAL_KEYS:
        if isinstance(checked.get(key), str):
            try:
                checked[key] = parse_literal(checked[key])
            except LiteralError as error:
                raise ValueError(f"{where}: {key}: {error}") from None
    for key, value in checked.items():
        check_hyperparameter_value(key, value, where)
    return checked


def check_resumable(run_dir: Path, algo: str, env_folder: str) -> None:
    """Refuse to resume a run folder of another algo or env (before anything is created). The run's own ``args.yml``
    says what it is, so a run folder moved out of ``<log>/<algo>/`` still resumes.

    :param env_folder: the env's folder-safe name (``env_name(env_id)``)
    """
    if not run_dir.is_dir():
        raise FileNotFoundError(f"cannot resume: run folder {run_dir} does not exist")
    recorded_algo = run_algo(run_dir)
    if recorded_algo != algo:
        raise ValueError(f"cannot resume {run_dir} with --algo {algo}: it is a {recorded_algo!r} run")
    run_env = recorded_run(run_dir)[0].get("env")
    run_env = run_env if isinstance(run_env, str) else None
    if not (run_dir / env_folder).is_dir() or (run_env is not None and env_name(run_env) != env_folder):
        raise ValueError(f"cannot resume {run_dir} for env {env_folder}: the run was made for {run_env or 'another env'}")


def finished_model(run_dir: Path, env_name: str) -> Path | None:
    """The final model of a run that finished training (rl-zoo3 saves ``<ENV>.zip`` at the end), or None."""
    path = Path(run_dir) / f"{env_name}.zip"
    return path if path.is_file() else None


def truncate_monitor(path: Path, steps: int) -> None:
    """Keep the episodes of a monitor file that ended within the env's first ``steps`` steps (a resumed run retrains
    the steps after its last update, so the episodes recorded after it are dropped, not counted twice)."""
    if not path.is_file():
        return
    lines = path.read_text().splitlines()
    kept, total = lines[:2], 0
    for line in lines[2:]:
        try:
            total += int(line.split(",")[1])
        except (IndexError, ValueError):
            break
        if total > steps:
            break
        kept.append(line)
    atomic_write(path, "\n".join(kept) + "\n")


STORAGE_SCHEMES = ("sqlite:///", "postgresql://", "postgresql+psycopg2://", "mysql://", "mysql+pymysql://")


def check_storage(storage: str | None) -> None:
    """An Optuna storage rl-zoo3 can open: a journal file (``*.log``) or an RDB URL; else a clear error."""
    if storage is None or storage.endswith(".log") or storage.startswith(STORAGE_SCHEMES):
        return
    raise ValueError(
        f"--storage {storage!r}: give an Optuna journal file (a path ending in .log), sqlite:///FILE.db, or an RDB URL "
        f"({', '.join(STORAGE_SCHEMES[2:])}...)"
    )


def is_mjlab_task(env_id: str) -> bool:
    """An id registered by sgpo_envs for one of mjlab's tasks (built as MjlabVecEnv for training)."""
    spec = gym.envs.registry.get(env_id)
    return spec is not None and spec.entry_point == "sgpo_envs.mjlab_vec_env:MjlabEnv"


def last_monitor_time(path: Path) -> float:
    """The ``t`` (seconds since the monitor's start) of a monitor file's last episode, 0 if it has none."""
    if not path.is_file():
        return 0.0
    rows = [line for line in path.read_text().splitlines()[2:] if line.strip()]
    try:
        return float(rows[-1].split(",")[2]) if rows else 0.0
    except (IndexError, ValueError):
        return 0.0


def curriculum_states(env: VecEnv) -> list[Any] | None:
    """Each env's ``curriculum_state()`` (an env whose task keeps a curriculum, such as the legged tasks' command
    curriculum, defines it and ``set_curriculum_state``), or None where the envs keep none."""
    if not env.has_attr("curriculum_state"):
        return None
    states = env.env_method("curriculum_state")
    return None if all(state is None for state in states) else list(states)


class CurriculumLogger(BaseCallback):
    """Logs the training envs' command curriculum after each rollout (nothing for envs without one):
    ``curriculum/<component>_low`` and ``_high``, the mean over the envs of each command range."""

    def _on_rollout_end(self) -> None:
        states = curriculum_states(self.training_env)
        ranges = [state["command_ranges"] for state in states or [] if isinstance(state, dict) and "command_ranges" in state]
        if ranges:
            mean = np.mean(np.array(ranges, dtype=np.float64), axis=0)  # (3, 2)
            for component, (low, high) in zip(("v_x", "v_y", "w_z"), mean):
                self.logger.record(f"curriculum/{component}_low", float(low))
                self.logger.record(f"curriculum/{component}_high", float(high))

    def _on_step(self) -> bool:
        return True


class AtomicCheckpointCallback(CheckpointCallback):
    """SB3's checkpoint (model zip + VecNormalize statistics), each file written to a temporary name and renamed,
    then a manifest of their sizes and SHA-256 written last: a kill at any moment leaves either a complete
    checkpoint or files that ``latest_complete_checkpoint`` skips. Checkpoints fall on multiples of the save
    frequency in env steps counted from the run's start (SB3 counts calls of this callback), so a resumed run writes
    them at the step counts an undisturbed run would. Each manifest records the training wall time up to its
    checkpoint: ``wall_offset`` (the resumed checkpoint's) plus this process's."""

    wall_offset = 0.0

    def _on_training_start(self) -> None:
        self._started = time.monotonic()

    def _on_step(self) -> bool:
        if self.num_timesteps % (self.save_freq * self.training_env.num_envs) != 0:
            return True
        model_path = Path(self._checkpoint_path(extension="zip"))
        buffer = io.BytesIO()
        self.model.save(buffer)
        written = [atomic_write(model_path, buffer.getvalue())]
        normalizer = self.model.get_vec_normalize_env()
        if self.save_vecnormalize and normalizer is not None:
            statistics_path = Path(self._checkpoint_path("vecnormalize_", extension="pkl"))
            written.append(atomic_write(statistics_path, pickle.dumps(normalizer)))  # SB3's format, for rl-zoo3's tools
            written.append(NormalizerStatistics.of(normalizer).save(statistics_npz(statistics_path)))  # what sgpo reads
        wall_s = self.wall_offset + time.monotonic() - self._started
        manifest = checkpoint_manifest(Path(self.save_path), self.num_timesteps)
        write_manifest(manifest, written, wall_s, curriculum_states(self.training_env))
        if self.verbose >= 2:
            print(f"Saved checkpoint {model_path}")
        return True


class SgpoExperimentManager(ExperimentManager):
    """ExperimentManager that validates configs, checkpoints VecNormalize and can resume in place.

    Built by ``sgpo_sb3.zoo.training.run_rl_zoo3_train`` with rl-zoo3's arguments and the run's ``spec``
    (a ``TrainSpec``): its hyper-parameters (values) go over the config's as rl-zoo3's ``-params`` would; with
    ``spec.resume`` the run in that folder continues from its newest complete checkpoint and its statistics, keeps its
    monitor files (appended, not overwritten) and trains only the remaining steps.
    """

    def __init__(self, *args, spec, **kwargs):
        super().__init__(*args, **kwargs)
        self.custom_hyperparams = {**(self.custom_hyperparams or {}), **spec.hyperparams}
        self._resume_from: tuple[Path, int] | None = None
        self._resume_steps = 0  # the checkpoint's steps down to its last update (set once the rollout size is known)
        if spec.resume is not None:
            resume = Path(spec.resume)
            check_resumable(resume, self.algo, str(self.env_name))
            checkpoint = latest_complete_checkpoint(resume)
            if checkpoint is None:
                raise FileNotFoundError(f"cannot resume {resume}: it holds no complete rl_model_*_steps.zip checkpoint")
            self._resume_from = checkpoint
            self.save_path = str(resume)
            self.params_path = f"{self.save_path}/{self.env_name}"
            self.trained_agent = str(checkpoint[0])
            self.continue_training = True
        self.claimed_run: Path | None = None  # the fresh run folder this manager created (``create_log_folder``)

    def create_log_folder(self) -> None:
        """The callbacks' set-up checked, then the run folder made: a fresh run takes the next free ``<ENV>_<id>`` by
        creating it (rl-zoo3 picks the id when the manager is built and makes the folder later, so trainings started
        together into one log folder would share one)."""
        from rl_zoo3.utils import get_latest_run_id

        self._check_callback_setup()
        while self._resume_from is None and self.claimed_run is None:
            try:
                Path(self.save_path).mkdir(parents=True)
                self.claimed_run = Path(self.save_path)
            except FileExistsError:
                run_id = get_latest_run_id(self.log_path, self.env_name) + 1
                self.save_path = str(Path(self.log_path) / f"{self.env_name}_{run_id}")
                self.params_path = f"{self.save_path}/{self.env_name}"
        super().create_log_folder()

    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        if self._resume_from is None:
            hyperparams, saved = super().read_hyperparameters()
        else:  # the run's own config.yml: a resumed run trains on as it started, whatever the zoo config says now
            hyperparams = recorded_run(Path(self.save_path))[1]
            if not hyperparams:
                raise FileNotFoundError(f"cannot resume {self.save_path}: its {self.env_name}/config.yml is missing")
            saved = OrderedDict(sorted(hyperparams.items()))
            print(f"Hyperparameters of the resumed run ({self.params_path}/config.yml):")
            pprint(saved)
        from rl_zoo3.utils import ALGOS

        check_hyperparameter_keys(ALGOS[self.algo], hyperparams, f"{self.config} [{self.env_name.gym_id}]")
        return hyperparams, saved

    def _preprocess_hyperparams(self, hyperparams: dict[str, Any]):
        self._config_vec_env_wrapper = hyperparams.get("vec_env_wrapper")  # kept: -optimize rebuilds it per trial
        where = f"{self.config} [{self.env_name.gym_id}]" if self._resume_from is None else f"{self.params_path}/config.yml"
        check_names(hyperparams, where)  # before rl-zoo3 imports and calls them
        hyperparams = literal_hyperparams(hyperparams, where)
        processed = super()._preprocess_hyperparams(hyperparams)
        if self._resume_from is not None:
            self.monitor_kwargs = {**self.monitor_kwargs, "override_existing": False}
            # a checkpoint is written during a rollout (at its last step too, before that rollout's update): the steps
            # after the model's last update were never trained on, so they are collected again
            rollout = int(hyperparams.get("n_steps", 2048)) * self.n_envs
            self._resume_steps = max(self._resume_from[1] - 1, 0) // rollout * rollout
        return processed

    # ----- hyper-parameter optimisation (-optimize) -----

    def hyperparameters_optimization(self) -> None:
        """rl-zoo3's optimisation with sgpo's samplers (the config's policy_kwargs under the sampled ones; the latent
        wrapper rebuilt per trial with its sampled lambda_z), then the best trial printed as a zoo config entry."""
        from rl_zoo3.hyperparams_opt import HYPERPARAMS_SAMPLER

        from sgpo_sb3.zoo.tuning import SAMPLERS, sampler_for

        check_storage(self.storage)
        if self.algo not in SAMPLERS:
            return super().hyperparameters_optimization()
        if self.algo == "steergenpo" and self.n_jobs > 1:
            raise ValueError(
                "steergenpo -optimize samples the latent wrapper per trial: use --n-jobs 1 and several worker processes on "
                "one --storage"
            )
        started = time.time()
        HYPERPARAMS_SAMPLER[self.algo] = sampler_for(
            self.algo, self._hyperparams.get("policy_kwargs"), self._rebuild_latent_wrapper
        )
        super().hyperparameters_optimization()
        self._print_best_entry(started)

    def _rebuild_latent_wrapper(self, settings: dict[str, Any]) -> None:
        if not settings:
            return
        from rl_zoo3.utils import get_wrapper_class

        from sgpo_sb3.zoo.steering import latent_wrapper_with

        wrappers = latent_wrapper_with(self._config_vec_env_wrapper, settings)
        self.vec_env_wrapper = get_wrapper_class({"vec_env_wrapper": wrappers}, "vec_env_wrapper")

    def _print_best_entry(self, started: float) -> None:
        import yaml

        from sgpo_sb3.zoo.configs import env_config
        from sgpo_sb3.zoo.tuning import best_trial_entry

        reports = sorted(
            Path(self.log_folder, self.algo).glob(f"report_{self.env_name}_*.csv"), key=lambda path: path.stat().st_mtime
        )
        if not reports or reports[-1].stat().st_mtime < started - 1:
            return
        entry = best_trial_entry(reports[-1], self.algo, self.env_name.gym_id, env_config(self.algo, self.env_name.gym_id))
        print(f"Best trial of this study as a zoo_configs/{self.algo}.yml entry:")
        print(yaml.safe_dump(entry, sort_keys=False, default_flow_style=False, width=200))

    def _check_callback_setup(self) -> None:
        """Callbacks that can check their set-up (``check_setup(algorithm, env)``, e.g. MirrorAugmentation's mirror
        maps) check it on a one-env probe before the run folder is made: a bad set-up leaves nothing behind."""
        checks = [check for callback in self.callbacks if callable(check := getattr(callback, "check_setup", None))]
        if not checks:
            return
        from rl_zoo3.utils import ALGOS

        probe = self.create_envs(1, no_log=True)
        try:
            for check in checks:
                check(ALGOS[self.algo], probe)
        finally:
            probe.close()

    def create_callbacks(self) -> None:
        save_freq = self.save_freq
        self.save_freq = -1  # the zoo's checkpoint callback does not save VecNormalize statistics
        super().create_callbacks()
        self.save_freq = save_freq
        if save_freq > 0:
            checkpoints = AtomicCheckpointCallback(
                save_freq=max(save_freq // self.n_envs, 1),
                save_path=self.save_path,
                name_prefix="rl_model",
                save_vecnormalize=True,
                verbose=1,
            )
            if self._resume_from is not None:  # the clock continues from the resumed checkpoint's
                checkpoints.wall_offset = checkpoint_wall_s(Path(self.save_path), self._resume_from[1]) or 0.0
            self.callbacks.append(checkpoints)
        self.callbacks.append(CurriculumLogger())

    def _maybe_normalize(self, env: VecEnv, eval_env: bool) -> VecEnv:
        if self._resume_from is None:
            return super()._maybe_normalize(env, eval_env)
        statistics = checkpoint_vecnormalize(Path(self.save_path), self._resume_from[1])
        if statistics_npz(statistics).is_file():  # read without unpickling
            env = NormalizerStatistics.load(statistics_npz(statistics)).restore(env)
        elif statistics.is_file():  # a checkpoint written before sgpo wrote npz statistics (trusted: unpickled)
            env = VecNormalize.load(str(statistics), env)
        elif self.normalize:
            raise FileNotFoundError(f"cannot resume: the checkpoint's VecNormalize statistics {statistics} are missing")
        else:
            return env
        if eval_env:
            env.training = False
            env.norm_reward = False
        return env

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        resuming = self._resume_from is not None and not eval_env
        seed = self.seed
        if resuming and self._resume_from is not None:
            self.seed = seed + self._resume_from[1]  # the seed sequence continues: the run's first episodes are not replayed
            if not no_log:
                for index in range(n_envs):  # the monitor files end where the model's step count resumes
                    truncate_monitor(Path(self.save_path) / f"{index}.monitor.csv", self._resume_steps // max(n_envs, 1))
        try:
            if is_mjlab_task(self.env_name.gym_id):
                return self._create_mjlab_envs(n_envs, eval_env, no_log, resuming)
            env = super().create_envs(n_envs, eval_env, no_log)
        finally:
            self.seed = seed
        if resuming and self._resume_from is not None:  # a curriculum continues at the checkpoint's levels
            states = checkpoint_curriculum(Path(self.save_path), self._resume_from[1])
            for index, state in enumerate(states or []):
                if state is not None and index < n_envs:
                    env.env_method("set_curriculum_state", state, indices=[index])
        if resuming and not no_log:  # the monitor clocks continue where the files end (learning curves by time stay ordered)
            now = time.time()
            for index in range(n_envs):
                env.env_method(
                    "set_wrapper_attr",
                    "t_start",
                    now - last_monitor_time(Path(self.save_path) / f"{index}.monitor.csv"),
                    indices=[index],
                )
        return env

    def _create_mjlab_envs(self, n_envs: int, eval_env: bool, no_log: bool, resuming: bool) -> VecEnv:
        """An mjlab task: one MjlabVecEnv of ``n_envs`` simulations on the run's device (``--device``, or the
        config's ``env_kwargs: {device: ...}``), one monitor file for all of them (``0.monitor.csv``)."""
        from sgpo_envs.mjlab_vec_env import MjlabVecEnv

        if self.frame_stack is not None:
            raise ValueError(
                f"{self.env_name.gym_id}: frame_stack is not supported on mjlab tasks (mjlab's observation groups keep their "
                "own history)"
            )
        env_kwargs = {"device": self.device, **(self.eval_env_kwargs if eval_env else self.env_kwargs)}
        env = VecMonitor(
            MjlabVecEnv(gym.spec(self.env_name.gym_id).kwargs["task_id"], num_envs=n_envs, seed=self.seed, **env_kwargs)
        )
        if not (eval_env or no_log):
            path = Path(self.save_path) / "0.monitor.csv"
            if resuming:  # append, with the clock continuing where the file ends
                env.t_start = time.time() - last_monitor_time(path)
            env.results_writer = ResultsWriter(
                str(path), header={"t_start": env.t_start, "env_id": self.env_name.gym_id}, override_existing=not resuming
            )
        if self.vec_env_wrapper is not None:
            env = self.vec_env_wrapper(env)
        return self._maybe_normalize(env, eval_env)

    def save_trained_model(self, model: BaseAlgorithm) -> None:
        super().save_trained_model(model)
        if self.normalize:  # beside rl-zoo3's vecnormalize.pkl: the statistics sgpo reads, without pickle
            normalizer = model.get_vec_normalize_env()
            assert normalizer is not None  # the zoo wraps a normalised run's env in VecNormalize
            NormalizerStatistics.of(normalizer).save(Path(self.params_path) / "vecnormalize.npz")

    def _save_config(self, saved_hyperparams: dict[str, Any]) -> None:
        if self._resume_from is None:
            for name in ("env_kwargs", "eval_env_kwargs"):  # args.yml as plain YAML (the envs exist already)
                setattr(self.args, name, plain_data(getattr(self.args, name)))
            super()._save_config(saved_hyperparams)
        # a resumed run keeps the config.yml and args.yml it was started with

    def learn(self, model: BaseAlgorithm) -> None:
        if self._resume_from is None:
            return super().learn(model)
        model.num_timesteps = self._resume_steps  # its last update: the rest of that rollout is collected again
        remaining = self.n_timesteps - model.num_timesteps
        print(
            f"Resuming {self.save_path} from {self._resume_from[0].name} (its last update at {self._resume_steps} steps): "
            f"{remaining} steps left"
        )
        if remaining <= 0:
            return None
        # rl-zoo3's learn with the step count carried on (reset_num_timesteps=False), which its own call cannot pass
        kwargs: dict[str, Any] = {"reset_num_timesteps": False}
        if self.log_interval != -1:
            kwargs["log_interval"] = self.log_interval if self.log_interval > -1 else None
        if self.callbacks:
            kwargs["callback"] = self.callbacks
        try:
            model.learn(remaining, **kwargs)
        except KeyboardInterrupt:  # as rl-zoo3: the model is saved when training is interrupted
            pass
        finally:
            if self.callbacks:
                self.callbacks[0].on_training_end()
            if model.env is not None:
                with contextlib.suppress(EOFError):
                    model.env.close()
        return None
