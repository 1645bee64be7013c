# The paper's ANYmal-D row on Spot (`sgpo_envs/Velocity-Flat-Spot-v5`, the version whose PPO meets the command-grid
# target): PPO vs GenPO vs SteerGenPO, zero vs random latent, on training seeds and evaluation start states no earlier
# run used. Frozen (this file committed) before its first cell ran; nothing below was tuned on these seeds.
#
# Budgets: PPO and GenPO 3M env steps, the zoo configs' n_timesteps for -v5 (GenPO's one earlier seed met every grid
# command but 1.0 m/s at 1.5M-2M: docs/results/robots); stage 2 300k (as the G1 and MuJoCo studies), the zoo's
# -v5 steergenpo entry (latent penalty 0.001, bound 3.0, initial latent std 0.5, LatentWarmStart, full command ranges)
# with the checkpoint also selected on validation start states (`validated`, beside the last model).
# Evaluation: the full command ranges (command_curriculum False, the ranges stage 2 trains on and the grid asks for),
# 10 episodes of 1,000 steps per rule, reset seeds 8000..8009.
study: robots_spot
tasks: [sgpo_envs/Velocity-Flat-Spot-v5]
seeds: [300, 301, 302]
episodes: 10
eval_seed: 8000
eval_env_kwargs: {sgpo_envs/Velocity-Flat-Spot-v5: {command_curriculum: false}}
methods:
  genpo: {n_timesteps: 3000000}
  steergenpo:
    n_timesteps: 300000
    validation: {episodes: 10}
  ppo: {n_timesteps: 3000000}
