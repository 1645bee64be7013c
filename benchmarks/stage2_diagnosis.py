"""Why stage 2 does or does not pay, read from one steer run: per checkpoint, the deterministic steered return against
its base's zero latent on the same validation start states, how far the deployed latent mu(s) moved from the warm
start's 0, the latent std, and the latent penalty's share of the reward; per update, PPO's KL and the critic's fit.

    python benchmarks/stage2_diagnosis.py --env Walker2d-v5 --run <steer run folder> [--episodes 10] [--json F]

- the returns: the run's ``validation.json`` (``sgpo steer`` / a study cell with validation wrote it; episodes reset
  with seeds 900000 + i), entry by entry;
- ``mu_norm``: the mean over validation steps of ||clip(mu(s))|| (the latent actually fed to the generator, in units
  of the prior's standard deviation), with ``mu_norm_over_sqrt_dim`` its size per latent dimension;
- ``penalty_share``: latent_penalty * ||clip(mu(s))||^2 over |env reward|, mean over the same steps: how much of the
  reward stage 2 optimised was the penalty;
- ``latent_std``: exp(log_std) of the checkpoint's actor, mean over dimensions;
- from the run's TensorBoard events: ``approx_kl`` and ``explained_variance`` (the critic's fit, SB3's logging) per
  update, with the first update's explained variance (the warm-started critic's fit to stage 2's returns).

A steer run's zips are SB3 models (unpickled): trusted input only.
"""

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch as th

import sgpo_envs  # noqa: F401  (registers the project's tasks)
from sgpo_sb3.steer.validation import VALIDATION_FILE, VALIDATION_SEED
from sgpo_sb3.zoo.runs import checkpoints
from sgpo_sb3.zoo.steering import checkpoint_controller, controller_from_steer_run


def latent_figures(controller, env_id: str, penalty: float, episodes: int) -> dict[str, float]:
    """||clip(mu(s))||, its share of the reward as the latent penalty, over ``episodes`` validation episodes."""
    env = gym.make(env_id)
    norms, shares = [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=VALIDATION_SEED + episode)
        done = False
        while not done:
            z = controller.latent(obs, deterministic=True)
            action, _ = controller.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            norm = float(np.linalg.norm(z))
            norms.append(norm)
            shares.append(penalty * norm**2 / max(abs(float(reward)), 1e-8))
            done = terminated or truncated
    env.close()
    dim = controller.latent_mdp.latent_space.shape[0]
    return {
        "mu_norm": float(np.mean(norms)),
        "mu_norm_over_sqrt_dim": float(np.mean(norms) / np.sqrt(dim)),
        "penalty_share": float(np.median(shares)),
    }


def tensorboard_scalars(run: Path) -> dict[str, list[float]]:
    """``train/approx_kl`` and ``train/explained_variance`` per update from the run's TensorBoard events, if any."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    found: dict[str, list[float]] = {"approx_kl": [], "explained_variance": []}
    for events in sorted(Path(run).parent.parent.glob("tensorboard/**/events.out.tfevents.*")):
        accumulator = EventAccumulator(str(events))
        accumulator.Reload()
        for name in found:
            if f"train/{name}" in accumulator.Tags().get("scalars", []):
                found[name] += [round(event.value, 6) for event in accumulator.Scalars(f"train/{name}")]
    return found


def diagnose(run: Path, env_id: str, episodes: int) -> dict:
    run = Path(run)
    table = json.loads((run / VALIDATION_FILE).read_text())
    controller, wrapper = controller_from_steer_run(run, env_id, trust=True)
    penalty = float(wrapper.get("latent_penalty") or 0.0)
    models = dict(checkpoints(run))
    rows = []
    th.set_num_threads(1)
    for entry in table["entries"]:
        row = {"steps": entry["steps"], "rule": entry["rule"], "validation_return": entry["mean_return"]}
        if entry["rule"] == "steer" and entry["steps"] in models:
            steered = checkpoint_controller(controller, run, env_id, models[entry["steps"]])
            row |= latent_figures(steered, env_id, penalty, episodes)
            row["latent_std"] = float(th.exp(steered.latent_policy.log_std).mean())
        rows.append(row)
    scalars = tensorboard_scalars(run)
    return {
        "run": str(run),
        "env": env_id,
        "latent_penalty": penalty,
        "validation_episodes": table["episodes"],
        "zero_latent_return": table["zero_latent_return"],
        "selected": table["selected"],
        "checkpoints": rows,
        "updates": scalars,
        "first_update_explained_variance": scalars["explained_variance"][0] if scalars["explained_variance"] else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", required=True)
    parser.add_argument("--run", required=True, type=Path, help="a steer run folder with its validation.json")
    parser.add_argument("--episodes", type=int, default=3, help="validation episodes for ||mu|| and the penalty share")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    result = diagnose(args.run, args.env, args.episodes)
    zero = result["zero_latent_return"]
    print(
        f"{args.env}: zero latent {zero:.1f} on {result['validation_episodes']} validation episodes; "
        f"selected {result['selected']}"
    )
    print(f"{'steps':>8} {'return':>9} {'- zero':>8} {'||mu||':>7} {'/sqrt d':>8} {'penalty':>8} {'std':>6}")
    for row in result["checkpoints"]:
        extra = (
            f"{row['mu_norm']:7.3f} {row['mu_norm_over_sqrt_dim']:8.3f} {row['penalty_share']:8.4f} {row['latent_std']:6.3f}"
            if "mu_norm" in row
            else ""
        )
        print(f"{row['steps']:>8} {row['validation_return']:9.1f} {row['validation_return'] - zero:+8.1f} {extra}")
    kl, ev = result["updates"]["approx_kl"], result["updates"]["explained_variance"]
    if kl:
        print(
            f"{len(kl)} updates: approx KL median {np.median(kl):.4f} (max {max(kl):.4f}); explained variance first "
            f"{ev[0]:.3f}, median {np.median(ev):.3f}"
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
