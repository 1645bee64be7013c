from sgpo_sb3.steer.frozen import LatentSteering, load_frozen_genpo
from sgpo_sb3.steer.steer_genpo import SteerGenPO
from sgpo_sb3.steer.warm_start import LatentWarmStart

__all__ = ["LatentSteering", "LatentWarmStart", "SteerGenPO", "load_frozen_genpo"]
