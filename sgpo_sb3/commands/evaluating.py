"""``sgpo eval``, ``track``, ``paths`` and ``robustness``: the controllers of run folders on seeded episodes."""

import argparse
from pathlib import Path

import torch as th

from sgpo_envs.planning import PlannerParams
from sgpo_sb3.commands.arguments import Command, add_trust_flag, bounded_int, one_thread, positive_int, seed_int
from sgpo_sb3.steer.steer_genpo import LATENT_RULES
from sgpo_sb3.zoo.evaluation import (
    controller_file,
    controllers_of_run,
    controllers_of_runs,
    format_table,
    rule_controller,
    run_episodes,
    verdict,
    write_results,
)
from sgpo_sb3.zoo.robustness import FRICTIONS, NOISE_SCALES, PAYLOADS_KG, PUSH_DIRECTIONS, PUSH_MAGNITUDES
from sgpo_sb3.zoo.runs import recorded_env_kwargs, recorded_env_wrapper, recorded_run, run_algo
from sgpo_sb3.zoo.steering import BUNDLE_FILE, controller_from_steer_run
from sgpo_sb3.zoo.velocity import format_grid, format_tracking, track_command, track_grid, write_tracking


def evaluate(env_id: str, steer_run: Path, episodes: int, seed: int, ppo_run: Path | None = None, trust: bool = False) -> dict:
    """Figures of the three latent rules on one frozen generator, of the deployed bundle (and of a PPO run), printed
    and written to the run folder; the episodes run on the task as the steer run trained on it (its recorded
    ``--env-kwargs`` and ``env_wrapper``), the PPO run's included."""
    if ppo_run is not None and run_algo(Path(ppo_run)) != "ppo":
        raise ValueError(f"--ppo-run {ppo_run} is not a PPO run (it is a {run_algo(Path(ppo_run))!r} run)")
    steered, wrapper = controller_from_steer_run(steer_run, env_id, trust)
    env_kwargs = recorded_env_kwargs(Path(steer_run))
    wrap = recorded_env_wrapper(Path(steer_run))
    results = {}
    with one_thread():
        for rule in LATENT_RULES:
            th.manual_seed(seed)  # the random rule's draws, as `sgpo study` evaluates
            results[rule] = run_episodes(rule_controller(steered, rule), env_id, episodes, seed, env_kwargs, wrap)
        bundle = Path(steer_run) / BUNDLE_FILE
        if bundle.is_file():  # the controller `sgpo steer` deployed (validated, or the last model)
            from sgpo_sb3 import SteerGenPO

            deployed = SteerGenPO.load(bundle, device="cpu")
            deployed_rule = rule_controller(deployed, deployed.latent_rule)
            results["deployed"] = run_episodes(deployed_rule, env_id, episodes, seed, env_kwargs, wrap)
        if ppo_run is not None:
            ppo = controllers_of_run(Path(ppo_run), env_id)["ppo"]
            results["ppo"] = run_episodes(ppo, env_id, episodes, seed, env_kwargs, wrap)
    settings = [f"{k}={v!r}" for k, v in env_kwargs.items()]
    if wrap is not None:
        settings.append(f"env_wrapper={recorded_run(Path(steer_run))[1]['env_wrapper']!r}")
    task = f"{env_id} ({', '.join(settings)})" if settings else env_id
    title = f"{task}: {episodes} episodes per rule (seeds {seed}..{seed + episodes - 1}), frozen generator {wrapper['base']}"
    print(format_table(results, title))
    for line in verdict(results):
        print(line)
    json_path, csv_path = write_results(results, Path(steer_run))
    print(f"wrote {json_path} and {csv_path}")
    return results


def add_eval_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True)
    parser.add_argument("--run", required=True, type=Path, help="a steer run folder")
    parser.add_argument("--episodes", type=positive_int, default=10)
    parser.add_argument("--seed", type=seed_int, default=1000)
    parser.add_argument("--ppo-run", type=Path, default=None)
    add_trust_flag(parser)


def track(args: argparse.Namespace, rest: list[str]) -> dict:
    """Hold ``--command`` (``--grid``: every command of the grid) on a velocity task and measure the run's base
    velocity (a genpo run: its zero latent); printed and written to the run."""
    run, env_id, episodes, seed = Path(args.run), args.env, args.episodes, args.seed
    algo = run_algo(run)
    controller = next(iter(controllers_of_run(run, env_id, args.trust_pickles, checkpoint_steps=args.checkpoint).values()))
    # the file measured: an unfinished run's newest checkpoint moves on
    model = controller_file(run, env_id, checkpoint_steps=args.checkpoint).name
    title = f"{env_id}: {algo} run {run} ({model}), {episodes} episodes (seeds {seed}..{seed + episodes - 1})"
    with one_thread():
        if args.grid:
            results = {
                "algo": algo,
                "run": str(run),
                "model": model,
                "env": env_id,
                **track_grid(controller, env_id, episodes, seed),
            }
            print(format_grid(results, title))
            print(f"wrote {write_tracking(results, run, 'command_grid.json')}")
            return results
        command = tuple(args.velocity_command)
        results = {"algo": algo, "run": str(run), "model": model, **track_command(controller, env_id, command, episodes, seed)}
    print(format_tracking(results, title))
    print(f"wrote {write_tracking(results, run)}")
    return results


def add_track_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True)
    parser.add_argument("--run", required=True, type=Path, help="a ppo, genpo or steergenpo run folder")
    parser.add_argument(
        "--command", dest="velocity_command", type=float, nargs=3, default=(1.0, 0.0, 0.0), metavar=("VX", "VY", "WZ")
    )
    parser.add_argument(
        "--grid",
        action="store_true",
        help="every command of the fixed grid (turning in place, walking turns, straight, "
        "standing): per command |v_xy| and |w_z| errors and falls, to command_grid.json",
    )
    parser.add_argument("--episodes", type=positive_int, default=5)
    parser.add_argument("--seed", type=seed_int, default=1000)
    parser.add_argument(
        "--checkpoint",
        type=positive_int,
        metavar="STEPS",
        help="a ppo or genpo run: measure its checkpoint of STEPS env steps (rl_model_STEPS_steps.zip), not its model",
    )
    add_trust_flag(parser)


def printed_and_written(results: dict, table: str, written: list[Path]) -> dict:
    """``results``, once its table is printed and the files it was written to are named."""
    print(table)
    for path in written:
        print(f"wrote {path}")
    return results


def add_run_folders(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--run",
        dest="runs",
        required=True,
        type=Path,
        action="append",
        help="a ppo, genpo or steergenpo run folder (repeatable)",
    )


def add_planner_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--turn-speed",
        type=float,
        default=0.0,
        help="the shared planner's forward speed while turning (m/s; 0: turn in place)",
    )
    parser.add_argument(
        "--reachable-turns",
        action="store_true",
        help="with --turn-speed: turn in place where the walking turn's circle holds the look-ahead point (a base that "
        "overshot the goal circles it otherwise)",
    )


def planner_params(args: argparse.Namespace) -> PlannerParams:
    """The shared planner's parameters the command was given."""
    return PlannerParams(turn_speed=args.turn_speed, reachable_turns=args.reachable_turns)


def paths(args: argparse.Namespace, rest: list[str]) -> dict:
    """Every controller of the given runs on every path; the table printed, results written."""
    from sgpo_envs.planning import load_path_file, reference_paths
    from sgpo_sb3.zoo.path_following import format_path_table, path_study, velocity_env, write_path_results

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
    record = args.output if args.record else None
    params = planner_params(args)
    results = path_study(controllers, args.env, selected, args.episodes, args.seed, record=record, params=params)
    results["runs"] = sources  # the run folder of each controller
    return printed_and_written(results, format_path_table(results), write_path_results(results, args.output))


def add_paths_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True, help="a velocity task")
    add_run_folders(parser)
    parser.add_argument("--paths", nargs="+", default=None, help="reference paths (default: all five)")
    parser.add_argument(
        "--path-file", type=Path, action="append", default=[], help="a path of your own (JSON: name, points, time_limit_s)"
    )
    parser.add_argument("--episodes", type=positive_int, default=3)
    parser.add_argument("--seed", type=seed_int, default=1000)
    parser.add_argument(
        "-o", "--output", type=Path, default=Path("path_following"), help="folder for the JSON, CSV and figure"
    )
    add_planner_arguments(parser)
    parser.add_argument(
        "--record",
        action="store_true",
        help="also write each controller's first episode on each path as an mp4 (MUJOCO_GL=egl)",
    )
    add_trust_flag(parser)


def robustness(args: argparse.Namespace, rest: list[str]) -> dict:
    """Push recovery, sensor noise, friction, payload (and the paths under the training pushes and noise) for every
    controller of the runs; the table printed, JSON, CSV and figure written."""
    import gymnasium as gym

    from sgpo_envs.planning import reference_paths
    from sgpo_sb3.zoo.robustness import check_values, disturbed_robot, format_robustness, robustness, write_robustness
    from sgpo_sb3.zoo.velocity import velocity_task

    for name, allow_zero in (("pushes", False), ("noise_scales", True), ("frictions", False), ("payloads", True)):
        check_values(name, getattr(args, name), allow_zero)
    velocity_task(gym.make(args.env), args.env)  # a task without velocity commands fails here, before any model loads
    disturbed_robot(args.env)
    controllers, sources = controllers_of_runs(args.runs, args.env, args.trust_pickles)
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
        reference_paths() if args.paths else None,
        planner_params(args),
    )
    results["runs"] = sources
    return printed_and_written(results, format_robustness(results), write_robustness(results, args.output))


def add_robustness_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True, help="a velocity task with a disturbed version (H1, legs-only G1)")
    add_run_folders(parser)
    parser.add_argument("--pushes", type=float, nargs="+", default=list(PUSH_MAGNITUDES), help="push magnitudes (m/s)")
    parser.add_argument("--directions", type=bounded_int(1, 64), default=PUSH_DIRECTIONS, help="push directions")
    parser.add_argument("--trials", type=bounded_int(1, 100), default=1, help="trials per magnitude and direction")
    parser.add_argument(
        "--noise-scales", type=float, nargs="+", default=list(NOISE_SCALES), help="observation noise, x the training ranges"
    )
    parser.add_argument("--frictions", type=float, nargs="+", default=list(FRICTIONS), help="foot friction values")
    parser.add_argument("--payloads", type=float, nargs="+", default=list(PAYLOADS_KG), help="mass added to the base (kg)")
    parser.add_argument("--paths", action="store_true", help="also the five paths under the training pushes and noise")
    add_planner_arguments(parser)
    parser.add_argument("--episodes", type=positive_int, default=3, help="episodes per noise / friction / payload value")
    parser.add_argument("--seed", type=seed_int, default=3000)
    parser.add_argument("-o", "--output", type=Path, default=Path("robustness"), help="folder for the JSON, CSV and figure")
    add_trust_flag(parser)


EVALUATING = (
    Command(
        "eval",
        "random / zero / steer latent rules on one frozen generator",
        add_eval_arguments,
        lambda args, rest: evaluate(args.env, args.run, args.episodes, args.seed, args.ppo_run, args.trust_pickles),
    ),
    Command("track", "hold a velocity command on a velocity task and measure the base", add_track_arguments, track),
    Command(
        "paths", "closed-loop path following with the shared planner, every run on every path", add_paths_arguments, paths
    ),
    Command(
        "robustness",
        "push recovery, sensor noise, friction, payload and disturbed paths on a velocity task",
        add_robustness_arguments,
        robustness,
    ),
)
