"""Two ``sgpo robustness --paths`` results on the same trials, their controllers paired in order (the same seed's
controller chosen two ways): path episodes completed per controller, the paired difference's 95% Student-t interval
(``sgpo_sb3.zoo.study_report.mean_interval``, the study reports' rule) and how many controllers complete at least
``--paths-every-episode`` of the paths in every episode without a fall.

    python benchmarks/paired_paths.py A/robustness.json B/robustness.json [--labels A B] [--paths-every-episode 4]
"""

import argparse
import json
from pathlib import Path
from typing import Any

from sgpo_sb3.zoo.path_following import totals_by_controller
from sgpo_sb3.zoo.study_report import mean_interval, verdict


def per_controller(result: dict[str, Any]) -> list[dict[str, Any]]:
    """For each controller of a robustness result, in its order: episodes completed, falls, paths done in every episode."""
    return [{"controller": label, **total} for label, total in totals_by_controller(result["paths"]["summary"]).items()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("first", type=Path)
    parser.add_argument("second", type=Path)
    parser.add_argument("--labels", nargs=2, default=["first", "second"])
    parser.add_argument("--paths-every-episode", type=int, default=4)
    args = parser.parse_args()
    results = [json.loads(Path(file).read_text()) for file in (args.first, args.second)]
    if any("paths" not in r for r in results):
        parser.error("both files must be sgpo robustness results with --paths")
    if results[0]["seed"] != results[1]["seed"] or results[0]["env"] != results[1]["env"]:
        parser.error("the two results must come from the same task and trial seed")
    first, second = (per_controller(r) for r in results)
    if len(first) != len(second):
        parser.error(f"the results hold {len(first)} and {len(second)} controllers; pairing needs as many")
    a, b = args.labels
    print(f"| {a} | {b} | {a}: done, falls, paths in every episode | {b}: the same | {b} - {a} |")
    print("|---|---|---|---|---|")
    for x, y in zip(first, second):
        cells = [f"{r['completed']} of {r['episodes']}, {r['falls']}, {r['every_episode']}" for r in (x, y)]
        print(f"| {x['controller']} | {y['controller']} | {cells[0]} | {cells[1]} | {y['completed'] - x['completed']:+d} |")
    differences = [float(y["completed"] - x["completed"]) for x, y in zip(first, second)]
    interval = mean_interval(differences)
    shown = "n/a" if interval is None else f"[{interval[0]:+.2f}, {interval[1]:+.2f}]"
    print(
        f"\n{b} - {a}: {sum(differences) / len(differences):+.2f} episodes per controller, 95% interval {shown} "
        f"({verdict(interval)}, {len(differences)} pairs)"
    )
    for label, rows in ((a, first), (b, second)):
        meeting = sum(r["every_episode"] >= args.paths_every_episode and r["falls"] == 0 for r in rows)
        least = args.paths_every_episode
        print(f"{label}: {meeting} of {len(rows)} complete at least {least} paths in every episode, no fall")


if __name__ == "__main__":
    main()
