"""``sgpo train``, ``steer``, ``pipeline``, and rl-zoo3's ``enjoy`` and ``record-video`` for sgpo's runs."""

import argparse
import json
import platform
import runpy
import time
from pathlib import Path

from sgpo_sb3.commands.arguments import Command, add_trust_package_flag, positive_int, seed_int, validation_episodes
from sgpo_sb3.commands.evaluating import add_planner_arguments, evaluate, planner_params
from sgpo_sb3.steer.validation import DEFAULT_VALIDATION_EPISODES
from sgpo_sb3.zoo.configs import RL_ZOO3_TUNED, register_algorithms
from sgpo_sb3.zoo.evaluation import unique_path
from sgpo_sb3.zoo.steering import deploy_steer_run
from sgpo_sb3.zoo.training import TrainSpec, command_line, spec_from_command_line, train

# The README's main job: Hopper-v5, GenPO 100k + stage 2 100k env steps with the zoo configs' defaults, one torch
# thread: a short run that shows both stages and the validated bundle (its wall time: docs/results/main_job).
DEFAULT_ENV = "Hopper-v5"
DEFAULT_STAGE1_TIMESTEPS = 100_000
DEFAULT_STAGE2_TIMESTEPS = 100_000
OPTIMIZE_FLAGS = {"-optimize", "--optimize-hyperparameters"}  # rl-zoo3's


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--algo",
        required=True,
        choices=["ppo", "genpo", *RL_ZOO3_TUNED],
        help="ppo_zoo: PPO with rl-zoo3's own tuned hyper-parameters",
    )
    parser.add_argument("--env", required=True)
    parser.add_argument(
        "--resume",
        type=Path,
        help="continue this run folder from its latest checkpoint, with the seed, budget and hyper-parameters it was "
        "started with (-n sets a new total budget)",
    )
    add_trust_package_flag(parser)


def add_steer_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True)
    parser.add_argument("--base", required=True, type=Path, help="run folder of the frozen GenPO")
    parser.add_argument(
        "--resume",
        type=Path,
        help="continue this steer run folder from its latest checkpoint, with the settings it was started with",
    )
    add_trust_package_flag(parser)
    selection = parser.add_mutually_exclusive_group()
    selection.add_argument(
        "--validation-episodes",
        type=validation_episodes,
        default=DEFAULT_VALIDATION_EPISODES,
        help="validation episodes per candidate (the zero latent and every checkpoint); the best goes into the bundle "
        f"(default {DEFAULT_VALIDATION_EPISODES})",
    )
    selection.add_argument(
        "--last-checkpoint",
        action="store_true",
        help="the paper's recipe: bundle the last model, steered, with no validation and no selection",
    )
    parser.add_argument(
        "--validate-on",
        choices=["return", "paths"],
        default="return",
        help="rank the candidates by validation return, or (velocity tasks) by the reference-path episodes they complete "
        "behind the shared planner (--validation-episodes per path)",
    )
    add_planner_arguments(parser)


def train_command(args: argparse.Namespace, rest: list[str]) -> None:
    train(spec_from_command_line(args.algo, args.env, rest, resume=args.resume))


def stale_validation(run: Path, validate_on: str | None) -> list[Path]:
    """The validation files in ``run`` that a deployment by ``validate_on`` (``"return"``, ``"paths"``, or None: the
    last checkpoint, unranked) would leave beside a bundle they do not describe (they rank an earlier deployment's
    candidates)."""
    from sgpo_sb3.zoo.path_validation import PATH_VALIDATION_FILE
    from sgpo_sb3.zoo.steering import VALIDATION_FILE

    written = {"return": VALIDATION_FILE, "paths": PATH_VALIDATION_FILE}.get(validate_on or "")
    return [run / name for name in (VALIDATION_FILE, PATH_VALIDATION_FILE) if name != written and (run / name).is_file()]


def steer_command(args: argparse.Namespace, rest: list[str]) -> None:
    deployment = None if args.last_checkpoint else args.validate_on
    if args.resume is not None and (stale := stale_validation(args.resume, deployment)):
        raise ValueError(
            f"{', '.join(map(str, stale))}: an earlier deployment's validation, which this one would leave beside a bundle "
            "it does not describe; move it out of the run folder first (or deploy as that run did)"
        )
    spec = spec_from_command_line("steergenpo", args.env, rest, resume=args.resume, base_run=args.base)
    paths_planner = None
    if args.validate_on != "paths" and (args.turn_speed != 0.0 or args.reachable_turns):
        raise ValueError("--turn-speed and --reachable-turns set the planner of --validate-on paths; give it too")
    if args.validate_on == "paths":
        if args.last_checkpoint:
            raise ValueError("--validate-on paths ranks candidates; --last-checkpoint deploys the last one unranked")
        import gymnasium as gym

        from sgpo_sb3.zoo.velocity import velocity_task

        velocity_task(gym.make(args.env), args.env)  # a task without velocity commands fails here, before any training
        paths_planner = planner_params(args)
    run = train(spec)
    if OPTIMIZE_FLAGS & set(rest):  # a tuning: its trials are the result, no trained controller to deploy
        return
    if paths_planner is not None:
        from sgpo_sb3.zoo.path_validation import deploy_steer_run_on_paths

        deploy_steer_run_on_paths(run, args.env, args.validation_episodes, paths_planner, trust=True)
    else:
        deploy_steer_run(run, args.env, None if args.last_checkpoint else args.validation_episodes, trust=True)


def add_pipeline_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", default=DEFAULT_ENV)
    parser.add_argument("--seed", type=seed_int, default=0)
    parser.add_argument("--n-timesteps", type=int, default=DEFAULT_STAGE1_TIMESTEPS, help="stage-1 budget (-1: genpo.yml's)")
    parser.add_argument(
        "--steer-timesteps", type=int, default=DEFAULT_STAGE2_TIMESTEPS, help="stage-2 budget (-1: steergenpo.yml's)"
    )
    parser.add_argument("--log-folder", type=Path, default=Path("logs"))
    parser.add_argument("--episodes", type=positive_int, default=10)
    parser.add_argument("--eval-seed", type=seed_int, default=1000)
    parser.add_argument(
        "--num-threads", type=positive_int, default=1, help="torch threads for training (1: as the studies ran)"
    )
    parser.add_argument("--no-progress", action="store_true")


def pipeline(args: argparse.Namespace, rest: list[str]) -> dict:
    """Stage 1, stage 2, the validated SteerGenPO bundle, then the latent-rule evaluation; everything it printed is also
    written to ``<log-folder>/pipeline.json`` (settings, each stage's wall time, the validation table, the rules)."""
    from sgpo_sb3.zoo.study_cell import code_revision, cpu_model

    common = dict(seed=args.seed, log_folder=Path(args.log_folder), num_threads=args.num_threads, eval_freq=-1)
    progress = False if args.no_progress else None
    started = time.monotonic()
    stage1_budget = None if args.n_timesteps == -1 else args.n_timesteps
    base_run = train(TrainSpec("genpo", args.env, n_timesteps=stage1_budget, progress=progress, **common))
    stage1 = time.monotonic()
    stage2_budget = None if args.steer_timesteps == -1 else args.steer_timesteps
    steer_spec = TrainSpec("steergenpo", args.env, n_timesteps=stage2_budget, base_run=base_run, progress=progress, **common)
    steer_run = train(steer_spec)
    stage2 = time.monotonic()
    deploy_steer_run(steer_run, args.env, DEFAULT_VALIDATION_EPISODES, trust=True)  # the pipeline trained its base itself
    results = evaluate(args.env, steer_run, args.episodes, args.eval_seed, trust=True)
    record = {
        "arguments": {key: str(value) if isinstance(value, Path) else value for key, value in vars(args).items()},
        "base_run": str(base_run),
        "steer_run": str(steer_run),
        "wall_s": {
            "stage1": round(stage1 - started, 1),
            "stage2": round(stage2 - stage1, 1),
            "validation_and_evaluation": round(time.monotonic() - stage2, 1),
        },
        "validation": json.loads((steer_run / "validation.json").read_text()),
        "eval_seeds": [args.eval_seed, args.eval_seed + args.episodes - 1],
        "rules": {
            rule: {k: figures[k] for k in ("mean", "std", "smoothness", "episodes")} for rule, figures in results.items()
        },
        "cpu_model": cpu_model(),
        "python": platform.python_version(),
        "code": code_revision(),
    }
    written = unique_path(Path(args.log_folder) / "pipeline.json")
    written.write_text(json.dumps(record, indent=1) + "\n")
    print(f"wrote {written}")
    return results


def passthrough(module: str):
    """rl-zoo3's ``enjoy`` / ``record_video`` on sgpo's algorithms and tasks (their flags as rl-zoo3 has them)."""

    def run(args: argparse.Namespace, rest: list[str]) -> None:
        register_algorithms()
        import sgpo_envs  # noqa: F401  (registers the project's tasks)

        with command_line(["sgpo", *rest]):
            if module == "rl_zoo3.enjoy":
                from rl_zoo3.enjoy import enjoy

                enjoy()
            else:
                runpy.run_module(module, run_name="__main__")

    return run


def no_arguments(parser: argparse.ArgumentParser) -> None:
    """rl-zoo3 parses these commands' flags itself."""


TRAINING = (
    Command(
        "train",
        "stage 1 (genpo) or the PPO baseline, rl-zoo3 flags pass through",
        add_train_arguments,
        train_command,
        takes_zoo_flags=True,
    ),
    Command("steer", "stage 2: stock PPO on the latent wrapper around a frozen run", add_steer_arguments, steer_command, True),
    Command("pipeline", "stage 1 + stage 2 + bundle + evaluation", add_pipeline_arguments, pipeline),
)
ZOO_PASSTHROUGH = tuple(
    Command(name, f"rl-zoo3 {name} for ppo, genpo and steergenpo runs", no_arguments, passthrough(module), True, False)
    for name, module in (("enjoy", "rl_zoo3.enjoy"), ("record-video", "rl_zoo3.record_video"))
)
