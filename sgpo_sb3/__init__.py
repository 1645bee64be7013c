"""sgpo_sb3: GenPO and SteerGenPO as Stable-Baselines3 plugins."""

from sgpo_sb3.common.flow import AugmentedRolloutBuffer, CoupledFlow, GenPOPolicy
from sgpo_sb3.common.kl_adaptive import KLAdaptiveLR, kl_adaptive_learning_rate
from sgpo_sb3.genpo import GenPO

__version__ = "0.1.0"

__all__ = ["AugmentedRolloutBuffer", "CoupledFlow", "GenPO", "GenPOPolicy", "KLAdaptiveLR", "kl_adaptive_learning_rate"]
