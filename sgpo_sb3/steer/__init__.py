from sgpo_sb3.steer.frozen_genpo import load_frozen_genpo
from sgpo_sb3.steer.latent_mdp import LatentSteering
from sgpo_sb3.steer.steer_genpo import LatentRule, SteerGenPO
from sgpo_sb3.steer.validation import SteerValidation
from sgpo_sb3.steer.warm_start import LatentWarmStart

__all__ = ["LatentRule", "LatentSteering", "LatentWarmStart", "SteerGenPO", "SteerValidation", "load_frozen_genpo"]
