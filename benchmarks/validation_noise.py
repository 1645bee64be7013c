"""How far a study's validated stage 2 may fall below its zero latent by chance: per stage-2 cell, the validation
margin the selection saw (selected - zero on the validation episodes, paired by episode seed) with its standard error,
beside what the study's own evaluation episodes found (validated - zero).

    python benchmarks/validation_noise.py --study studies/stage2_confirmation.yml [--runs runs/stage2_confirmation] [--json F]

The validation returns are the cells' run folders' ``validation.json`` (10 episodes per candidate, reset seeds 900000 +
i); a cell whose evaluation falls below its zero latent by more than two validation standard errors is flagged. A
selection made on 10 episodes is itself noisy: choosing the best of many checkpoints on them inflates its margin.
"""

import argparse
import json
import math
from pathlib import Path

from sgpo_sb3.steer.validation import VALIDATION_FILE
from sgpo_sb3.zoo.runs import latest_run
from sgpo_sb3.zoo.study import cell_result_path, load_study


def paired(selected: list[float], zero: list[float]) -> tuple[float, float]:
    """Mean and standard error of the per-episode differences."""
    differences = [a - b for a, b in zip(selected, zero)]
    mean = sum(differences) / len(differences)
    variance = sum((d - mean) ** 2 for d in differences) / max(len(differences) - 1, 1)
    return mean, math.sqrt(variance / len(differences))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--study", type=Path, required=True)
    parser.add_argument("--runs", type=Path, default=None, help="the study's runs folder (default runs/<study>)")
    parser.add_argument("--results", type=Path, default=None, help="its results folder (default docs/results/<study>)")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows as JSON (never overwrites)")
    args = parser.parse_args()
    study = load_study(args.study)
    runs = args.runs or Path("runs") / study.name
    results = args.results or Path("docs/results") / study.name
    rows = []
    for cell in study.cells:
        result = cell_result_path(results, cell)
        if cell.method != "steergenpo" or not result.is_file():
            continue
        run = latest_run(cell.run_folder(runs), cell.method, cell.task)
        table = json.loads((run / VALIDATION_FILE).read_text()) if run is not None else None
        if table is None:
            continue
        entries = {(e["steps"], e["rule"]): e for e in table["entries"]}
        zero = next(e for e in table["entries"] if e["rule"] == "zero")
        selected = entries[(table["selected"]["steps"], table["selected"]["rule"])]
        margin, error = paired(selected["returns"], zero["returns"])
        evaluation = json.loads(result.read_text())["eval"]
        found = evaluation["validated"]["mean"] - evaluation["zero"]["mean"]
        rows.append(
            {
                "cell": cell.name,
                "selected": f"{selected['rule']} at {selected['steps']}",
                "validation_margin": round(margin, 1),
                "validation_standard_error": round(error, 1),
                "evaluation_validated_minus_zero": round(found, 1),
                "below_by_more_than_2_standard_errors": found < -2 * error,
            }
        )
    print("| cell | selected | validation: selected - zero (± s.e.) | evaluation: validated - zero | below by > 2 s.e. |")
    print("|---|---|---|---|---|")
    for row in rows:
        margin = f"{row['validation_margin']:+.1f} (± {row['validation_standard_error']:.1f})"
        flagged = "yes" if row["below_by_more_than_2_standard_errors"] else "no"
        print(f"| {row['cell']} | {row['selected']} | {margin} | {row['evaluation_validated_minus_zero']:+.1f} | {flagged} |")
    if args.json is not None:
        if args.json.exists():
            raise SystemExit(f"validation_noise: error: {args.json} exists; nothing was written")
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
