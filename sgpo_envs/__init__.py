"""sgpo_envs: Gymnasium wrappers for latent steering (and, later, benchmark tasks)."""

from sgpo_envs.latent_steer import LatentSteerVecEnv, LatentSteerWrapper

__all__ = ["LatentSteerVecEnv", "LatentSteerWrapper"]
