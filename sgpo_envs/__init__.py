"""sgpo_envs: Gymnasium wrappers for latent steering, and benchmark tasks (registered on import, with
gymnasium-robotics' tasks: Fetch, PointMaze / AntMaze, Adroit, Franka Kitchen, and, with mjlab installed, mjlab's
GPU-batched tasks).

Importing the package registers the tasks and loads MuJoCo, NumPy and Gymnasium only; the latent wrapper (torch,
Stable-Baselines3, the frozen GenPO) and the other public names load on first use.
"""

import contextlib
import importlib
import io
from typing import TYPE_CHECKING, Any

import sgpo_envs.tasks  # noqa: F401  (registers the sgpo_envs/ tasks)

with contextlib.redirect_stderr(
    io.StringIO()
):  # its import prints a notice on the Adroit *Dense-v1 rewards (no sgpo config uses them)
    import gymnasium_robotics  # noqa: F401  (registers its tasks; cheap once sgpo_envs' own imports are done)

if TYPE_CHECKING:  # the names as type checkers and IDEs see them
    from sgpo_envs.latent_steer import LatentSteerVecEnv, LatentSteerWrapper
    from sgpo_envs.mjlab_vec_env import MjlabEnv, MjlabVecEnv
    from sgpo_envs.path_commands import PathCommands
    from sgpo_envs.planning import PathPlanner, PlannerParams, ReferencePath, load_path_file, reference_paths
    from sgpo_envs.tasks.default_pose import DefaultPosePolicy

# public name -> the module that defines it
_LAZY = {
    "DefaultPosePolicy": "sgpo_envs.tasks.default_pose",
    "LatentSteerVecEnv": "sgpo_envs.latent_steer",
    "LatentSteerWrapper": "sgpo_envs.latent_steer",
    "MjlabEnv": "sgpo_envs.mjlab_vec_env",
    "MjlabVecEnv": "sgpo_envs.mjlab_vec_env",
    "PathCommands": "sgpo_envs.path_commands",
    "PathPlanner": "sgpo_envs.planning",
    "PlannerParams": "sgpo_envs.planning",
    "ReferencePath": "sgpo_envs.planning",
    "load_path_file": "sgpo_envs.planning",
    "reference_paths": "sgpo_envs.planning",
}

__all__ = [
    "DefaultPosePolicy",
    "LatentSteerVecEnv",
    "LatentSteerWrapper",
    "MjlabEnv",
    "MjlabVecEnv",
    "PathCommands",
    "PathPlanner",
    "PlannerParams",
    "ReferencePath",
    "load_path_file",
    "reference_paths",
]


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'sgpo_envs' has no attribute {name!r}")
    return getattr(importlib.import_module(_LAZY[name]), name)


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
