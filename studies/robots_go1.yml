# The paper's Go2 row on Go1 (`sgpo_envs/Velocity-Flat-Go1-v1`, the version whose PPO meets the command-grid target,
# through a fine-tune chain: docs/results/robots): PPO vs GenPO vs SteerGenPO, zero vs random latent, from scratch on
# training seeds and evaluation start states no earlier run used. Frozen (this file committed) before its first cell
# ran; nothing below was tuned on these seeds.
#
# Budgets: PPO and GenPO 3M env steps, the zoo configs' n_timesteps for the flat Go1 (the shipped PPO took 6.75M
# through two task versions, so these cells compare the methods at one budget; they do not reproduce it); stage 2
# 300k, the zoo's steergenpo entry (latent penalty 0.001, bound 3.0, initial latent std 0.5, LatentWarmStart, full
# command ranges), the checkpoint also selected on validation start states (`validated`, beside the last model).
# Evaluation: the full command ranges (command_curriculum False), 10 episodes of 1,000 steps per rule, reset seeds
# 8000..8009.
study: robots_go1
tasks: [sgpo_envs/Velocity-Flat-Go1-v1]
seeds: [300, 301, 302]
episodes: 10
eval_seed: 8000
eval_env_kwargs: {sgpo_envs/Velocity-Flat-Go1-v1: {command_curriculum: false}}
methods:
  genpo: {n_timesteps: 3000000}
  steergenpo:
    n_timesteps: 300000
    validation: {episodes: 10}
  ppo: {n_timesteps: 3000000}
