from sgpo_sb3.common.flow.policies import CnnGenPOPolicy, GenPOPolicy, MultiInputGenPOPolicy

# SB3-style aliases, so that GenPO("MlpPolicy", env) works like PPO("MlpPolicy", env).
MlpPolicy = GenPOPolicy
CnnPolicy = CnnGenPOPolicy
MultiInputPolicy = MultiInputGenPOPolicy

__all__ = ["CnnGenPOPolicy", "CnnPolicy", "GenPOPolicy", "MlpPolicy", "MultiInputGenPOPolicy", "MultiInputPolicy"]
