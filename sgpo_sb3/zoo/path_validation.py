"""Stage 2 validated where it is deployed: every candidate of a steer run behind the shared planner on the reference
paths (``sgpo steer --validate-on paths``), the one that completes the most deployed."""

import json
from pathlib import Path
from typing import Any

from sgpo_envs.planning import PlannerParams, reference_paths
from sgpo_sb3.common.files import atomic_write
from sgpo_sb3.steer.steer_genpo import SteerGenPO
from sgpo_sb3.steer.validation import VALIDATION_SEED
from sgpo_sb3.zoo.path_following import path_study, path_summaries, totals_by_controller
from sgpo_sb3.zoo.runs import recorded_env_kwargs
from sgpo_sb3.zoo.steering import (
    checkpoint_controller,
    controller_from_steer_run,
    deterministic,
    saved_table,
    steer_candidates,
    write_steer_bundle,
)

PATH_VALIDATION_FILE = "validation_paths.json"  # beside validation.json: the candidates on the reference paths
TOTALS = ("completed", "falls", "episodes")  # what the table keeps of each candidate's path totals


def validate_steer_run_on_paths(
    steer_run: Path, env_id: str, episodes: int, params: PlannerParams, trust: bool = False
) -> tuple[dict[str, Any], SteerGenPO]:
    """Stage 2 checked where it is deployed behind the shared planner: the zero latent and every candidate of
    ``steer_candidates`` on the five reference paths, ``episodes`` each from validation start states (seeds
    VALIDATION_SEED + i), on the task as the run trained on it (its recorded ``env_kwargs``; the planner sets the
    commands, so no ``env_wrapper``). The candidate that completes the most path episodes wins, then the one with fewer
    falls, then the earliest (the zero latent first). Returns the table (also ``<run>/validation_paths.json``, reused
    when its protocol matches) and the winning controller."""
    steer_run = Path(steer_run)
    controller, _ = controller_from_steer_run(steer_run, env_id, trust)
    candidates = steer_candidates(steer_run, env_id)
    env_kwargs = recorded_env_kwargs(steer_run)
    protocol = {
        "episodes": episodes,
        "seed": VALIDATION_SEED,
        "models": [[steps, path.name] for steps, path in candidates],
        "planner": {key: value for key, value in vars(params).items()},
        "env_kwargs": env_kwargs,
    }
    record = steer_run / PATH_VALIDATION_FILE
    table = saved_table(record, protocol)
    if table is None:
        controllers = path_candidates(controller, steer_run, env_id, candidates)
        study = path_study(
            {str(steps): deterministic(c) for steps, c in controllers.items()},
            env_id,
            reference_paths(),
            episodes,
            VALIDATION_SEED,
            params=params,
            env_kwargs=env_kwargs,
        )
        totals = totals_by_controller(path_summaries(study["results"]))
        entries: list[dict[str, Any]] = [
            {"steps": steps, "rule": "zero" if steps == 0 else "steer", **{k: totals[str(steps)][k] for k in TOTALS}}
            for steps in controllers
        ]
        best = max(entries, key=lambda e: (e["completed"], -e["falls"]))  # max keeps the first (earliest) of equals
        table = {
            "criterion": "paths",
            "episodes": episodes,
            "seeds": [VALIDATION_SEED, VALIDATION_SEED + episodes - 1],
            "paths": list(study["results"]),
            "zero_latent_completed": entries[0]["completed"],
            "entries": entries,
            "selected": best,
            "steering_helped": best["rule"] == "steer",
            "protocol": protocol,
        }
        atomic_write(record, json.dumps(table, indent=1) + "\n")
    steps = table["selected"]["steps"]
    winner = controller if steps == 0 else checkpoint_controller(controller, steer_run, env_id, dict(candidates)[steps])
    winner.latent_rule = table["selected"]["rule"]
    return table, winner


def path_candidates(
    controller: SteerGenPO, steer_run: Path, env_id: str, candidates: list[tuple[int, Path]]
) -> dict[int, SteerGenPO]:
    """Stage-2 steps -> controller: ``controller`` (a steer run's) with the zero latent at 0, then the steered
    controller of each of ``steer_candidates``' models."""
    controller.latent_rule = "zero"
    controllers = {0: controller}
    for steps, model in candidates:
        controllers[steps] = checkpoint_controller(controller, steer_run, env_id, model)
    return controllers


def format_path_validation(table: dict[str, Any]) -> str:
    """The path validation as a table and one plain sentence (what ``sgpo steer --validate-on paths`` prints)."""
    lines = [f"{'steps':>9} {'rule':<6} {'path episodes completed':>24} {'falls':>6}"]
    for entry in table["entries"]:
        mark = "  <- selected" if entry["steps"] == table["selected"]["steps"] else ""
        done = f"{entry['completed']} of {entry['episodes']}"
        lines.append(f"{entry['steps']:>9} {entry['rule']:<6} {done:>24} {entry['falls']:>6}{mark}")
    selected, where = table["selected"], f"on {table['episodes']} validation episodes per path"
    if table["steering_helped"]:
        lines.append(
            f"steering beat the zero latent {where} ({selected['completed']} of {selected['episodes']} completed against "
            f"{table['zero_latent_completed']}): the controller deployed is the one at {selected['steps']} steps"
        )
    else:
        lines.append(
            f"steering did NOT beat the zero latent {where} (no checkpoint completed more than "
            f"{table['zero_latent_completed']} of {selected['episodes']}): the controller deployed uses the zero latent"
        )
    return "\n".join(lines)


def deploy_steer_run_on_paths(steer_run: Path, env_id: str, episodes: int, params: PlannerParams, trust: bool = False) -> Path:
    """Write the path-validated winner (``validate_steer_run_on_paths``, its table printed) to ``<run>/steergenpo.zip``;
    returns the bundle."""
    steer_run = Path(steer_run)
    table, controller = validate_steer_run_on_paths(steer_run, env_id, episodes, params, trust)
    print(f"{env_id}: stage 2 validated on the reference paths, {steer_run / PATH_VALIDATION_FILE}")
    print(format_path_validation(table))
    return write_steer_bundle(steer_run, controller)
