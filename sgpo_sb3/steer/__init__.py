from sgpo_sb3.steer.frozen import LatentSteering, load_frozen_genpo
from sgpo_sb3.steer.steer_genpo import SteerGenPO

__all__ = ["LatentSteering", "SteerGenPO", "load_frozen_genpo"]
