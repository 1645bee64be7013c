"""Would validating stage 2 on the disturbed paths choose another checkpoint than validating it on return? For each
steer run on a velocity task with a disturbed version (H1, legs-only G1): the zero latent and every checkpoint's
steered controller on the five reference paths under the training pushes and noise (``sgpo robustness --paths``'s
task), from validation start states (seeds 900000 + i, which no trial set of docs/results/robustness uses), beside the
return-based choice of the run's ``validation.json``.

    python benchmarks/stage2_path_candidates.py --env sgpo_envs/Velocity-Flat-G1-Legs-v2 --run RUN [--run ...] \\
        [--episodes 2] [--turn-speed 0.3] [--reachable-turns] [--json F]

A steer run's zips are SB3 models (unpickled): trusted input only.
"""

import argparse
import json
from pathlib import Path
from typing import Any

from result_files import add_json_flag, refuse_existing, write_figures

from sgpo_envs.planning import PlannerParams, reference_paths
from sgpo_sb3.steer.validation import VALIDATION_FILE, VALIDATION_SEED
from sgpo_sb3.zoo.path_following import path_study, path_summaries, totals_by_controller
from sgpo_sb3.zoo.path_validation import path_candidates
from sgpo_sb3.zoo.robustness import disturbed_path_kwargs, disturbed_robot
from sgpo_sb3.zoo.steering import controller_from_steer_run, deterministic, steer_candidates


def candidates(run: Path, env_id: str) -> dict[str, Any]:
    """Label -> deterministic controller (obs -> action): the zero latent, then every checkpoint and the final model."""
    base, _ = controller_from_steer_run(run, env_id, trust=True)
    controllers = path_candidates(base, run, env_id, steer_candidates(run, env_id))
    return {("zero" if steps == 0 else str(steps)): deterministic(c) for steps, c in controllers.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", required=True)
    parser.add_argument("--run", type=Path, action="append", required=True, help="a steer run folder (repeatable)")
    parser.add_argument("--episodes", type=int, default=2, help="episodes per path and candidate")
    parser.add_argument("--turn-speed", type=float, default=0.3, help="the planner's forward speed while turning (m/s)")
    parser.add_argument("--reachable-turns", action="store_true", help="the planner's reachable_turns (sgpo paths' flag)")
    add_json_flag(parser)
    args = parser.parse_args()
    refuse_existing(parser, args.json)
    if args.episodes < 1:
        parser.error(f"--episodes must be at least 1, got {args.episodes}")
    try:
        disturbed = disturbed_path_kwargs(disturbed_robot(args.env))
    except ValueError as error:
        parser.error(str(error))
    paths = reference_paths()
    results: dict[str, Any] = {"env": args.env, "env_kwargs": disturbed, "episodes": args.episodes, "runs": {}}
    results["seeds"] = [VALIDATION_SEED, VALIDATION_SEED + args.episodes - 1]
    planner = PlannerParams(turn_speed=args.turn_speed, reachable_turns=args.reachable_turns)
    results["planner"] = {"turn_speed": planner.turn_speed, "reachable_turns": planner.reachable_turns}
    for run in args.run:
        study = path_study(
            candidates(run, args.env),
            args.env,
            paths,
            args.episodes,
            VALIDATION_SEED,
            params=planner,
            env_kwargs=disturbed,
        )
        totals = totals_by_controller(path_summaries(study["results"]))
        rows = {label: {key: total[key] for key in ("completed", "falls", "episodes")} for label, total in totals.items()}
        validation = run / VALIDATION_FILE
        chosen = json.loads(validation.read_text())["selected"] if validation.is_file() else None
        results["runs"][str(run)] = {"candidates": rows, "validation_selected": chosen}
        shown = ", ".join(f"{label} {r['completed']}/{r['episodes']} ({r['falls']} falls)" for label, r in rows.items())
        picked = "none" if chosen is None else f"{chosen['rule']} at {chosen['steps']}"
        print(f"{run}: paths completed by candidate: {shown}; validation on return chose {picked}")
    write_figures(args.json, results)


if __name__ == "__main__":
    main()
