from sgpo_sb3.common.flow.policies import GenPOPolicy

# SB3-style alias, so that GenPO("MlpPolicy", env) works like PPO("MlpPolicy", env).
MlpPolicy = GenPOPolicy

__all__ = ["GenPOPolicy", "MlpPolicy"]
