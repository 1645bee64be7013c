"""``sgpo study`` (a multi-seed study's cells, or its report) and ``sgpo plot`` (training curves)."""

import argparse
import warnings
from pathlib import Path

from sgpo_sb3.commands.arguments import Command, positive_int
from sgpo_sb3.common.extras import require
from sgpo_sb3.zoo.configs import ALGORITHMS
from sgpo_sb3.zoo.evaluation import unique_path
from sgpo_sb3.zoo.training import command_line

RAY_ONLY = ("address", "cpus_per_cell", "gpus_per_cell")


def study(args: argparse.Namespace, rest: list[str]) -> int:
    """Run the study's unfinished cells (exit 1 if any failed), or write its report."""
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
        options = {name: getattr(args, name) for name in RAY_ONLY if getattr(args, name) is not None}
        options["shared"] = not args.no_shared_fs
    elif any(getattr(args, name) is not None for name in RAY_ONLY) or args.no_shared_fs:
        raise ValueError("--address, --cpus-per-cell, --gpus-per-cell and --no-shared-fs apply to --executor ray")
    failed = run_study(
        args.study_file,
        args.workers,
        args.runs_folder,
        args.results_folder,
        args.executor,
        args.max_retries,
        only=args.cells,
        **options,
    )
    return 1 if failed else 0


def add_study_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("study_file", type=Path, help="the study file (YAML)")
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes, one torch thread each (default: one per core; --executor local)",
    )
    parser.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help='worker processes here, or Ray tasks (pip install "sgpo[ray]")',
    )
    parser.add_argument(
        "--address", default=None, help="--executor ray: the cluster's address (default: a Ray instance on this machine)"
    )
    parser.add_argument("--cpus-per-cell", type=float, default=None, help="--executor ray: Ray CPUs per cell (default 1)")
    parser.add_argument("--gpus-per-cell", type=float, default=None, help="--executor ray: Ray GPUs per cell (default 0)")
    parser.add_argument(
        "--no-shared-fs", action="store_true", help="--executor ray: the nodes do not see the runs and results folders"
    )
    parser.add_argument(
        "--max-retries",
        type=int,
        default=3,
        help="times a cell whose worker died is started again, resuming its checkpoint (default 3)",
    )
    parser.add_argument(
        "--cells",
        action="append",
        default=[],
        metavar="PATTERN",
        help="run only the cells whose names match this shell-style pattern (repeatable; e.g. 'Humanoid-v5__*'), with "
        "the GenPO base of each stage-2 cell selected",
    )
    parser.add_argument(
        "--report", action="store_true", help="aggregate the finished cells into summary.json, summary.md and figures"
    )
    parser.add_argument(
        "--beside",
        action="append",
        type=Path,
        default=[],
        metavar="STUDY_FILE",
        help="--report: judge the same orderings on another study's finished cells (docs/results/<study>) and write "
        "them beside this study's in claims.md (repeatable)",
    )
    parser.add_argument("--runs-folder", type=Path, default=None, help="checkpoints and logs (default: runs/<study>)")
    parser.add_argument(
        "--results-folder", type=Path, default=None, help="cell results and summaries (default: docs/results/<study>)"
    )


def plot(args: argparse.Namespace) -> Path:
    """rl-zoo3's plot_train (training curves from the runs' monitor files) drawn on a non-interactive canvas and saved
    as a PNG (never over an existing file)."""
    require("seaborn", "report", "sgpo plot (rl-zoo3's plot scripts)")
    matplotlib = require("matplotlib", "report", "sgpo plot")
    matplotlib.use("Agg")  # plot_train ends with plt.show(), which on Agg draws nothing: the figure stays to be saved
    from matplotlib import pyplot as plt
    from rl_zoo3.plots.plot_train import plot_train

    folder = Path(args.exp_folder) / args.algo
    envs = [env.replace("/", "-") for env in args.envs]  # rl-zoo3's run folders: <log>/<algo>/<env with / as ->_<id>
    missing = [env for env in envs if not list(folder.glob(f"{env}_*"))]
    if missing:
        raise FileNotFoundError(f"no {args.algo} runs of {missing} under {folder} (<log>/<algo>/<ENV>_<id>)")
    output = unique_path(Path(args.output))
    output.parent.mkdir(parents=True, exist_ok=True)
    flags = ["-a", args.algo, "-e", *envs, "-f", str(args.exp_folder), "-x", args.x_axis, "-y", args.y_axis]
    try:
        with command_line(["plot_train", *flags, "-w", str(args.episode_window)]), warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*non-interactive.*cannot be shown", category=UserWarning)
            plot_train()
        plt.gcf().savefig(output, dpi=100, bbox_inches="tight")
    finally:
        plt.close("all")
    return output


def add_plot_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algo", required=True, choices=sorted({"ppo", *ALGORITHMS}))
    parser.add_argument("--env", dest="envs", required=True, nargs="+")
    parser.add_argument("-f", "--exp-folder", required=True, type=Path, help="the log folder (holding <algo>/<ENV>_<id>)")
    parser.add_argument("-x", "--x-axis", choices=["steps", "episodes", "time"], default="steps")
    parser.add_argument("-y", "--y-axis", choices=["reward", "length", "success"], default="reward")
    parser.add_argument("-w", "--episode-window", type=positive_int, default=100, help="rolling window (episodes)")
    parser.add_argument("-o", "--output", type=Path, default=Path("training_curves.png"), help="the PNG (never overwritten)")


STUDIES = (
    Command("study", "run a multi-seed study (studies/*.yml) as resumable cells, or --report it", add_study_arguments, study),
    Command(
        "plot",
        "training curves of runs (rl-zoo3's plot_train) written to a PNG",
        add_plot_arguments,
        lambda args, rest: print(f"wrote {plot(args)}"),
    ),
)
