"""Copy a finished run folder into pretrained/ as a small, self-contained controller.

    python scripts/ship_run.py RUN_DIR pretrained/<algo>/ [--env ENV]

What is copied: the final model, its config / args / command, the VecNormalize statistics (npz and SB3's pkl),
the monitor files and any tracking results; not the checkpoints or TensorBoard logs. The model is saved again
without its optimizer's moments (a fresh optimizer state: the policy and everything predict uses are as
trained; training resumed from it restarts Adam's averages), which halves its size. A steer run's frozen base is
recorded relative to the shipped folder, so the base must be shipped first (and is looked up under the same
pretrained/ root). Nothing in DEST is overwritten.
"""

import argparse
import os
import shutil
from pathlib import Path

KEPT = ("*.monitor.csv", "command_tracking*.json", "latent_rules*.json", "latent_rules*.csv")


def ship(run: Path, destination_root: Path, env_id: str) -> Path:
    from rl_zoo3.utils import ALGOS

    from sgpo_sb3.zoo.configs import register_algorithms
    from sgpo_sb3.zoo.runs import env_name, run_model

    register_algorithms()
    algo, name = run.parent.name, env_name(env_id)
    target = destination_root / run.name
    if target.exists():
        raise FileExistsError(f"{target} exists; nothing is overwritten")
    model_path = run_model(run, env_id)
    target.mkdir(parents=True)
    shutil.copytree(run / name, target / name)
    for pattern in KEPT:
        for file in run.glob(pattern):
            shutil.copy2(file, target / file.name)
    model = ALGOS[algo].load(model_path, device="cpu")
    policy = model.policy
    policy.optimizer = policy.optimizer_class(policy.parameters(), lr=policy.optimizer.param_groups[0]["lr"], **policy.optimizer_kwargs)
    model.save(target / f"{name}.zip")
    if algo == "steergenpo":
        _relative_base(target / name / "config.yml", destination_root.parent, target)
    return target


def _relative_base(config: Path, pretrained_root: Path, target: Path) -> None:
    """Rewrite the latent wrapper's absolute base paths to the shipped base under the same pretrained/ root."""
    text = config.read_text()
    for line in text.splitlines():
        for key in ("base:", "base_normalization:"):
            stripped = line.strip().lstrip("- ").strip()
            if stripped.startswith(key) and "/genpo/" in stripped:
                absolute = stripped[len(key) :].strip()
                shipped = pretrained_root / "genpo" / absolute.rsplit("/genpo/", 1)[1]
                if not shipped.exists():
                    raise FileNotFoundError(f"the base {absolute} is not shipped under {pretrained_root / 'genpo'}; ship it first")
                text = text.replace(absolute, os.path.relpath(shipped, target))
    config.write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("destination", type=Path, help="pretrained/<algo>/")
    parser.add_argument("--env", required=True)
    args = parser.parse_args()
    try:
        target = ship(args.run, args.destination, args.env)
    except (FileExistsError, FileNotFoundError, ValueError) as error:
        raise SystemExit(f"ship_run: error: {error}") from None
    print(f"shipped {target}")


if __name__ == "__main__":
    main()
