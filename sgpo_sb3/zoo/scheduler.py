"""The study scheduler: runs a study's unfinished cells on an executor, a GenPO base before the stage-2 cells that steer
it, printing progress and the remaining time. The executors: worker processes on this machine (``local``, one torch
thread each) or Ray tasks on a cluster (``ray``, :mod:`sgpo_sb3.zoo.ray_executor`). The study file, its cells and their
configurations are ``sgpo_sb3.zoo.study``'s; one cell's work is ``sgpo_sb3.zoo.study_cell``'s."""

import fnmatch
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from sgpo_sb3.zoo.executor import Executor, Outcome
from sgpo_sb3.zoo.study import IN_USE_EXIT, Cell, Study, StudyError, cell_result_path, claim_results_folder, load_study

IN_USE_RETRY_S = 60.0  # how long a study waits before it tries a cell another study holds again

PR_SET_PDEATHSIG = 1  # prctl option (linux/prctl.h)
DEFAULT_MAX_RETRIES = 3  # retries of a cell whose worker died (a signal, a lost node), each resuming its checkpoint


def default_workers() -> int:
    return max(os.cpu_count() or 1, 1)


def format_duration(seconds: float) -> str:
    minutes, seconds = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{seconds:02d}s"


class _Eta:
    """Remaining time from the seconds per env step of finished cells of the same (task, method)."""

    def __init__(self) -> None:
        self.rates: dict[tuple[str, str], list[float]] = {}

    def add(self, cell: Cell, seconds: float) -> None:
        self.rates.setdefault((cell.task, cell.method), []).append(seconds / cell.n_timesteps)

    def estimate(self, cells: list[Cell], workers: int) -> float | None:
        every = [rate for rates in self.rates.values() for rate in rates]
        if not every:
            return None
        fallback = sum(every) / len(every)
        total = 0.0
        for cell in cells:
            rates = self.rates.get((cell.task, cell.method))
            total += cell.n_timesteps * (sum(rates) / len(rates) if rates else fallback)
        return total / max(workers, 1)


def select_cells(study: Study, only: Sequence[str]) -> list[Cell]:
    """The study's cells whose names match any of the shell-style patterns ``only`` (every cell if none), with the
    base of each selected stage-2 cell, in the study's order; a pattern that matches no cell is a StudyError."""
    if not only:
        return list(study.cells)
    unmatched = [pattern for pattern in only if not any(fnmatch.fnmatchcase(cell.name, pattern) for cell in study.cells)]
    if unmatched:
        raise StudyError(f"--cells {unmatched} match no cell of study {study.name} (names such as {study.cells[0].name})")
    chosen = {cell for cell in study.cells if any(fnmatch.fnmatchcase(cell.name, pattern) for pattern in only)}
    chosen |= {cell.base for cell in chosen if cell.base is not None}
    return [cell for cell in study.cells if cell in chosen]


def run_study(
    study_path: Path,
    workers: int | None = None,
    runs_folder: Path | None = None,
    results_folder: Path | None = None,
    executor: str = "local",
    max_retries: int = DEFAULT_MAX_RETRIES,
    only: Sequence[str] = (),
    **executor_options,
) -> int:
    """Run every unfinished cell of a study (or those that ``only`` selects); returns the number of cells that failed.

    :param only: shell-style patterns of cell names (``Humanoid-v5__*``, ``*__genpo__*``): run the unfinished cells
        that match any, with the GenPO base of each selected stage-2 cell

    :param executor: ``local`` (``workers`` processes on this machine) or ``ray`` (Ray tasks; ``executor_options`` are
        :class:`sgpo_sb3.zoo.ray_executor.RayExecutor`'s: ``address``, ``cpus_per_cell``, ``gpus_per_cell``, ``shared``)
    :param max_retries: times a cell is started again after its worker died mid-cell (it resumes from its checkpoint)
    """
    study = load_study(study_path)
    selected = select_cells(study, only)
    results_folder = Path(results_folder or Path("docs") / "results" / study.name)
    runs_folder = Path(runs_folder or Path("runs") / study.name)
    if max_retries < 0:
        raise StudyError(f"--max-retries must be >= 0, got {max_retries}")
    if executor == "local":
        workers = default_workers() if workers is None else workers
        if workers < 1:
            raise StudyError(f"--workers must be >= 1, got {workers}")
        if executor_options:
            raise StudyError(f"{sorted(executor_options)} apply to --executor ray only")
    elif executor == "ray":
        if workers is not None:
            raise StudyError("--workers applies to --executor local; Ray runs as many cells as the cluster has resources for")
        from sgpo_sb3.zoo.ray_executor import check_ray, check_resources

        check_ray()  # before the results folder is claimed: a missing extra or bad option leaves nothing behind
        check_resources(executor_options.get("cpus_per_cell", 1.0), executor_options.get("gpus_per_cell", 0.0))
    else:
        raise StudyError(f"--executor must be 'local' or 'ray', got {executor!r}")
    claim_results_folder(study, results_folder)
    done = {cell for cell in study.cells if cell_result_path(results_folder, cell).is_file()}
    pending = [cell for cell in selected if cell not in done]
    if executor == "local":
        pool: Executor = LocalExecutor(study, runs_folder, results_folder, workers or 1, max_retries)
    else:
        from sgpo_sb3.zoo.ray_executor import RayExecutor

        pool = RayExecutor(study, runs_folder, results_folder, max_retries=max_retries, **executor_options)
    try:
        return _schedule(study, pool, pending, done, runs_folder, results_folder, executor)
    finally:
        pool.shutdown()


def _schedule(
    study: Study, pool: Executor, pending: list[Cell], done: set[Cell], runs_folder: Path, results_folder: Path, executor: str
) -> int:
    total = len(study.cells)
    print(
        f"study {study.name}: {total} cells, {len(done)} done, {len(pending)} to run on {pool.capacity()} worker(s) "
        f"({executor}); "
        f"results in {results_folder}, runs in {runs_folder}",
        flush=True,
    )
    failed: set[Cell] = set()
    running: set[Cell] = set()
    waiting: dict[Cell, float] = {}  # cells another study holds -> when to try again
    eta = _Eta()
    while pending or running or waiting:
        for cell, when in list(waiting.items()):
            if time.monotonic() >= when:
                del waiting[cell]
                pending.append(cell)
        for cell in [c for c in pending if c.base is not None and c.base in failed]:
            pending.remove(cell)
            failed.add(cell)
            print(f"  skipped {cell.name}: its base {cell.base.name if cell.base else ''} failed", flush=True)
        ready = [c for c in pending if c.base is None or c.base in done]
        while ready and len(running) < pool.capacity():
            cell = ready.pop(0)
            pending.remove(cell)
            running.add(cell)
            print(f"  started {cell.name} ({pool.submit(cell)})", flush=True)
        time.sleep(0.5)
        for outcome in pool.finished():
            running.discard(outcome.cell)
            if outcome.ok:
                done.add(outcome.cell)
                eta.add(outcome.cell, outcome.seconds)
                remaining = eta.estimate([*pending, *running], pool.capacity())
                eta_text = "?" if remaining is None else format_duration(remaining)
                print(
                    f"[{len(done)}/{total} done, ETA {eta_text}] finished {outcome.cell.name} in "
                    f"{format_duration(outcome.seconds)}",
                    flush=True,
                )
            elif outcome.in_use:
                waiting[outcome.cell] = time.monotonic() + IN_USE_RETRY_S
                print(f"  waiting: {outcome.cell.name} is in use by another study; trying again in {IN_USE_RETRY_S:.0f} s")
            else:
                failed.add(outcome.cell)
                print(f"[{len(done)}/{total} done] FAILED {outcome.cell.name}: {outcome.error}", flush=True)
    print(f"study {study.name}: {len(done)}/{total} cells done, {len(failed)} failed", flush=True)
    for cell in sorted(failed, key=lambda c: c.name):
        print(f"  failed: {cell.name}", flush=True)
    return len(failed)


class LocalExecutor:
    """Worker processes on this machine, one torch thread each (``python -m sgpo_sb3.zoo.study_cell``), their output in
    ``cell.log`` of the cell's run folder. A worker killed by a signal is started again (at most ``max_retries`` times):
    the cell resumes from its latest checkpoint."""

    def __init__(self, study: Study, runs_folder: Path, results_folder: Path, workers: int, max_retries: int):
        self.study, self.runs_folder, self.results_folder = study, runs_folder, results_folder
        self.workers, self.max_retries = workers, max_retries
        self.running: dict[Cell, tuple[subprocess.Popen, float, Path, int]] = {}

    def capacity(self) -> int:
        return self.workers

    def submit(self, cell: Cell, attempt: int = 0, started: float | None = None) -> str:
        folder = cell.run_folder(self.runs_folder)
        folder.mkdir(parents=True, exist_ok=True)
        log = folder / "cell.log"
        folders = [str(self.runs_folder), str(self.results_folder)]
        command = [sys.executable, "-m", "sgpo_sb3.zoo.study_cell", str(self.study.path), cell.name, *folders, cell.key()]
        env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
        with log.open("a") as output:
            process = subprocess.Popen(
                command, stdout=output, stderr=subprocess.STDOUT, env=env, preexec_fn=_dies_with(os.getpid())
            )
        self.running[cell] = (process, time.monotonic() if started is None else started, log, attempt)
        return f"log {log}"

    def finished(self) -> list[Outcome]:
        ended = []
        for cell, (process, started, log, attempt) in list(self.running.items()):
            if process.poll() is None:
                continue
            del self.running[cell]
            seconds = time.monotonic() - started
            if process.returncode == 0 and cell_result_path(self.results_folder, cell).is_file():
                ended.append(Outcome(cell, True, seconds))
            elif process.returncode < 0 and attempt < self.max_retries:  # killed by a signal: run it again, resuming
                print(
                    f"  retrying {cell.name}: its worker died of signal {-process.returncode} (retry {attempt + 1} of "
                    f"{self.max_retries})",
                    flush=True,
                )
                self.submit(cell, attempt + 1, started)
            elif process.returncode == IN_USE_EXIT:
                ended.append(Outcome(cell, False, seconds, "in use by another study", in_use=True))
            else:
                ended.append(Outcome(cell, False, seconds, f"exit {process.returncode}; see {log}"))
        return ended

    def shutdown(self) -> None:
        for process, *_ in self.running.values():
            process.terminate()


def _dies_with(parent: int):
    """A ``preexec_fn`` that makes the worker die with the study process (Linux: SIGTERM on the parent's death, even
    by SIGKILL), so a rerun never meets an orphan training on the same run folder. Elsewhere the cell lock still
    keeps a second worker off a folder in use."""
    if not sys.platform.startswith("linux"):
        return None

    def set_parent_death_signal() -> None:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:  # the parent died before the signal was set
            os._exit(1)

    return set_parent_death_signal
