"""sgpo_sb3: GenPO and SteerGenPO as Stable-Baselines3 plugins."""

from sgpo_sb3.common.export import DeployedController, export_genpo
from sgpo_sb3.common.flow import (
    AugmentedDictRolloutBuffer,
    AugmentedRolloutBuffer,
    CnnGenPOPolicy,
    CoupledFlow,
    DeploymentFlow,
    GenPOPolicy,
    MultiInputGenPOPolicy,
)
from sgpo_sb3.common.kl_adaptive import KLAdaptiveLR, kl_adaptive_learning_rate
from sgpo_sb3.common.normalization import ObservationNormalizer
from sgpo_sb3.common.symmetry import MirrorAugmentation
from sgpo_sb3.genpo import GenPO
from sgpo_sb3.steer import LatentRule, LatentSteering, LatentWarmStart, SteerGenPO, SteerValidation, load_frozen_genpo
from sgpo_sb3.version import __version__

__all__ = [
    "AugmentedDictRolloutBuffer",
    "AugmentedRolloutBuffer",
    "CnnGenPOPolicy",
    "CoupledFlow",
    "DeployedController",
    "DeploymentFlow",
    "GenPO",
    "GenPOPolicy",
    "KLAdaptiveLR",
    "LatentRule",
    "LatentSteering",
    "LatentWarmStart",
    "MirrorAugmentation",
    "MultiInputGenPOPolicy",
    "ObservationNormalizer",
    "SteerGenPO",
    "SteerValidation",
    "__version__",
    "export_genpo",
    "kl_adaptive_learning_rate",
    "load_frozen_genpo",
]
