from sgpo_sb3.genpo.genpo import GenPO
from sgpo_sb3.genpo.policies import CnnGenPOPolicy, CnnPolicy, GenPOPolicy, MlpPolicy, MultiInputGenPOPolicy, MultiInputPolicy

__all__ = ["CnnGenPOPolicy", "CnnPolicy", "GenPO", "GenPOPolicy", "MlpPolicy", "MultiInputGenPOPolicy", "MultiInputPolicy"]
