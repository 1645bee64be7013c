"""One cell of a study, in its own worker process: train (or resume), evaluate, write the cell's result file.

    python -m sgpo_sb3.zoo.study_cell STUDY.yml CELL_NAME RUNS_FOLDER RESULTS_FOLDER

Started by ``sgpo study``; the pieces are the ``sgpo train`` / ``sgpo steer`` code paths and the evaluation
of ``sgpo eval``, so a cell trains exactly as those commands do.
"""

import contextlib
import hashlib
import io
import json
import math
import os
import platform
import sys
import time
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch as th

from sgpo_sb3.common.files import atomic_write

if TYPE_CHECKING:
    from sgpo_sb3.zoo.training import TrainSpec
from sgpo_sb3.zoo.evaluation import controller_from_model, controllers_of_run, rule_label, run_episodes
from sgpo_sb3.zoo.runs import (
    RunInUse,
    checkpoint_wall_s,
    checkpoints,
    env_name,
    latest_complete_checkpoint,
    latest_run,
    recorded_env_wrapper,
    run_lock,
    run_vecnormalize,
    saved_timesteps,
)
from sgpo_sb3.zoo.study import (
    IN_USE_EXIT,
    RULES,
    VALIDATED_RULE,
    Cell,
    Study,
    StudyError,
    cell_result_path,
    effective_config,
    load_study,
    split_settings,
)

CURVE_POINTS = 50  # learning-curve bins kept in a cell's result file
TRAINING_RECORD = "training.json"  # in the cell's run folder: written once its training has finished
EVALUATION_RECORD = "evaluation.json"  # in the cell's run folder: its evaluation, with the protocol it used
EVALUATION_VERSION = 2  # 2: SteerGenPO normalises float64 observations before the float32 cast (as training did)


def final_model(run: Path, env_id: str) -> Path:
    return Path(run) / f"{env_name(env_id)}.zip"


def train_spec(cell: Cell, log_folder: Path, resume: Path | None, base_run: Path | None = None) -> "TrainSpec":
    """What a cell trains: its seed, budget and settings as values, one torch thread, checkpoints on the steps it
    evaluates, no rl-zoo3 evaluation."""
    from sgpo_sb3.zoo.training import TrainSpec

    hyperparams, policy_kwargs, wrapper = split_settings(cell)
    if policy_kwargs:
        hyperparams = {**hyperparams, "policy_kwargs": effective_config(cell)["policy_kwargs"]}
    return TrainSpec(
        algo=cell.method,
        env_id=cell.task,
        seed=cell.seed,
        n_timesteps=cell.n_timesteps,
        log_folder=log_folder,
        hyperparams=hyperparams,
        base_run=base_run,
        latent_wrapper=wrapper if cell.method == "steergenpo" else {},
        resume=resume,
        save_freq=math.gcd(cell.n_timesteps, *cell.eval_at) if cell.eval_at else None,  # checkpoints on the evaluated steps
        eval_freq=-1,
        num_threads=1,
        progress=False,
    )


def train(cell: Cell, runs_folder: Path) -> Path:
    """Train the cell's run to its budget (resuming an interrupted one); returns its run folder."""
    from sgpo_sb3.zoo.training import train as train_run

    log_folder = cell.run_folder(runs_folder)
    run = latest_run(log_folder, cell.method, cell.task)
    if run is not None and (run / TRAINING_RECORD).is_file():
        return run
    checkpoint = None if run is None else latest_complete_checkpoint(run)
    resume = run if checkpoint is not None else None
    resumed_from = None if checkpoint is None else checkpoint[1]  # before training writes more
    # a resumed cell's wall time includes the training before the resume, as the checkpoint's manifest recorded it
    before = 0.0 if run is None or resumed_from is None else checkpoint_wall_s(run, resumed_from) or 0.0
    started = time.monotonic()
    if cell.method == "steergenpo":
        assert cell.base is not None  # a steergenpo cell always has its genpo base
        base_run = latest_run(cell.base.run_folder(runs_folder), "genpo", cell.task)
        if base_run is None or not (base_run / TRAINING_RECORD).is_file():
            raise StudyError(f"the base {cell.base.name} of {cell.name} has not finished training")
        run = train_run(train_spec(cell, log_folder, resume, base_run))
    else:
        run = train_run(train_spec(cell, log_folder, resume))
    record = {"wall_s": before + time.monotonic() - started, "resumed_from_steps": resumed_from}
    (run / TRAINING_RECORD).write_text(json.dumps(record) + "\n")
    return run


def learning_curve(run: Path, steps_offset: int = 0, wall_offset: float = 0.0) -> dict[str, list[float]]:
    """Training episode returns of the run's monitor files, binned by env steps: mean return per bin, the bin's
    last env step and wall time (seconds since the run's start), each shifted by the offsets."""
    from stable_baselines3.common.monitor import load_results

    frame = load_results(str(run))
    if frame.empty:
        return {"env_steps": [], "wall_s": [], "return": []}
    steps = np.cumsum(frame["l"].to_numpy())
    returns, walls = frame["r"].to_numpy(), frame["t"].to_numpy()
    edges = np.linspace(0, steps[-1], CURVE_POINTS + 1)
    bins = np.clip(np.searchsorted(edges, steps, side="left") - 1, 0, CURVE_POINTS - 1)
    curve: dict[str, list[float]] = {"env_steps": [], "wall_s": [], "return": []}
    for index in np.unique(bins):
        members = bins == index
        curve["env_steps"].append(int(steps[members][-1]) + steps_offset)
        curve["wall_s"].append(round(float(walls[members][-1]) + wall_offset, 2))
        curve["return"].append(round(float(np.mean(returns[members])), 4))
    return curve


def final_latent_std(model_path: Path) -> dict[str, float]:
    """The stage-2 actor's latent std exp(log_std) at the end of training, over the latent's dimensions; read from
    the zip's ``policy.pth`` with tensors only (no unpickling, no model built)."""
    with zipfile.ZipFile(model_path) as archive:
        state = th.load(io.BytesIO(archive.read("policy.pth")), map_location="cpu", weights_only=True)
    std = state["log_std"].exp()
    return {"mean": round(float(std.mean()), 4), "min": round(float(std.min()), 4), "max": round(float(std.max()), 4)}


def _rule_figures(controller, cell: Cell, study: Study, wrap) -> dict[str, Any]:
    """The evaluation episodes under ``wrap``, the ``env_wrapper`` the cell's run trained with (the zoo entry's), on
    the task built with the study's ``eval_env_kwargs`` for it."""
    th.manual_seed(study.eval_seed)  # the random latent rule draws from torch's RNG: the same draws in every cell
    env_kwargs = study.eval_env_kwargs.get(cell.task)
    figures = run_episodes(controller, cell.task, study.episodes, study.eval_seed, env_kwargs, wrap)
    return {**figures, "returns": [round(r, 4) for r in figures["returns"]]}


def evaluate(cell: Cell, run: Path, study: Study) -> tuple[dict[str, Any], dict[str, Any]]:
    """(final evaluation per rule, evaluations of the ``eval_at`` checkpoints) of a trained cell."""
    # the study trained a stage-2 cell's base itself
    controllers = controllers_of_run(run, cell.task, trust=True, every_rule=True)
    wrap = recorded_env_wrapper(run)
    if cell.method in ("steergenpo", "genpo"):
        figures = {
            rule: _rule_figures(controllers[rule_label(cell.method, rule)], cell, study, wrap) for rule in RULES[cell.method]
        }
        if cell.method == "steergenpo" and cell.validation_episodes is not None:
            from sgpo_sb3.zoo.steering import validate_steer_run

            table, winner = validate_steer_run(run, cell.task, cell.validation_episodes, trust=True)
            figures[VALIDATED_RULE] = {
                **_rule_figures(lambda obs: winner.predict(obs, deterministic=True)[0], cell, study, wrap),
                "selected": table["selected"],
                "validation": [[entry["steps"], entry["rule"], round(entry["mean_return"], 4)] for entry in table["entries"]],
            }
        return figures, {}
    figures = {"deterministic": _rule_figures(controllers["ppo"], cell, study, wrap)}
    at_steps = {}
    saved = dict(checkpoints(run))
    for steps in cell.eval_at:
        if steps not in saved:
            raise StudyError(f"{cell.name}: no checkpoint at {steps} steps to evaluate (have {sorted(saved)})")
        model = saved[steps]
        at_steps[str(steps)] = {
            "deterministic": _rule_figures(
                controller_from_model("ppo", model, run_vecnormalize(run, cell.task, model)), cell, study, wrap
            )
        }
    return figures, at_steps


def cached_evaluation(cell: Cell, run: Path, study: Study) -> tuple[dict[str, Any], dict[str, Any]]:
    """``evaluate``, or its record in the run folder when another study already evaluated this run (the run
    folder is keyed by everything that determines it) under the same protocol (episodes, episode seeds)."""
    record_path = run / EVALUATION_RECORD
    protocol = {
        "episodes": study.episodes,
        "eval_seed": study.eval_seed,
        "eval_at": list(cell.eval_at),
        "evaluation": EVALUATION_VERSION,
    }
    if cell.validation_episodes is not None:
        protocol["validation_episodes"] = cell.validation_episodes
    if cell.task in study.eval_env_kwargs:
        protocol["env_kwargs"] = study.eval_env_kwargs[cell.task]
    if record_path.is_file():
        record = json.loads(record_path.read_text())
        if record.get("protocol") == protocol:
            return record["eval"], record["eval_at"]
    figures, at_steps = evaluate(cell, run, study)
    write_result(record_path, {"protocol": protocol, "eval": figures, "eval_at": at_steps})
    return figures, at_steps


def run_cell(study: Study, cell: Cell, runs_folder: Path, results_folder: Path) -> dict[str, Any]:
    """Train and evaluate one cell; the result as written to its file."""
    th.set_num_threads(1)
    run = train(cell, runs_folder)
    record = json.loads((run / TRAINING_RECORD).read_text())
    env_steps = saved_timesteps(final_model(run, cell.task))
    base = None
    if cell.base is not None:
        base = json.loads(cell_result_path(results_folder, cell.base).read_text())
    steps_offset = 0 if base is None else base["total_env_steps"]
    wall_offset = 0.0 if base is None else base["total_wall_s"]
    started = time.monotonic()
    figures, at_steps = cached_evaluation(cell, run, study)
    result = {
        "study": study.name,
        "cell": cell.name,
        "task": cell.task,
        "method": cell.method,
        "seed": cell.seed,
        "settings": dict(cell.settings),
        "env_steps": env_steps,
        "wall_s": round(record["wall_s"], 2),
        "total_env_steps": env_steps + steps_offset,  # a steergenpo cell: stage 1 + stage 2
        "total_wall_s": round(record["wall_s"] + wall_offset, 2),
        "resumed_from_steps": record["resumed_from_steps"],
        # a resumed run's envs are reseeded with its seed plus the checkpoint's steps (the episodes are not replayed)
        "resumed_env_seed": None if record["resumed_from_steps"] is None else cell.seed + record["resumed_from_steps"],
        "eval_wall_s": round(time.monotonic() - started, 2),
        "episodes": study.episodes,
        "eval_seeds": [study.eval_seed, study.eval_seed + study.episodes - 1],
        "eval": figures,
        "eval_at": at_steps,
        "final_latent_std": final_latent_std(final_model(run, cell.task)) if cell.method == "steergenpo" else None,
        "base": None if cell.base is None else cell.base.name,
        "base_n_timesteps": None if cell.base is None else cell.base.n_timesteps,
        "run": str(run),
        "config": {key: value for key, value in effective_config(cell).items() if key != "vec_env_wrapper"}
        | _wrapper_args(run, cell),
        "curve": learning_curve(run, steps_offset, wall_offset),
        "code": code_revision(),
        "torch_threads": th.get_num_threads(),
        "cpu": os.cpu_count(),
        "cpu_model": cpu_model(),
    }
    return result


def code_revision() -> dict[str, str]:
    """The code a cell ran on: the package version and the SHA-256 of its Python sources and zoo configs (a hash, not
    ``git describe``: an installed package has no repository)."""
    from sgpo_sb3.version import __version__

    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted([*root.rglob("*.py"), *root.rglob("*.yml")]):
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return {"version": __version__, "source_sha256": digest.hexdigest()[:16]}


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, else what ``platform`` reports): cells' wall times compare
    only between cells that ran on one model."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") and ":" in line:
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def _wrapper_args(run: Path, cell: Cell) -> dict[str, Any]:
    if cell.method != "steergenpo":
        return {}
    from sgpo_sb3.zoo.steering import BASE_ARGUMENTS, saved_latent_wrapper

    wrapper = saved_latent_wrapper(run, cell.task)
    return {"latent_wrapper": {key: value for key, value in wrapper.items() if key not in BASE_ARGUMENTS}}


LOCK_FILE = "cell.lock"


class CellInUse(StudyError):
    """Another worker holds the cell's run folder."""


@contextlib.contextmanager
def cell_lock(folder: Path):
    """Hold an exclusive lock on the cell's run folder while it trains and evaluates (``run_lock``): a second worker on
    the same cell (say, of another study on the same runs folder) refuses to start instead of training beside it."""
    try:
        with run_lock(folder, LOCK_FILE, "another worker"):
            yield
    except RunInUse as error:
        raise CellInUse(str(error)) from None


def write_result(path: Path, result: dict[str, Any]) -> None:
    """Written all at once: a killed worker never leaves a half-written result."""
    atomic_write(path, json.dumps(result, indent=1) + "\n")


def execute_cell(study: Study, cell: Cell, runs_folder: Path, results_folder: Path, write: bool = True) -> dict[str, Any]:
    """Train and evaluate ``cell`` (the caller holds its :func:`cell_lock`), print its summary line, and write its
    result file unless ``write`` is False (a Ray driver without a shared filesystem writes it); returns the result."""
    result = run_cell(study, cell, runs_folder, results_folder)
    if write:
        write_result(cell_result_path(results_folder, cell), result)
    summary = ", ".join(f"{rule} {figures['mean']:.2f} +/- {figures['std']:.2f}" for rule, figures in result["eval"].items())
    print(f"{cell.name}: {result['env_steps']} env steps in {result['wall_s']:.0f} s; {summary}", flush=True)
    return result


def main(argv: list[str]) -> int:
    study_path, cell_name, runs_folder, results_folder, *expected_key = argv
    study = load_study(Path(study_path))
    cells = {cell.name: cell for cell in study.cells}
    if cell_name not in cells:
        raise StudyError(f"{study_path} has no cell {cell_name!r}")
    cell = cells[cell_name]
    if expected_key and cell.key() != expected_key[0]:  # the zoo configs changed since `sgpo study` started
        raise StudyError(
            f"{cell_name}: its configuration changed while the study ran (zoo_configs edited?); rerun `sgpo study`"
        )
    path = cell_result_path(Path(results_folder), cell)
    if path.is_file():
        print(f"{cell_name}: already done ({path})")
        return 0
    try:
        with cell_lock(cell.run_folder(Path(runs_folder))):
            execute_cell(study, cell, Path(runs_folder), Path(results_folder))
    except CellInUse as error:
        print(f"{cell_name}: {error}", flush=True)
        return IN_USE_EXIT
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
