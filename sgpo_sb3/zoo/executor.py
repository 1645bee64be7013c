"""What runs a study's cells: the executor protocol the scheduler drives and the outcome of a cell it reports
(``sgpo_sb3.zoo.scheduler.LocalExecutor``, ``sgpo_sb3.zoo.ray_executor.RayExecutor``)."""

from dataclasses import dataclass
from typing import Protocol

from sgpo_sb3.zoo.study import Cell


@dataclass(frozen=True)
class Outcome:
    """A cell that ended: ``ok`` when its result file is written, else ``error`` says why (its last attempt's)."""

    cell: Cell
    ok: bool
    seconds: float
    error: str = ""
    in_use: bool = False  # another study holds the cell: it is tried again later, not failed


class Executor(Protocol):
    """Where cells run. ``capacity`` cells at a time; ``submit`` starts one (its result file written when it ends
    well); ``finished`` returns the cells that ended since the last call, after retrying those whose worker died."""

    def capacity(self) -> int: ...

    def submit(self, cell: Cell) -> str: ...

    def finished(self) -> list[Outcome]: ...

    def shutdown(self) -> None: ...
