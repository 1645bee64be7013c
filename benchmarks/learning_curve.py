"""Learning curve of an rl-zoo3 run from its Monitor files: episode return and length against env steps and wall time.

    python benchmarks/learning_curve.py results/walking/logs/ppo/sgpo_envs-Velocity-Flat-H1-v0_1 --rows 10
    python benchmarks/learning_curve.py RUN --every 1000000

All ``*.monitor.csv`` of the run (one per env) are merged in the order episodes ended; each row covers an
equal share of the env steps (of finished episodes), or with ``--every N`` the episodes ending in the next N env
steps (runs of different lengths compared at the same marks), and prints the steps and wall time reached at its end.
"""

import argparse
import csv
import json
from pathlib import Path

import numpy as np


def read_episodes(run: Path) -> np.ndarray:
    """(n_episodes, 3) array of return, length, end time (s since the first monitor started), sorted by end time."""
    rows, starts = [], []
    files = sorted(run.glob("*.monitor.csv"))
    if not files:
        raise FileNotFoundError(f"no *.monitor.csv in {run}")
    for path in files:
        with path.open() as file:
            header = json.loads(file.readline().lstrip("#"))
            starts.append(header["t_start"])
            rows += [(float(r["r"]), float(r["l"]), float(r["t"]) + header["t_start"]) for r in csv.DictReader(file)]
    episodes = np.array(sorted(rows, key=lambda row: row[2]))
    episodes[:, 2] -= min(starts)
    return episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    rows = parser.add_mutually_exclusive_group()
    rows.add_argument("--rows", type=int, default=10)
    rows.add_argument("--every", type=int, metavar="N", help="a row per N env steps")
    args = parser.parse_args()
    if args.rows < 1 or (args.every is not None and args.every < 1):
        parser.error("--rows and --every take a whole number >= 1")
    episodes = read_episodes(args.run)
    steps = np.cumsum(episodes[:, 1])
    print(f"# {args.run}: {len(episodes)} episodes, {int(steps[-1])} env steps in finished episodes")
    print(f"{'env steps':>10} {'wall min':>9} {'episodes':>9} {'return mean':>12} {'length mean':>12}")
    if args.every is None:
        marks = np.linspace(0, steps[-1], args.rows + 1)[1:]
    else:
        marks = np.arange(args.every, steps[-1] + 1, args.every)
    bounds = np.searchsorted(steps, marks, side="left")
    for first, last in zip(np.concatenate([[0], bounds[:-1] + 1]), bounds):
        if first > last:
            continue
        chunk = np.arange(first, last + 1)
        print(
            f"{int(steps[last]):>10} {episodes[last, 2] / 60:>9.1f} {len(chunk):>9} {episodes[chunk, 0].mean():>12.2f} "
            f"{episodes[chunk, 1].mean():>12.1f}"
        )


if __name__ == "__main__":
    main()
