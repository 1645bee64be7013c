"""The ``sgpo`` command: rl-zoo3 with GenPO and SteerGenPO registered and the project's configs as defaults.

sgpo train --algo {ppo,genpo} --env ENV [--resume RUN_DIR] [rl-zoo3 train flags]
sgpo steer --env ENV --base RUN_DIR [--resume RUN_DIR] [--validation-episodes K | --last-checkpoint] [rl-zoo3 train flags]
sgpo pipeline [--env ENV (Hopper-v5)] [--seed S] [--n-timesteps N] [--steer-timesteps M] [--log-folder DIR]
sgpo eval --env ENV --run RUN_DIR [--episodes K] [--ppo-run RUN_DIR]
sgpo track --env ENV --run RUN_DIR [--command VX VY WZ] [--episodes K]   (velocity tasks, held command)
sgpo study STUDY.yml [--workers N | --executor ray [--address ADDR]] [--report]   (cells: tasks x methods x seeds x settings)
sgpo export RUN_DIR|MODEL.zip|BUNDLE.zip [--env ENV] --format onnx|torchscript -o FILE
sgpo paths --env ENV --run RUN_DIR [--run ...] [--paths NAME ...] [--path-file F] [--episodes K] [-o DIR] [--record]
sgpo robustness --env ENV --run RUN_DIR [--run ...] [--pushes M ...] [--noise-scales K ...] [--paths] [-o DIR]
sgpo plot --algo ALGO --env ENV [--env ...] -f LOG_DIR [-x steps|episodes|time] [-y reward|length|success] [-o PNG]
sgpo enjoy | record-video [rl-zoo3 flags]      (for ppo, genpo and steergenpo runs)
"""

import argparse
import os
import runpy
import sys
import zipfile
from contextlib import contextmanager
from pathlib import Path

import torch as th
import yaml

from sgpo_envs.tasks.assets import MissingRobotAssetsError
from sgpo_sb3.common.extras import MissingExtraError, require
from sgpo_sb3.steer.steer_genpo import LATENT_RULES
from sgpo_sb3.steer.validation import DEFAULT_VALIDATION_EPISODES, MAX_VALIDATION_EPISODES
from sgpo_sb3.zoo.configs import ALGORITHMS, RL_ZOO3_TUNED, register_algorithms
from sgpo_sb3.zoo.evaluation import controller_from_run, format_table, run_episodes, unique_path, verdict, write_results
from sgpo_sb3.zoo.robustness import FRICTIONS, NOISE_SCALES, PAYLOADS_KG, PUSH_DIRECTIONS, PUSH_MAGNITUDES
from sgpo_sb3.zoo.runs import run_algo, run_model, run_vecnormalize
from sgpo_sb3.zoo.steering import BUNDLE_FILE, TRUST_FLAG, controller_from_steer_run, deploy_steer_run
from sgpo_sb3.zoo.training import command_line, steer, zoo_train
from sgpo_sb3.zoo.velocity import format_grid, format_tracking, track_command, track_grid, write_tracking

# The README's main job: Hopper-v5, GenPO 100k + stage 2 100k env steps with the zoo configs' defaults, one torch
# thread: a short run that shows both stages and the validated bundle (its wall time: docs/results/main_job).
DEFAULT_ENV = "Hopper-v5"
DEFAULT_STAGE1_TIMESTEPS = 100_000
DEFAULT_STAGE2_TIMESTEPS = 100_000


def bounded_int(low: int, high: int):
    """argparse type: an integer in [low, high]."""

    def parse(text: str) -> int:
        value = positive_int(text) if low >= 1 else int(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in [{low}, {high}], got {value}")
        return value

    return parse


validation_episodes = bounded_int(1, MAX_VALIDATION_EPISODES)  # validation episodes per candidate
seed_int = bounded_int(0, 2**32 - 1)  # a reset seed: numpy's SeedSequence takes no negative one


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (episode counts)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


@contextmanager
def _one_thread():
    """Single-observation inference: more torch threads only add synchronisation."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    try:
        yield
    finally:
        th.set_num_threads(threads)


def evaluate(
    env_id: str, steer_run: Path, episodes: int, seed: int, ppo_run: Path | None = None, loaded=None, trust: bool = False
) -> dict:
    """Figures of the three latent rules on one frozen generator (and of a PPO run), printed and written.

    ``loaded``: the (controller, wrapper arguments) of ``controller_from_steer_run``, if already loaded.
    """
    if ppo_run is not None and run_algo(Path(ppo_run)) != "ppo":
        raise ValueError(f"--ppo-run {ppo_run} is not a PPO run (it is a {run_algo(Path(ppo_run))!r} run)")
    controller, wrapper = loaded if loaded is not None else controller_from_steer_run(steer_run, env_id, trust)
    results = {}
    with _one_thread():
        for rule in LATENT_RULES:
            controller.latent_rule = rule
            th.manual_seed(seed)  # the random rule's draws, as `sgpo study` evaluates
            results[rule] = run_episodes(lambda obs: controller.predict(obs, deterministic=True)[0], env_id, episodes, seed)
        bundle = Path(steer_run) / BUNDLE_FILE
        if bundle.is_file():  # the controller `sgpo steer` deployed (validated, or the last model)
            from sgpo_sb3 import SteerGenPO

            deployed = SteerGenPO.load(bundle, device="cpu")
            results["deployed"] = run_episodes(
                lambda obs: deployed.predict(obs, deterministic=True)[0], env_id, episodes, seed
            )
        if ppo_run is not None:
            results["ppo"] = run_episodes(controller_from_run(Path(ppo_run), env_id, "ppo"), env_id, episodes, seed)
    title = f"{env_id}: {episodes} episodes per rule (seeds {seed}..{seed + episodes - 1}), frozen generator {wrapper['base']}"
    print(format_table(results, title))
    for line in verdict(results):
        print(line)
    json_path, csv_path = write_results(results, Path(steer_run))
    print(f"wrote {json_path} and {csv_path}")
    return results


def track(
    env_id: str, run: Path, command: tuple[float, float, float] | None, episodes: int, seed: int, trust: bool = False
) -> dict:
    """Hold ``command`` (None: every command of the grid) on a velocity task and measure the run's base velocity;
    printed and written to the run."""
    run = Path(run)
    algo = run_algo(run)
    if algo == "steergenpo":
        steered = controller_from_steer_run(run, env_id, trust)[0]
        controller = lambda obs: steered.predict(obs, deterministic=True)[0]  # noqa: E731
    elif algo in ("ppo", "genpo"):
        controller = controller_from_run(run, env_id, algo)
    else:
        raise ValueError(f"{run} is not inside a ppo, genpo or steergenpo folder of an rl-zoo3 log (<log>/<algo>/<ENV>_<id>)")
    title = f"{env_id}: {algo} run {run}, {episodes} episodes (seeds {seed}..{seed + episodes - 1})"
    with _one_thread():
        if command is None:
            results = {"algo": algo, "run": str(run), "env": env_id, **track_grid(controller, env_id, episodes, seed)}
            print(format_grid(results, title))
            print(f"wrote {write_tracking(results, run, 'command_grid.json')}")
            return results
        results = {"algo": algo, "run": str(run), **track_command(controller, env_id, command, episodes, seed)}
    print(format_tracking(results, title))
    print(f"wrote {write_tracking(results, run)}")
    return results


def pipeline(args: argparse.Namespace) -> dict:
    """Stage 1, stage 2, the validated SteerGenPO bundle, then the latent-rule evaluation; everything it printed is also
    written to ``<log-folder>/pipeline.json`` (settings, each stage's wall time, the validation table, the rules)."""
    import json
    import platform
    import time

    from sgpo_sb3.zoo.study_cell import code_revision, cpu_model

    common = [
        "--seed",
        str(args.seed),
        "-f",
        str(args.log_folder),
        "--num-threads",
        str(args.num_threads),
        "--eval-freq",
        "-1",
    ]
    common += ["--no-progress"] if args.no_progress else []
    started = time.monotonic()
    base_run = zoo_train("genpo", args.env, [*common, "-n", str(args.n_timesteps)])
    stage1 = time.monotonic()
    steer_run = steer(args.env, base_run, [*common, "-n", str(args.steer_timesteps)])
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


def study_command(args: argparse.Namespace) -> int:
    """``sgpo study``: run the study's unfinished cells (exit 1 if any failed), or write its report."""
    from sgpo_sb3.zoo.scheduler import run_study

    if args.report and args.cells:
        raise ValueError("--cells selects cells to run; --report aggregates every finished cell")
    if args.beside and not args.report:
        raise ValueError("--beside applies to --report")
    if args.report:
        from sgpo_sb3.zoo.study_report import write_report

        for path in write_report(args.study_file, args.results_folder, args.beside):
            print(f"wrote {path}")
        return 0
    options = {}
    if args.executor == "ray":
        options = {
            "address": args.address,
            "cpus_per_cell": args.cpus_per_cell,
            "gpus_per_cell": args.gpus_per_cell,
            "shared": not args.no_shared_fs,
        }
    elif args.address is not None or args.cpus_per_cell is not None or args.gpus_per_cell is not None or args.no_shared_fs:
        raise ValueError("--address, --cpus-per-cell, --gpus-per-cell and --no-shared-fs apply to --executor ray")
    options = {key: value for key, value in options.items() if value is not None}
    return (
        1
        if run_study(
            args.study_file,
            args.workers,
            args.runs_folder,
            args.results_folder,
            args.executor,
            args.max_retries,
            only=args.cells,
            **options,
        )
        else 0
    )


def export_command(args: argparse.Namespace) -> Path:
    """``sgpo export``: SteerGenPO (steer rule) or GenPO-zero of the source, as one file."""
    from sgpo_sb3.common.export import export_genpo

    source = Path(args.source)
    if source.is_dir():
        if args.env is None:
            raise ValueError(f"{source} is a run folder: give its --env")
        algo = run_algo(source)
        if algo == "steergenpo":
            return controller_from_steer_run(source, args.env, args.trust_pickles)[0].export(args.output, args.format)
        if algo != "genpo":
            raise ValueError(f"{source} is a {algo!r} run; export takes genpo and steergenpo runs (a PPO policy is SB3's own)")
        model = run_model(source, args.env)
        return export_genpo(
            ALGORITHMS["genpo"][0].load(model, device="cpu"),
            args.output,
            args.format,
            run_vecnormalize(source, args.env, model),
        )
    if not source.is_file():
        raise FileNotFoundError(f"nothing to export at {source}")
    try:
        with zipfile.ZipFile(source) as archive:
            is_bundle = "sgpo_bundle.json" in archive.namelist()
    except zipfile.BadZipFile:
        raise ValueError(f"{source} is not a zip file (a SteerGenPO bundle or an SB3 model zip), or it is truncated") from None
    if is_bundle:
        from sgpo_sb3 import SteerGenPO

        return SteerGenPO.load(source, device="cpu").export(args.output, args.format)
    if not args.trust_pickles:
        raise ValueError(
            f"{source} is not a SteerGenPO bundle (no sgpo_bundle.json): as an SB3 model zip it is unpickled, which can run "
            f"code; pass {TRUST_FLAG} if you trust it"
        )
    return export_genpo(ALGORITHMS["genpo"][0].load(source, device="cpu"), args.output, args.format, args.normalization)


def paths_command(args: argparse.Namespace) -> dict:
    """``sgpo paths``: every controller of the given runs on every path; the table printed, results written."""
    from sgpo_envs.planning import load_path_file, reference_paths
    from sgpo_sb3.zoo.paths import controllers_of_runs, format_path_table, path_study, velocity_env, write_path_results

    known = reference_paths()
    names = list(known) if args.paths is None and not args.path_file else list(args.paths or [])
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ValueError(f"unknown path(s) {unknown}; known: {sorted(known)} (or give --path-file)")
    selected = {name: known[name] for name in names}
    for file in args.path_file:
        path = load_path_file(file)
        selected[path.name] = path
    velocity_env(args.env, 1.0).close()  # a non-velocity task fails here, before any model is loaded
    controllers, sources = controllers_of_runs(args.runs, args.env, args.trust_pickles)
    from sgpo_envs.planning import PlannerParams

    params = PlannerParams(turn_speed=args.turn_speed)
    results = path_study(
        controllers, args.env, selected, args.episodes, args.seed, record=args.output if args.record else None, params=params
    )
    results["runs"] = sources  # the run folder of each controller
    print(format_path_table(results))
    for written in write_path_results(results, args.output):
        print(f"wrote {written}")
    return results


def robustness_command(args: argparse.Namespace) -> dict:
    """``sgpo robustness``: push recovery, sensor noise, friction, payload (and the paths under the training pushes and
    noise) for every controller of the runs; the table printed, JSON, CSV and figure written."""
    from sgpo_sb3.zoo.paths import controllers_of_runs
    from sgpo_sb3.zoo.robustness import check_values, disturbed_robot, format_robustness, robustness, write_robustness
    from sgpo_sb3.zoo.velocity import velocity_task

    for name, allow_zero in (("pushes", False), ("noise_scales", True), ("frictions", False), ("payloads", True)):
        check_values(name, getattr(args, name), allow_zero)
    import gymnasium as gym

    velocity_task(gym.make(args.env), args.env)  # a task without velocity commands fails here, before any model loads
    disturbed_robot(args.env)
    controllers, sources = controllers_of_runs(args.runs, args.env, args.trust_pickles)
    from sgpo_envs.planning import PlannerParams, reference_paths

    paths = reference_paths() if args.paths else None
    results = robustness(
        controllers,
        args.env,
        args.seed,
        args.episodes,
        args.pushes,
        args.directions,
        args.trials,
        args.noise_scales,
        args.frictions,
        args.payloads,
        paths,
        PlannerParams(turn_speed=args.turn_speed),
    )
    results["runs"] = sources
    print(format_robustness(results))
    for written in write_robustness(results, args.output):
        print(f"wrote {written}")
    return results


def plot_command(args: argparse.Namespace) -> Path:
    """``sgpo plot``: rl-zoo3's plot_train (training curves from the runs' monitor files) drawn into a PNG."""
    require("seaborn", "report", "sgpo plot (rl-zoo3's plot scripts)")
    matplotlib = require("matplotlib", "report", "sgpo plot")
    matplotlib.use("Agg")
    from matplotlib import pyplot as plt
    from rl_zoo3.plots.plot_train import plot_train

    from sgpo_sb3.zoo.evaluation import unique_path

    folder = Path(args.exp_folder) / args.algo
    envs = [env.replace("/", "-") for env in args.envs]  # rl-zoo3's run folders: <log>/<algo>/<env with / as ->_<id>
    missing = [env for env in envs if not list(folder.glob(f"{env}_*"))]
    if missing:
        raise FileNotFoundError(f"no {args.algo} runs of {missing} under {folder} (<log>/<algo>/<ENV>_<id>)")
    output = unique_path(Path(args.output))
    output.parent.mkdir(parents=True, exist_ok=True)
    flags = [
        "-a",
        args.algo,
        "-e",
        *envs,
        "-f",
        str(args.exp_folder),
        "-x",
        args.x_axis,
        "-y",
        args.y_axis,
        "-w",
        str(args.episode_window),
    ]
    shown = plt.show
    plt.show = lambda *_, **__: plt.gcf().savefig(output, dpi=100, bbox_inches="tight")
    try:
        with command_line(["plot_train", *flags]):
            plot_train()
    finally:
        plt.show = shown
        plt.close("all")
    return output


def _passthrough(module: str, rest: list[str]) -> None:
    register_algorithms()
    import sgpo_envs  # noqa: F401  (registers the project's tasks)

    with command_line(["sgpo", *rest]):
        if module == "rl_zoo3.enjoy":
            from rl_zoo3.enjoy import enjoy

            enjoy()
        else:
            runpy.run_module(module, run_name="__main__")


TRUST_PACKAGE_FLAG = "--trust-package"
TRUST_PACKAGE_HELP = (
    "a package whose classes -params and configs may name (callbacks, wrappers, policies, buffers) besides sgpo's, SB3's, "
    "Gymnasium's and rl-zoo3's (repeatable; its modules are imported)"
)
TRUST_HELP = "load SB3 model zips a run folder leads to although their origin is not checked (unpickling can run code)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sgpo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)

    train = commands.add_parser("train", help="stage 1 (genpo) or the PPO baseline, rl-zoo3 flags pass through")
    train.add_argument(
        "--algo",
        required=True,
        choices=["ppo", "genpo", *RL_ZOO3_TUNED],
        help="ppo_zoo: PPO with rl-zoo3's own tuned hyper-parameters",
    )
    train.add_argument("--env", required=True)
    train.add_argument(
        "--resume",
        type=Path,
        help="continue this run folder from its latest checkpoint, with the seed, budget and hyper-parameters it was "
        "started with (-n sets a new total budget)",
    )

    for trainer in (train,):
        trainer.add_argument(
            TRUST_PACKAGE_FLAG, dest="trust_packages", action="append", default=[], metavar="PACKAGE", help=TRUST_PACKAGE_HELP
        )

    steer_parser = commands.add_parser("steer", help="stage 2: stock PPO on the latent wrapper around a frozen run")
    steer_parser.add_argument("--env", required=True)
    steer_parser.add_argument("--base", required=True, type=Path, help="run folder of the frozen GenPO")
    steer_parser.add_argument(
        "--resume",
        type=Path,
        help="continue this steer run folder from its latest checkpoint, with the settings it was started with",
    )
    steer_parser.add_argument(
        TRUST_PACKAGE_FLAG, dest="trust_packages", action="append", default=[], metavar="PACKAGE", help=TRUST_PACKAGE_HELP
    )
    selection = steer_parser.add_mutually_exclusive_group()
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

    pipe = commands.add_parser("pipeline", help="stage 1 + stage 2 + bundle + evaluation")
    pipe.add_argument("--env", default=DEFAULT_ENV)
    pipe.add_argument("--seed", type=seed_int, default=0)
    pipe.add_argument("--n-timesteps", type=int, default=DEFAULT_STAGE1_TIMESTEPS, help="stage-1 budget (-1: genpo.yml's)")
    pipe.add_argument(
        "--steer-timesteps", type=int, default=DEFAULT_STAGE2_TIMESTEPS, help="stage-2 budget (-1: steergenpo.yml's)"
    )
    pipe.add_argument("--log-folder", type=Path, default=Path("logs"))
    pipe.add_argument("--episodes", type=positive_int, default=10)
    pipe.add_argument("--eval-seed", type=seed_int, default=1000)
    pipe.add_argument("--num-threads", type=positive_int, default=1, help="torch threads for training (1: as the studies ran)")
    pipe.add_argument("--no-progress", action="store_true")

    evaluation = commands.add_parser("eval", help="random / zero / steer latent rules on one frozen generator")
    evaluation.add_argument("--env", required=True)
    evaluation.add_argument("--run", required=True, type=Path, help="a steer run folder")
    evaluation.add_argument("--episodes", type=positive_int, default=10)
    evaluation.add_argument("--seed", type=seed_int, default=1000)
    evaluation.add_argument("--ppo-run", type=Path, default=None)
    evaluation.add_argument(TRUST_FLAG, dest="trust_pickles", action="store_true", help=TRUST_HELP)

    tracking = commands.add_parser("track", help="hold a velocity command on a velocity task and measure the base")
    tracking.add_argument("--env", required=True)
    tracking.add_argument("--run", required=True, type=Path, help="a ppo, genpo or steergenpo run folder")
    tracking.add_argument(
        "--command", dest="velocity_command", type=float, nargs=3, default=(1.0, 0.0, 0.0), metavar=("VX", "VY", "WZ")
    )
    tracking.add_argument(
        "--grid",
        action="store_true",
        help="every command of the fixed grid (turning in place, walking turns, straight, "
        "standing): per command |v_xy| and |w_z| errors and falls, to command_grid.json",
    )
    tracking.add_argument("--episodes", type=positive_int, default=5)
    tracking.add_argument("--seed", type=seed_int, default=1000)
    tracking.add_argument(TRUST_FLAG, dest="trust_pickles", action="store_true", help=TRUST_HELP)

    paths = commands.add_parser("paths", help="closed-loop path following with the shared planner, every run on every path")
    paths.add_argument("--env", required=True, help="a velocity task")
    paths.add_argument(
        "--run",
        dest="runs",
        required=True,
        type=Path,
        action="append",
        help="a ppo, genpo or steergenpo run folder (repeatable)",
    )
    paths.add_argument("--paths", nargs="+", default=None, help="reference paths (default: all five)")
    paths.add_argument(
        "--path-file", type=Path, action="append", default=[], help="a path of your own (JSON: name, points, time_limit_s)"
    )
    paths.add_argument("--episodes", type=positive_int, default=3)
    paths.add_argument("--seed", type=seed_int, default=1000)
    paths.add_argument("-o", "--output", type=Path, default=Path("path_following"), help="folder for the JSON, CSV and figure")
    paths.add_argument(
        "--turn-speed",
        type=float,
        default=0.0,
        help="the shared planner's forward speed while turning (m/s; 0: turn in place)",
    )
    paths.add_argument(
        "--record",
        action="store_true",
        help="also write each controller's first episode on each path as an mp4 (MUJOCO_GL=egl)",
    )
    paths.add_argument(TRUST_FLAG, dest="trust_pickles", action="store_true", help=TRUST_HELP)

    export = commands.add_parser(
        "export", help="the deterministic controller as one ONNX or TorchScript file (raw observation in)"
    )
    export.add_argument("source", type=Path, help="a SteerGenPO bundle, a GenPO model zip, or a genpo / steergenpo run folder")
    export.add_argument("--env", default=None, help="the env id (needed for a run folder)")
    export.add_argument("--format", choices=["onnx", "torchscript"], default="onnx")
    export.add_argument(
        "--normalization", type=Path, default=None, help="a GenPO model zip's VecNormalize statistics (trusted pickle)"
    )
    export.add_argument("-o", "--output", type=Path, required=True)
    export.add_argument(TRUST_FLAG, dest="trust_pickles", action="store_true", help=TRUST_HELP)

    study = commands.add_parser("study", help="run a multi-seed study (studies/*.yml) as resumable cells, or --report it")
    study.add_argument("study_file", type=Path, help="the study file (YAML)")
    study.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes, one torch thread each (default: one per core; --executor local)",
    )
    study.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help='worker processes here, or Ray tasks (pip install "sgpo[ray]")',
    )
    study.add_argument(
        "--address", default=None, help="--executor ray: the cluster's address (default: a Ray instance on this machine)"
    )
    study.add_argument("--cpus-per-cell", type=float, default=None, help="--executor ray: Ray CPUs per cell (default 1)")
    study.add_argument("--gpus-per-cell", type=float, default=None, help="--executor ray: Ray GPUs per cell (default 0)")
    study.add_argument(
        "--no-shared-fs", action="store_true", help="--executor ray: the nodes do not see the runs and results folders"
    )
    study.add_argument(
        "--max-retries",
        type=int,
        default=3,
        help="times a cell whose worker died is started again, resuming its checkpoint (default 3)",
    )
    study.add_argument(
        "--cells",
        action="append",
        default=[],
        metavar="PATTERN",
        help="run only the cells whose names match this shell-style pattern (repeatable; e.g. 'Humanoid-v5__*'), with "
        "the GenPO base of each stage-2 cell selected",
    )
    study.add_argument(
        "--report", action="store_true", help="aggregate the finished cells into summary.json, summary.md and figures"
    )
    study.add_argument(
        "--beside",
        action="append",
        type=Path,
        default=[],
        metavar="STUDY_FILE",
        help="--report: judge the same orderings on another study's finished cells (docs/results/<study>) and write "
        "them beside this study's in claims.md (repeatable)",
    )
    study.add_argument("--runs-folder", type=Path, default=None, help="checkpoints and logs (default: runs/<study>)")
    study.add_argument(
        "--results-folder", type=Path, default=None, help="cell results and summaries (default: docs/results/<study>)"
    )

    robust = commands.add_parser(
        "robustness", help="push recovery, sensor noise, friction, payload and disturbed paths on a velocity task"
    )
    robust.add_argument("--env", required=True, help="a velocity task with a disturbed version (H1, legs-only G1)")
    robust.add_argument("--run", dest="runs", required=True, type=Path, action="append", help="a run folder (repeatable)")
    robust.add_argument("--pushes", type=float, nargs="+", default=list(PUSH_MAGNITUDES), help="push magnitudes (m/s)")
    robust.add_argument("--directions", type=bounded_int(1, 64), default=PUSH_DIRECTIONS, help="push directions")
    robust.add_argument("--trials", type=bounded_int(1, 100), default=1, help="trials per magnitude and direction")
    robust.add_argument(
        "--noise-scales", type=float, nargs="+", default=list(NOISE_SCALES), help="observation noise, x the training ranges"
    )
    robust.add_argument("--frictions", type=float, nargs="+", default=list(FRICTIONS), help="foot friction values")
    robust.add_argument("--payloads", type=float, nargs="+", default=list(PAYLOADS_KG), help="mass added to the base (kg)")
    robust.add_argument("--paths", action="store_true", help="also the five paths under the training pushes and noise")
    robust.add_argument("--turn-speed", type=float, default=0.0, help="--paths: the planner's forward speed while turning")
    robust.add_argument("--episodes", type=positive_int, default=3, help="episodes per noise / friction / payload value")
    robust.add_argument("--seed", type=seed_int, default=3000)
    robust.add_argument("-o", "--output", type=Path, default=Path("robustness"), help="folder for the JSON, CSV and figure")
    robust.add_argument(TRUST_FLAG, dest="trust_pickles", action="store_true", help=TRUST_HELP)

    plot = commands.add_parser("plot", help="training curves of runs (rl-zoo3's plot_train) written to a PNG")
    plot.add_argument("--algo", required=True, choices=sorted({"ppo", *ALGORITHMS}))
    plot.add_argument("--env", dest="envs", required=True, nargs="+")
    plot.add_argument("-f", "--exp-folder", required=True, type=Path, help="the log folder (holding <algo>/<ENV>_<id>)")
    plot.add_argument("-x", "--x-axis", choices=["steps", "episodes", "time"], default="steps")
    plot.add_argument("-y", "--y-axis", choices=["reward", "length", "success"], default="reward")
    plot.add_argument("-w", "--episode-window", type=positive_int, default=100, help="rolling window (episodes)")
    plot.add_argument("-o", "--output", type=Path, default=Path("training_curves.png"), help="the PNG (never overwritten)")

    for name in ("enjoy", "record-video"):
        commands.add_parser(name, help=f"rl-zoo3 {name} for ppo, genpo and steergenpo runs", add_help=False)
    return parser


OPTIMIZE_FLAGS = {"-optimize", "--optimize-hyperparameters"}  # rl-zoo3's


def trust_packages(names: list[str]) -> None:
    """``--trust-package`` names, checked, for the name checks of this process (``sgpo_sb3.zoo.names``)."""
    from sgpo_sb3.zoo.names import TRUST_VARIABLE

    for package in names:
        if not package.isidentifier():
            raise ValueError(f"{TRUST_PACKAGE_FLAG} {package!r}: not a package name")
    if names:
        os.environ[TRUST_VARIABLE] = ",".join(names)


def steer_command(args: argparse.Namespace, rest: list[str]) -> None:
    run = steer(args.env, args.base, rest, resume=args.resume)
    if OPTIMIZE_FLAGS & set(rest):  # a tuning: its trials are the result, no trained controller to deploy
        return
    deploy_steer_run(run, args.env, None if args.last_checkpoint else args.validation_episodes, trust=True)


def track_command_line(args: argparse.Namespace) -> None:
    command = None if args.grid else tuple(args.velocity_command)
    track(args.env, args.run, command, args.episodes, args.seed, args.trust_pickles)


# command -> what runs it (its return value: an exit code where it is an int)
COMMANDS = {
    "train": lambda args, rest: zoo_train(args.algo, args.env, rest, resume=args.resume),
    "steer": steer_command,
    "pipeline": lambda args, rest: pipeline(args),
    "eval": lambda args, rest: evaluate(args.env, args.run, args.episodes, args.seed, args.ppo_run, trust=args.trust_pickles),
    "track": lambda args, rest: track_command_line(args),
    "study": lambda args, rest: study_command(args),
    "paths": lambda args, rest: paths_command(args),
    "export": lambda args, rest: print(f"wrote {export_command(args)}"),
    "plot": lambda args, rest: print(f"wrote {plot_command(args)}"),
    "robustness": lambda args, rest: robustness_command(args),
    "enjoy": lambda args, rest: _passthrough("rl_zoo3.enjoy", rest),
    "record-video": lambda args, rest: _passthrough("rl_zoo3.record_video", rest),
}
TAKES_ZOO_FLAGS = ("train", "steer", "enjoy", "record-video")  # the others refuse arguments they do not know


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if rest and args.command not in TAKES_ZOO_FLAGS:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    try:
        trust_packages(getattr(args, "trust_packages", []))
        code = COMMANDS[args.command](args, rest)
    except (
        ValueError,
        OSError,
        zipfile.BadZipFile,
        yaml.YAMLError,
        MissingExtraError,
        MissingRobotAssetsError,
    ) as error:  # bad input, files, extras: rc 2
        print(f"sgpo {args.command}: error: {error}", file=sys.stderr)
        return 2
    return code if isinstance(code, int) else 0


if __name__ == "__main__":
    sys.exit(main())
