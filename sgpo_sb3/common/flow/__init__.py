from sgpo_sb3.common.flow.buffers import AugmentedRolloutBuffer, augmented_action_space
from sgpo_sb3.common.flow.flow import CoupledFlow, standard_normal_log_prob
from sgpo_sb3.common.flow.policies import GenPOPolicy

__all__ = ["AugmentedRolloutBuffer", "CoupledFlow", "GenPOPolicy", "augmented_action_space", "standard_normal_log_prob"]
