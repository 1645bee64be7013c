"""sgpo_envs: Gymnasium wrappers for latent steering, and benchmark tasks (registered on import)."""

import sgpo_envs.tasks  # noqa: F401  (registers the sgpo_envs/ tasks)
from sgpo_envs.latent_steer import LatentSteerVecEnv, LatentSteerWrapper
from sgpo_envs.planning import PathPlanner, PlannerParams, ReferencePath, load_path_file, reference_paths
from sgpo_envs.tasks.default_pose import DefaultPosePolicy

__all__ = [
    "DefaultPosePolicy",
    "LatentSteerVecEnv",
    "LatentSteerWrapper",
    "PathPlanner",
    "PlannerParams",
    "ReferencePath",
    "load_path_file",
    "reference_paths",
]
