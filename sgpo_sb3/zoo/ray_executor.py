"""``sgpo study --executor ray``: a study's cells as Ray tasks, on one machine or a cluster (``--address``).

Each cell is one task in a fresh worker process (``max_calls=1``, one torch thread, ``cpus_per_cell`` CPUs and
``gpus_per_cell`` GPUs of Ray's resources) that trains and evaluates it exactly as a local worker does
(:func:`sgpo_sb3.zoo.study_cell.execute_cell`). Ray retries a task whose worker died (SIGKILL, a lost node) up to
``max_retries`` times, and the retry resumes from the cell's latest complete checkpoint where it can see it.

Two storage modes:

- ``shared=True``: every node sees the driver's runs and results folders (an NFS or Lustre mount at the same path);
  tasks write their run folders and result files there, as local workers do.
- ``shared=False``: each node trains in a scratch folder of its own; a cell's result travels back through Ray's object
  store and the driver writes it, and a GenPO base's run folder (without its checkpoints) travels back as a zip,
  is unpacked into the driver's runs folder and is sent on to the node that runs each stage-2 cell on it. A retry on
  another node starts that cell over, since its checkpoints stayed on the node that died.

Every node needs the same sgpo (and the same zoo configs) installed: a cell's key, checked by the task, refuses a node
whose configuration of the cell differs from the driver's.
"""

import contextlib
import io
import json
import os
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Any

from sgpo_sb3.common.extras import require
from sgpo_sb3.zoo.executor import Outcome
from sgpo_sb3.zoo.study import Cell, Study, StudyError, cell_result_path
from sgpo_sb3.zoo.study_cell import write_result

RAY_FEATURE = "sgpo study --executor ray"
SKIPPED_IN_ARCHIVE = ("rl_model_", "cell.lock", "tensorboard")  # checkpoints and logs stage 2 does not read
LOCK_WAIT_S = 120.0  # how long a task waits for its cell's folder held by a worker of an earlier driver


def check_ray() -> None:
    """Ray is importable, or a MissingExtraError naming ``sgpo[ray]``."""
    require("ray", "ray", RAY_FEATURE)


def check_resources(cpus_per_cell: float, gpus_per_cell: float) -> None:
    """A StudyError unless each cell reserves some CPU and no negative GPU share."""
    if not cpus_per_cell > 0 or not gpus_per_cell >= 0:
        raise StudyError(f"--cpus-per-cell must be > 0 and --gpus-per-cell >= 0, got {cpus_per_cell} and {gpus_per_cell}")


def pack_run(log_folder: Path) -> bytes:
    """A cell's log folder as zip bytes, without checkpoints, the lock or TensorBoard logs."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for path in sorted(Path(log_folder).rglob("*")):
            relative = path.relative_to(log_folder)
            if path.is_file() and not any(part.startswith(SKIPPED_IN_ARCHIVE) for part in relative.parts):
                archive.write(path, relative.as_posix())
    return buffer.getvalue()


def unpack_run(archive: bytes, log_folder: Path) -> None:
    """Unpack :func:`pack_run`'s bytes into ``log_folder`` (zipfile drops absolute and ``..`` member paths)."""
    log_folder.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(io.BytesIO(archive)) as members:
        members.extractall(log_folder)


def node_scratch(study_name: str, node_id: str) -> Path:
    """The folder a node trains in when there is no shared filesystem: one per study and node."""
    return Path(tempfile.gettempdir()) / "sgpo-ray" / study_name / node_id[:16]


def run_cell_task(
    study_text: str,
    study_file: str,
    cell_name: str,
    key: str,
    cwd: str,
    runs_folder: str,
    results_folder: str,
    shared: bool,
    base: tuple[bytes, dict[str, Any]] | None,
) -> dict[str, Any]:
    """The body of one Ray task: train and evaluate ``cell_name`` of the study whose text is ``study_text``.

    :param cwd: the driver's working folder (relative paths of a shared filesystem resolve from it)
    :param base: without a shared filesystem, a stage-2 cell's base: (its :func:`pack_run` bytes, its result)
    :return: ``result`` (the cell's result), ``run_archive`` (a GenPO cell's packed log folder without a shared
        filesystem, else None) and ``node`` (Ray's node id)
    """
    import ray

    from sgpo_sb3.zoo.study import load_study
    from sgpo_sb3.zoo.study_cell import TRAINING_RECORD, execute_cell

    node = ray.get_runtime_context().get_node_id()
    if shared:
        os.chdir(cwd)
        runs, results = Path(runs_folder), Path(results_folder)
    else:
        scratch = node_scratch(Path(study_file).stem, node)
        runs, results = scratch / "runs", scratch / "results"
    with tempfile.TemporaryDirectory() as folder:
        study_path = Path(folder) / Path(study_file).name
        study_path.write_text(study_text)
        study = load_study(study_path)
    cell = {c.name: c for c in study.cells}[cell_name]
    if cell.key() != key:
        raise StudyError(
            f"{cell_name}: this node's configuration of the cell differs from the driver's (another sgpo or zoo_configs "
            "version)"
        )
    if base is not None and cell.base is not None:
        base_folder = cell.base.run_folder(runs)
        if not any(base_folder.rglob(TRAINING_RECORD)):
            unpack_run(base[0], base_folder)
        write_result(cell_result_path(results, cell.base), base[1])
    done = cell_result_path(results, cell)
    if shared and done.is_file():  # a retry of a task whose worker died after writing its result
        return {"result": json.loads(done.read_text()), "run_archive": None, "node": node}
    log_folder = cell.run_folder(runs)
    with _lock_when_free(log_folder), _output_to(log_folder / "cell.log"):
        result = execute_cell(study, cell, runs, results, write=shared)
    archive = pack_run(log_folder) if not shared and cell.method == "genpo" else None
    return {"result": result, "run_archive": archive, "node": node}


def _lock_when_free(log_folder: Path, wait_s: float = LOCK_WAIT_S) -> contextlib.ExitStack:
    """The cell's lock, waited for while a worker of an earlier driver still holds it (Ray ends a dead driver's tasks
    within seconds); a CellInUse after ``wait_s``."""
    from sgpo_sb3.zoo.study_cell import CellInUse, cell_lock

    deadline = time.monotonic() + wait_s
    stack = contextlib.ExitStack()
    while True:
        try:
            stack.enter_context(cell_lock(log_folder))
            return stack
        except CellInUse:
            if time.monotonic() > deadline:
                raise
            time.sleep(1.0)


@contextlib.contextmanager
def _output_to(log: Path):
    """The task's stdout and stderr (Python's and the C libraries') appended to ``log`` while it runs."""
    with log.open("a") as output:
        saved = [os.dup(1), os.dup(2)]
        os.dup2(output.fileno(), 1)
        os.dup2(output.fileno(), 2)
        try:
            yield
        finally:
            for descriptor, copy in zip((1, 2), saved, strict=True):
                os.dup2(copy, descriptor)
                os.close(copy)


class RayExecutor:
    """Cells as Ray tasks (see the module docstring).

    :param address: a running cluster's address (``ray start --head`` printed it; ``auto`` finds one on this machine);
        None starts a Ray instance on this machine for the study's lifetime
    :param cpus_per_cell: Ray CPUs each cell's task reserves (its torch runs one thread)
    :param gpus_per_cell: Ray GPUs each cell's task reserves (fractions share a GPU)
    :param max_retries: retries of a task whose worker died
    :param shared: whether every node sees the driver's runs and results folders
    """

    def __init__(
        self,
        study: Study,
        runs_folder: Path,
        results_folder: Path,
        address: str | None = None,
        cpus_per_cell: float = 1.0,
        gpus_per_cell: float = 0.0,
        max_retries: int = 3,
        shared: bool = True,
    ):
        ray = require("ray", "ray", RAY_FEATURE)
        check_resources(cpus_per_cell, gpus_per_cell)
        self.ray, self.study, self.shared = ray, study, shared
        self.runs_folder, self.results_folder = Path(runs_folder), Path(results_folder)
        self.cpus_per_cell, self.gpus_per_cell = float(cpus_per_cell), float(gpus_per_cell)
        threads = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
        ray.init(
            address=address,
            include_dashboard=False,
            log_to_driver=False,
            logging_level="ERROR",
            runtime_env={"env_vars": threads},
        )
        self.task = ray.remote(
            num_cpus=self.cpus_per_cell,
            num_gpus=self.gpus_per_cell,
            max_calls=1,  # a fresh process per cell, as a local worker: no state carried from one cell to the next
            max_retries=max_retries,  # worker deaths; a cell's own errors are not retried (they would repeat)
        )(run_cell_task)
        self.study_text = Path(study.path).read_text()
        self.running: dict[Any, tuple[Cell, float]] = {}
        self.bases: dict[Cell, Any] = {}

    def capacity(self) -> int:
        resources = self.ray.cluster_resources()
        slots = int(resources.get("CPU", 0) // self.cpus_per_cell)
        if self.gpus_per_cell > 0:
            slots = min(slots, int(resources.get("GPU", 0) // self.gpus_per_cell))
        return max(slots, 1)

    def submit(self, cell: Cell) -> str:
        base = None
        if not self.shared and cell.base is not None:
            if cell.base not in self.bases:
                base_result = json.loads(cell_result_path(self.results_folder, cell.base).read_text())
                self.bases[cell.base] = self.ray.put((pack_run(cell.base.run_folder(self.runs_folder)), base_result))
            base = self.bases[cell.base]
        reference = self.task.remote(
            self.study_text,
            Path(self.study.path).name,
            cell.name,
            cell.key(),
            os.getcwd(),
            str(self.runs_folder),
            str(self.results_folder),
            self.shared,
            base,
        )
        self.running[reference] = (cell, time.monotonic())
        where = f"log {cell.run_folder(self.runs_folder) / 'cell.log'}" if self.shared else "log in its node's scratch folder"
        return f"Ray task, {where}"

    def finished(self) -> list[Outcome]:
        if not self.running:
            return []
        ready, _ = self.ray.wait(list(self.running), num_returns=len(self.running), timeout=0)
        ended = []
        for reference in ready:
            cell, started = self.running.pop(reference)
            seconds = time.monotonic() - started
            try:
                returned = self.ray.get(reference)
            except Exception as error:
                from sgpo_sb3.zoo.study_cell import CellInUse

                in_use = isinstance(getattr(error, "cause", None), CellInUse)  # another study holds it: tried again later
                ended.append(Outcome(cell, False, seconds, _last_line(error), in_use=in_use))
                continue
            if not self.shared:
                self._store(cell, returned)
            ended.append(Outcome(cell, True, seconds))
        return ended

    def _store(self, cell: Cell, returned: dict[str, Any]) -> None:
        """Without a shared filesystem: the driver writes the result, and unpacks a GenPO base's run folder."""
        result = returned["result"]
        log_folder = cell.run_folder(self.runs_folder)
        if returned["run_archive"] is not None:
            unpack_run(returned["run_archive"], log_folder)
        run_name = Path(result["run"]).relative_to(Path(result["run"]).parents[1])  # <algo>/<ENV>_<id>
        result["run"] = str(log_folder / run_name)
        write_result(cell_result_path(self.results_folder, cell), result)

    def shutdown(self) -> None:
        for reference in self.running:
            self.ray.cancel(reference, force=True)
        self.ray.shutdown()


def _last_line(error: BaseException) -> str:
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return f"{type(error).__name__}: {lines[-1] if lines else ''}"
