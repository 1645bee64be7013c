from sgpo_sb3.genpo.genpo import GenPO
from sgpo_sb3.genpo.policies import GenPOPolicy, MlpPolicy

__all__ = ["GenPO", "GenPOPolicy", "MlpPolicy"]
