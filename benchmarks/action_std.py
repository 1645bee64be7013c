"""How a Gaussian policy's state-independent action std moves during training, read from a run's checkpoints, beside
the optimiser's learning rate there and how many optimiser steps its config takes per env step.

    python benchmarks/action_std.py --run runs/heldout/Ant-v5/ppo/<cell>/ppo/Ant-v5_1 \
        --run runs/heldout/Ant-v5/ppo_zoo/<cell>/ppo_zoo/Ant-v5_1 [--json FILE]

For each checkpoint ``rl_model_<N>_steps.zip`` the std is exp(log_std) from the zip's ``policy.pth`` and the
learning rate (what a ``KLAdaptiveLR`` callback has set it to) from ``policy.optimizer.pth`` (tensor files read with
``weights_only=True``); the settings come from its ``data`` member (JSON), so nothing is unpickled.
"Adam steps per 1k env steps": n_epochs x (n_steps x n_envs / batch_size) per rollout of n_steps x n_envs env steps,
so 1000 n_epochs / batch_size.
"""

import argparse
import io
import json
import zipfile
from pathlib import Path

import numpy as np
import torch as th

from sgpo_sb3.zoo.runs import checkpoints


def checkpoint_std(path: Path) -> tuple[np.ndarray, float, dict]:
    """The action std per action dimension, (action dim,), the optimiser's learning rate and the PPO settings saved
    in one SB3 model zip."""
    with zipfile.ZipFile(path) as archive:
        state = th.load(io.BytesIO(archive.read("policy.pth")), map_location="cpu", weights_only=True)
        optimizer = th.load(io.BytesIO(archive.read("policy.optimizer.pth")), map_location="cpu", weights_only=True)
        data = json.loads(archive.read("data"))
    settings = {key: data[key] for key in ("n_steps", "n_envs", "batch_size", "n_epochs", "ent_coef")}
    return th.exp(state["log_std"]).numpy(), float(optimizer["param_groups"][0]["lr"]), settings


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", required=True, type=Path, action="append", help="a PPO run folder (repeatable)")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows to this JSON file")
    args = parser.parse_args()
    runs = []
    for run in args.run:
        saved = sorted(checkpoints(run))
        if not saved:
            parser.error(f"{run} has no checkpoints")
        rows = []
        for steps, path in saved:
            std, learning_rate, settings = checkpoint_std(path)
            rows.append(
                dict(
                    steps=steps,
                    std_mean=float(std.mean()),
                    std_min=float(std.min()),
                    std_max=float(std.max()),
                    learning_rate=learning_rate,
                )
            )
        adam_steps = 1000 * settings["n_epochs"] / settings["batch_size"]
        runs.append(dict(run=str(run), settings=settings, adam_steps_per_1k_env_steps=adam_steps, rows=rows))
        print(f"{run}: {settings}, {adam_steps:.1f} Adam steps per 1k env steps")
        print("| env steps | std mean | min | max | learning rate |")
        print("|---|---|---|---|---|")
        for row in rows:
            print(
                f"| {row['steps']} | {row['std_mean']:.3f} | {row['std_min']:.3f} | {row['std_max']:.3f} | "
                f"{row['learning_rate']:.2e} |"
            )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(dict(runs=runs), indent=1) + "\n")


if __name__ == "__main__":
    main()
