"""Kill a training run with SIGKILL at random moments (checkpoint writes included) and resume it, N times.

Prints, measured in this run: kills, resumes that started and trained on, env steps lost per kill (the
steps logged before the kill minus the steps of the checkpoint the resume started from; at most one
checkpoint interval plus the episode in flight), monitor rows lost (rows present before a kill and missing
after the resume), and whether the run then finished its budget.

    python benchmarks/fault_injection.py --kills 20            # GenPO on Pendulum-v1
    python benchmarks/fault_injection.py --kills 5 --algo ppo --env Hopper-v5 --timesteps 60000 --save-freq 4096
"""

import argparse
import random
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

from sgpo_sb3.zoo.runs import env_name, latest_complete_checkpoint


def monitor_rows(run: Path) -> dict[str, list[str]]:
    return {path.name: path.read_text().splitlines()[2:] for path in sorted(run.glob("*.monitor.csv"))}


def logged_steps(rows: dict[str, list[str]]) -> int:
    return sum(int(line.split(",")[1]) for lines in rows.values() for line in lines if line.count(",") >= 2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--algo", default="genpo", choices=["ppo", "genpo"])
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--timesteps", type=int, default=40_000)
    parser.add_argument("--save-freq", type=int, default=2048, help="checkpoint interval (env steps)")
    parser.add_argument("--min-wait", type=float, default=2.0, help="seconds after a (re)start before a kill may come")
    parser.add_argument("--max-wait", type=float, default=9.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--folder", type=Path, default=None, help="log folder (default: a temporary one)")
    args = parser.parse_args()
    random.seed(args.seed)
    folder = args.folder or Path(tempfile.mkdtemp(prefix="sgpo_faults_"))
    command = [sys.executable, "-m", "sgpo_sb3.cli", "train", "--algo", args.algo, "--env", args.env, "-n", str(args.timesteps),
               "--save-freq", str(args.save_freq), "--seed", str(args.seed), "-f", str(folder), "--no-progress", "--eval-freq", "-1",
               "--num-threads", "1"]  # fmt: skip
    run = folder / args.algo / f"{env_name(args.env)}_1"
    print(f"# {args.algo} on {args.env}, {args.timesteps} steps, checkpoint every {args.save_freq}; log folder {folder}")

    kills, resumes_ok, lost_steps, lost_rows, early_exits = 0, 0, [], 0, 0
    resumed_from, rows_at_start = 0, {}  # the checkpoint an attempt starts from, and the monitor rows then
    while kills < args.kills:
        resume = ["--resume", str(run)] if resumed_from else []
        process = subprocess.Popen(command + resume, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        while not resume and process.poll() is None and not list(run.glob("rl_model_*_steps.manifest.json")):
            time.sleep(0.05)  # the first attempt runs to its first checkpoint (a fresh start would open a new folder)
        time.sleep(random.uniform(args.min_wait, args.max_wait))
        if process.poll() is not None:  # finished (or failed) before the kill came
            if process.returncode != 0:
                early_exits += 1
                print(f"run exited with {process.returncode} before kill {kills + 1}:\n{process.stderr.read()[-2000:]}")
            break
        process.send_signal(signal.SIGKILL)
        process.wait()
        kills += 1
        resumes_ok += bool(resume)  # it started from a checkpoint and trained until this kill
        rows = monitor_rows(run) if run.is_dir() else {}
        # every row the files had when this attempt started is still there, in place
        for name, lines in rows_at_start.items():
            now = rows.get(name, [])
            lost_rows += sum(1 for i, line in enumerate(lines) if i >= len(now) or now[i] != line)
        reached = resumed_from + logged_steps(rows) - logged_steps(rows_at_start)  # env steps this attempt got to (finished episodes)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            checkpoint = latest_complete_checkpoint(run) if run.is_dir() else None
        resumed_from, rows_at_start = (0 if checkpoint is None else checkpoint[1]), rows
        lost_steps.append(max(reached - resumed_from, 0))

    final = subprocess.run(command + (["--resume", str(run)] if resumed_from else []), capture_output=True, text=True)
    finished = final.returncode == 0 and (run / f"{env_name(args.env)}.zip").is_file()
    print(f"kills {kills}; resumes that started from a checkpoint and trained until the next kill {resumes_ok}; "
          f"final resume {'finished the budget' if finished else 'FAILED: ' + final.stderr[-2000:]}")  # fmt: skip
    if lost_steps:
        print(f"env steps lost per kill (logged before the kill - checkpoint resumed from): max {max(lost_steps)}, "
              f"mean {sum(lost_steps) / len(lost_steps):.0f}; checkpoint interval {args.save_freq}")  # fmt: skip
    print(f"monitor rows lost across kills and resumes: {lost_rows}; runs that exited with an error before a kill: {early_exits}")


if __name__ == "__main__":
    main()
