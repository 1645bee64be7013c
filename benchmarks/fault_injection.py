"""Kill a training run (or a study) with SIGKILL at random moments (checkpoint writes included) and resume it, N times.

A run: prints kills, resumes that started and trained on, env steps lost per kill (the steps logged before the kill
minus the steps the resume restarts from: the checkpoint's last update), monitor rows lost (rows of episodes that
ended within the resumed step count, present before a kill and missing after the resume; the rows after it are
dropped on purpose, those steps are collected again), and the final model's step count against an undisturbed
run's (the same budget and rollout size).

``--study FILE``: the same for ``sgpo study`` with 2 workers, killing the study process alone (its workers must end
with it) or one worker at random; then the study runs to the end, and every cell is checked: one result, its
env steps those of the undisturbed run of the same study, its evaluation that of its own final model (evaluated
again here).

    python benchmarks/fault_injection.py --kills 20            # GenPO on Pendulum-v1
    python benchmarks/fault_injection.py --kills 5 --algo ppo --env Hopper-v5 --timesteps 60000 --save-freq 4096
    python benchmarks/fault_injection.py --study studies/smoke.yml --kills 6
    python benchmarks/fault_injection.py --payloads     # hostile inputs: rc, files written, seconds, peak memory

``--payloads``: each input of :data:`PAYLOADS` (names from strings, evaluated env kwargs, YAML aliases, oversized
files, budgets and frequencies out of range) in a fresh folder, as a stranger would pass it; each must end with rc 2
and an ``sgpo <command>: error:`` line, create no ``PWNED`` file and write nothing, in seconds and little memory.
"""

import argparse
import json
import math
import random
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

from sgpo_sb3.zoo.runs import env_name, latest_complete_checkpoint

TRAIN = ["train", "--algo", "ppo", "--env", "Pendulum-v1", "-n", "512", "-f", "logs"]
LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\nc: &c [*b, *b, *b, *b, *b, *b]\n"
# name -> (the sgpo arguments, files to write first {name: text})
PAYLOADS: dict[str, tuple[list[str], dict[str, str]]] = {
    "callback os.system": ([*TRAIN, "-params", "callback:[{'os.system': {'command': 'touch PWNED'}}]"], {}),
    "env_wrapper pydoc.pipepager": ([*TRAIN, "-params", "env_wrapper:[{'pydoc.pipepager': {'cmd': 'touch PWNED'}}]"], {}),
    "vec_env_wrapper cmd.Cmd": ([*TRAIN, "-params", "vec_env_wrapper:['cmd.Cmd']"], {}),
    "policy os.system": ([*TRAIN, "-params", "policy:'os.system'"], {}),
    "env-kwargs eval": ([*TRAIN, "--env-kwargs", "g:__import__('os').system('touch PWNED') or 10.0"], {}),
    "env-kwargs unknown": ([*TRAIN, "--env-kwargs", "bogus:1"], {}),
    "learning_rate string": ([*TRAIN, "-params", "learning_rate:'abc'"], {}),
    "negative net_arch": ([*TRAIN, "-params", "policy_kwargs:dict(net_arch=[-5])"], {}),
    "save-freq -3": ([*TRAIN, "--save-freq", "-3"], {}),
    "study billion laughs": (
        ["study", "laughs.yml", "--runs-folder", "runs", "--results-folder", "results"],
        {"laughs.yml": "study: laughs\ntasks: [Pendulum-v1]\nseeds: [0]\nmethods: {genpo: {n_timesteps: 512}}\n" + LAUGHS},
    ),
    "study rollout_buffer_class": (
        ["study", "bad.yml", "--runs-folder", "runs", "--results-folder", "results"],
        {
            "bad.yml": "study: bad\ntasks: [Pendulum-v1]\nseeds: [0]\nmethods: {ppo: {n_timesteps: 512, settings: "
            "{rollout_buffer_class: os.system}}}\n"
        },
    ),
    "path file of 20k points": (
        ["paths", "--env", "sgpo_envs/Velocity-Flat-H1-v0", "--run", "x", "--path-file", "big.json", "-o", "out"],
        {"big.json": json.dumps({"name": "big", "points": [[float(i), 0.0] for i in range(20_001)], "time_limit_s": 9})},
    ),
    "robustness push nan": (["robustness", "--env", "sgpo_envs/Velocity-Flat-H1-v0", "--run", "x", "--pushes", "nan"], {}),
}


def payload_faults() -> None:
    """Run every input of PAYLOADS and print what each did."""
    import resource

    print(f"{'input':<30} {'rc':>3} {'error line':>10} {'PWNED':>6} {'written':>8} {'s':>6} {'peak MB':>8}")
    for name, (argv, files) in PAYLOADS.items():
        with tempfile.TemporaryDirectory() as folder:
            for file, text in files.items():
                (Path(folder) / file).write_text(text)
            before = {p.name for p in Path(folder).iterdir()}
            started = time.monotonic()
            done = subprocess.run(
                [sys.executable, "-m", "sgpo_sb3.cli", *argv], cwd=folder, capture_output=True, text=True, timeout=300
            )
            seconds = time.monotonic() - started
            peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
            written = sorted({p.name for p in Path(folder).iterdir()} - before)
            command = argv[0]
            error = f"sgpo {command}: error:" in done.stderr or "sgpo: error:" in done.stderr
            pwned = (Path(folder) / "PWNED").exists()
            print(f"{name:<30} {done.returncode:>3} {error!s:>10} {pwned!s:>6} {len(written):>8} {seconds:6.1f} {peak:8.0f}")


def undisturbed_steps(budget: int, rollout: int) -> int:
    """Where an undisturbed on-policy run of ``budget`` steps ends: whole rollouts, the first at or past the budget."""
    return math.ceil(budget / rollout) * rollout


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
    parser.add_argument("--study", type=Path, default=None, help="kill and rerun this study instead of one run")
    parser.add_argument("--payloads", action="store_true", help="run the hostile inputs instead (see the docstring)")
    args = parser.parse_args()
    if args.payloads:
        payload_faults()
        return
    random.seed(args.seed)
    folder = args.folder or Path(tempfile.mkdtemp(prefix="sgpo_faults_"))
    if args.study is not None:
        return study_faults(args, folder)
    command = [
        sys.executable,
        "-m",
        "sgpo_sb3.cli",
        "train",
        "--algo",
        args.algo,
        "--env",
        args.env,
        "-n",
        str(args.timesteps),
        "--save-freq",
        str(args.save_freq),
        "--seed",
        str(args.seed),
        "-f",
        str(folder),
        "--no-progress",
        "--eval-freq",
        "-1",
        "--num-threads",
        "1",
    ]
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
        reached = (
            resumed_from + logged_steps(rows) - logged_steps(rows_at_start)
        )  # env steps this attempt got to (finished episodes)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            checkpoint = latest_complete_checkpoint(run) if run.is_dir() else None
        rollout = rollout_size(run) if run.is_dir() else 1
        resumed_from = 0 if checkpoint is None else max(checkpoint[1] - 1, 0) // rollout * rollout  # the resume restarts there
        rows_at_start = {name: kept_rows(lines, resumed_from // max(len(rows), 1)) for name, lines in rows.items()}
        lost_steps.append(max(reached - resumed_from, 0))

    final = subprocess.run(
        command + (["--resume", str(run)] if resumed_from or run.is_dir() else []), capture_output=True, text=True
    )
    finished = final.returncode == 0 and (run / f"{env_name(args.env)}.zip").is_file()
    print(
        f"kills {kills}; resumes that started from a checkpoint and trained until the next kill {resumes_ok}; "
        f"final resume {'finished the budget' if finished else 'FAILED: ' + final.stderr[-2000:]}"
    )
    if finished:
        steps = saved_steps(run / f"{env_name(args.env)}.zip")
        expected = undisturbed_steps(args.timesteps, rollout_size(run))
        print(
            f"final model: {steps} env steps; an undisturbed run ends at {expected} "
            f"({'the same' if steps == expected else 'DIFFERENT'})"
        )
    if lost_steps:
        print(
            f"env steps lost per kill (logged before the kill - checkpoint resumed from): max {max(lost_steps)}, "
            f"mean {sum(lost_steps) / len(lost_steps):.0f}; checkpoint interval {args.save_freq}"
        )
    print(
        f"monitor rows lost across kills and resumes: {lost_rows}; runs that exited with an error before a kill: {early_exits}"
    )


def saved_steps(model: Path) -> int:
    from sgpo_sb3.zoo.runs import saved_timesteps

    return saved_timesteps(model)


def rollout_size(run: Path) -> int:
    """n_steps x n_envs of a run, from its config.yml."""
    from sgpo_sb3.zoo.runs import read_run_config

    config = read_run_config(next(run.glob("*/config.yml")))
    return int(config.get("n_steps", 2048)) * int(config.get("n_envs", 1))


def kept_rows(lines: list[str], steps: int) -> list[str]:
    """The rows of episodes that ended within an env's first ``steps`` steps (what a resume keeps)."""
    kept, total = [], 0
    for line in lines:
        total += int(line.split(",")[1])
        if total > steps:
            break
        kept.append(line)
    return kept


def study_faults(args: argparse.Namespace, folder: Path) -> None:
    """Kill ``sgpo study`` (the study process alone, or one worker) at random moments, rerun it to the end, check the cells."""
    import os

    from sgpo_sb3.zoo.study import load_study

    def command(name: str) -> list[str]:
        return [
            sys.executable,
            "-m",
            "sgpo_sb3.cli",
            "study",
            str(args.study),
            "--workers",
            "2",
            "--results-folder",
            str(folder / name / "results"),
            "--runs-folder",
            str(folder / name / "runs"),
        ]

    study = load_study(args.study)
    print(f"# study {study.name}: {len(study.cells)} cells; undisturbed run, then {args.kills} kills; folder {folder}")
    subprocess.run(command("undisturbed"), check=True, stdout=subprocess.DEVNULL)
    kills = {"study process": 0, "worker": 0}
    orphans = 0
    results = folder / "killed" / "results" / "cells"
    while sum(kills.values()) < args.kills and len(list(results.glob("*.json"))) < len(study.cells):
        process = subprocess.Popen(command("killed"), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(random.uniform(args.min_wait, args.max_wait))
        workers = []
        while not workers and process.poll() is None:  # wait for a worker inside its cell (holding its lock)
            locks = [lock for lock in (folder / "killed" / "runs").rglob("cell.lock") if lock.read_text().strip()]
            workers = [int(lock.read_text()) for lock in locks if _alive(int(lock.read_text()))]
            time.sleep(0.1)
        if process.poll() is not None:
            break
        if sum(kills.values()) % 2:  # alternately one worker and the study process
            os.kill(random.choice(workers), signal.SIGKILL)
            kills["worker"] += 1
            process.wait()  # the study goes on with the other cells and reports the killed one as failed
        else:
            process.kill()
            process.wait()
            kills["study process"] += 1
            time.sleep(2.0)
            orphans += sum(_alive(pid) for pid in workers)
    final = subprocess.run(command("killed"), capture_output=True, text=True)
    print(
        f"kills: {kills}; workers alive 2 s after their study process was killed: {orphans}; final run exit code "
        f"{final.returncode}"
    )
    mismatched, evaluations_checked, evaluations_wrong = [], 0, []
    for cell in study.cells:
        undisturbed = json.loads((folder / "undisturbed" / "results" / "cells" / f"{cell.name}.json").read_text())
        path = results / f"{cell.name}.json"
        if not path.is_file():
            mismatched.append(f"{cell.name}: no result")
            continue
        killed = json.loads(path.read_text())
        if killed["env_steps"] != undisturbed["env_steps"]:
            mismatched.append(f"{cell.name}: {killed['env_steps']} env steps, undisturbed {undisturbed['env_steps']}")
        again = reevaluate(study, cell, Path(killed["run"]))
        evaluations_checked += 1
        if again != {rule: figures["mean"] for rule, figures in killed["eval"].items()}:
            evaluations_wrong.append(cell.name)
    print(
        f"cells with the undisturbed run's env steps: {len(study.cells) - len(mismatched)} of {len(study.cells)}"
        + "".join(f"\n  {m}" for m in mismatched)
    )
    print(
        f"cells whose recorded evaluation is their own final model's: {evaluations_checked - len(evaluations_wrong)} of "
        f"{evaluations_checked}" + "".join(f"\n  {name}" for name in evaluations_wrong)
    )


def reevaluate(study, cell, run: Path) -> dict[str, float]:
    """The cell's evaluation redone here, with one torch thread as its worker ran it (the flow's round-off depends on it)."""
    import torch as th

    from sgpo_sb3.zoo.study_cell import evaluate

    th.set_num_threads(1)
    return {rule: figures["mean"] for rule, figures in evaluate(cell, run, study)[0].items()}


def _alive(pid: int) -> bool:
    import os

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    status = Path(f"/proc/{pid}/stat")
    return not (status.is_file() and status.read_text().split()[2] == "Z")


if __name__ == "__main__":
    main()
