# GenPO (stage 1) hyper-parameters in rl-zoo3's format, keyed by env id.
#
# Paper values (SteerGenPO appendix tables; Isaac Lab, rsl_rl, 2048 envs x 32 steps per rollout on a
# GPU) adapted to a 2-core CPU: 8 envs x 256 steps (2,048 samples per rollout instead of 65,536),
# 5 epochs x 4 minibatches (rsl_rl's defaults; the tables do not list them), budgets in the
# millions instead of hundreds of millions of steps. Observation and reward normalisation with
# VecNormalize stand in for Isaac Lab's normalised observations. Everything else is the paper's:
# networks, Mish activation, learning rate with the KL-adaptive schedule (desired_kl), entropy and
# value coefficients, gradient clipping, N = 5 flow steps, compression coefficient 0.01, time
# embedding 32 with a [256, 256] MLP, mixing p. The tables' "diffusion std 3.0" is not used: the
# latent is N(0, I), as in the paper's text.

Pendulum-v1:  # not in the paper; the README's default task (CPU minutes)
  n_envs: 4
  n_timesteps: !!float 1.5e5
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.9  # Pendulum's usual discount (rl-zoo3's PPO entry)
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  desired_kl: 0.01
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.0
  vf_coef: 1.0
  max_grad_norm: 1.0
  compress_coef: 0.01
  compress_norm: 'l2'
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), time_net_arch=[64, 64], time_embed_dim=32, flow_steps=5, mixing=0.95)"

Ant-v5:  # paper table "Isaaclab-Ant-v0"
  n_envs: 8
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  desired_kl: 0.01
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  compress_coef: 0.01
  compress_norm: 'l2'
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), time_net_arch=[256, 256], time_embed_dim=32, flow_steps=5, mixing=0.95)"

Humanoid-v5:  # paper table "Isaaclab-Humanoid-v0"
  n_envs: 8
  n_timesteps: !!float 3e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 5e-4
  desired_kl: 0.01
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.0
  vf_coef: 2.0
  max_grad_norm: 1.0
  compress_coef: 0.01
  compress_norm: 'l2'
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), time_net_arch=[256, 256], time_embed_dim=32, flow_steps=5, mixing=0.9)"

HalfCheetah-v5:  # not in the paper; Ant's settings
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  desired_kl: 0.01
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  compress_coef: 0.01
  compress_norm: 'l2'
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), time_net_arch=[256, 256], time_embed_dim=32, flow_steps=5, mixing=0.95)"

Hopper-v5:  # not in the paper; Ant's settings
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  desired_kl: 0.01
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  compress_coef: 0.01
  compress_norm: 'l2'
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), time_net_arch=[256, 256], time_embed_dim=32, flow_steps=5, mixing=0.95)"

Walker2d-v5:  # not in the paper; Ant's settings
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  desired_kl: 0.01
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  compress_coef: 0.01
  compress_norm: 'l2'
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), time_net_arch=[256, 256], time_embed_dim=32, flow_steps=5, mixing=0.95)"

sgpo_envs/Velocity-Flat-G1-v0: &g1_genpo  # paper table "Agent and training hyperparameters" (G1)
  n_envs: 8
  n_timesteps: !!float 2e6  # CPU scale: about 2 hours here (paper: 20,000 iterations x 24 steps x thousands of envs)
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256  # paper: 24 steps per env with thousands of envs
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  desired_kl: 0.01
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  compress_coef: 0.01
  compress_norm: 'l2'
  policy_kwargs: "dict(net_arch=dict(pi=[512, 256, 128], vf=[512, 256, 128]), activation_fn=nn.ELU, time_net_arch=[64, 64], time_embed_dim=32, flow_steps=5, mixing=0.95)"

sgpo_envs/Velocity-Flat-H1-v0: &h1_genpo  # paper table "Isaaclab-Unitree-H1-v0"
  n_envs: 8
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256  # paper: 24 steps per env with 2,048 envs
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  # CPU adaptation: with 2,048-step rollouts the per-minibatch KL estimate of the 38-dimensional latent stays
  # above 0.01 at any step size, so the paper's adaptive schedule (1e-3, desired_kl 0.01) collapses the rate and
  # training stalls; a fixed rate instead (docs/experiments.md, "Walking on H1")
  learning_rate: !!float 3e-4
  desired_kl: null
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.0  # CPU adaptation: no entropy bonus while the robot still falls within a second
  vf_coef: 1.0
  max_grad_norm: 1.0
  compress_coef: 0.01
  compress_norm: 'l2'
  # CPU adaptations, as for PPO's H1 entry (ELU; smaller initial action noise): the latent std 0.5 starts the
  # executable action at half the spread of the paper's N(0, I), under which H1's stiff legs fall; ELU instead of
  # Mish and a 64-state compression sample make the updates cheaper (docs/experiments.md, "Walking on H1")
  compress_batch_size: 64
  policy_kwargs: "dict(net_arch=dict(pi=[512, 256, 128], vf=[512, 256, 128]), activation_fn=nn.ELU, time_net_arch=[256, 256], time_embed_dim=32, flow_steps=5, mixing=0.9, latent_std=0.5)"

sgpo_envs/Velocity-Flat-G1-Legs-v0:  # this project's G1 with the policy on the 12 leg joints (waist and arms held)
  <<: *h1_genpo  # H1's CPU adaptations, with which H1 learnt to walk
  # each rollout sample joined by its left-right mirror image: H1 trained without them turned right at a fraction of
  # its left-turn rate (docs/experiments.md, "Symmetry on H1")
  callback:
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-G1-Legs-v1:  # the legs-only G1 on Isaac Lab's G1 reward terms and H1's commands
  <<: *h1_genpo
  callback:
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-H1-v1:  # H1 with mjlab's noise, start poses, foot friction and pushes
  <<: *h1_genpo
  callback:
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-G1-Legs-v2:  # the legs-only G1 of -v1 with mjlab's noise, start poses, foot friction and pushes
  <<: *h1_genpo
  callback:
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Lift-Cube-Franka-v0: &franka_genpo  # paper table "Isaaclab-Franka-Arm-v0"
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256  # paper: 24 steps per env with 2,048 envs
  batch_size: 512
  n_epochs: 5
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: !!float 1e-4
  clip_range: 0.2
  ent_coef: 0.006
  vf_coef: 1.0
  max_grad_norm: 1.0
  desired_kl: 0.01
  clip_range_vf: 0.2
  compress_coef: 0.01
  compress_norm: 'l2'
  policy_kwargs: "dict(net_arch=dict(pi=[256, 128, 64], vf=[256, 128, 64]), time_net_arch=[256, 256], time_embed_dim=32, flow_steps=5, mixing=0.9)"

sgpo_envs/Lift-Cube-Franka-v1:  # -v0 with the arm's action scale 1.0, so clipped actions reach the cube
  <<: *franka_genpo

sgpo_envs/Lift-Cube-Franka-v2:  # -v1 with lifting and carrying paid only after the gripper has reached the cube
  <<: *franka_genpo

sgpo_envs/Lift-Cube-Franka-v3:  # -v2 with Playground's delta joint-target action (0.04 rad per step)
  <<: *franka_genpo

sgpo_envs/Velocity-Flat-Spot-v0:  # paper table "Isaaclab-Anymal-D-v0" (Spot stands in for ANYmal-D)
  n_envs: 8
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256  # paper: 24 steps per env with thousands of envs
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  clip_range: 0.2
  ent_coef: 0.005
  vf_coef: 1.0
  max_grad_norm: 1.0
  desired_kl: 0.01
  clip_range_vf: 0.2
  compress_coef: 0.01
  compress_norm: 'l2'
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128, 128], vf=[128, 128, 128]), time_net_arch=[256, 256], time_embed_dim=32, flow_steps=5, mixing=0.95)"

sgpo_envs/Velocity-Rough-H1-v0:  # the paper's H1 task is Isaac Lab's rough one: the flat H1 settings above
  <<: *h1_genpo

sgpo_envs/Velocity-Rough-Go1-v0:  # paper table "Isaaclab-Unitree-Go2-v0" (Go1 stands in for Go2)
  n_envs: 8
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256  # paper: 24 steps per env with 2,048 envs
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  desired_kl: 0.01
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  compress_coef: 0.01
  compress_norm: 'l2'
  policy_kwargs: "dict(net_arch=dict(pi=[512, 256, 128], vf=[512, 256, 128]), time_net_arch=[256, 256], time_embed_dim=32, flow_steps=5, mixing=0.9)"

# The quadrupeds on a command curriculum: the settings the humanoids learnt to walk with, as ppo.yml's entries
sgpo_envs/Velocity-Flat-Spot-v1:
  <<: *h1_genpo
  n_timesteps: !!float 3e6
  callback:
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-Spot-v2:  # -v1 with a trot term
  <<: *h1_genpo
  n_timesteps: !!float 3e6
  callback:
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-Spot-v3:  # -v2 with w_z at its full range from the start
  <<: *h1_genpo
  n_timesteps: !!float 3e6
  callback:
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-Spot-v4:  # -v3 at action scale 0.3
  <<: *h1_genpo
  n_timesteps: !!float 3e6
  callback:
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-Spot-v5:  # -v4 with mjlab's tracking weights
  <<: *h1_genpo
  n_timesteps: !!float 3e6
  callback:
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Rough-Go1-v1:
  <<: *h1_genpo
  n_timesteps: !!float 3e6

sgpo_envs/Velocity-Rough-Go1-v2:  # -v1 with a trot term
  <<: *h1_genpo
  n_timesteps: !!float 3e6

sgpo_envs/Velocity-Rough-Go1-v3:  # -v2 with w_z at its full range from the start
  <<: *h1_genpo
  n_timesteps: !!float 3e6

sgpo_envs/Velocity-Rough-Go1-v4:  # -v3 with mjlab's tracking weights
  <<: *h1_genpo
  n_timesteps: !!float 3e6

sgpo_envs/Velocity-Rough-Go1-v5:  # -v4 at Playground's Go1 action scale, 0.5
  <<: *h1_genpo
  n_timesteps: !!float 3e6

sgpo_envs/Velocity-Flat-Go1-v0:  # Rough -v5 on Playground's flat floor, without the height scan
  <<: *h1_genpo
  n_timesteps: !!float 3e6
  callback:  # mirror images, as PPO's entry and Spot's -v5 GenPO have them
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-Go1-v1:  # -v0 with the trot term's clock at 2 Hz
  <<: *h1_genpo
  n_timesteps: !!float 3e6
  callback:  # mirror images, as PPO's entry and Spot's -v5 GenPO have them
    - sgpo_sb3.MirrorAugmentation

# ----- gymnasium-robotics (not in the paper): as ppo.yml's entries (Dict observations: MultiInputPolicy), with the
# flow's defaults (5 steps, mixing 0.95, Mish)
FetchReachDense-v4: &robotics_genpo
  n_envs: 8
  n_timesteps: !!float 2e5
  policy: 'MultiInputPolicy'
  normalize: true
  n_steps: 128  # 50-step episodes
  batch_size: 512
  n_epochs: 5
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  desired_kl: 0.01
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.0
  vf_coef: 1.0
  max_grad_norm: 1.0
  compress_coef: 0.01
  compress_norm: 'l2'
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), time_net_arch=[256, 256], time_embed_dim=32, flow_steps=5, mixing=0.95, latent_std=0.5)"

FetchPushDense-v4:
  <<: *robotics_genpo
  n_timesteps: !!float 1e6

PointMaze_UMazeDense-v3:
  <<: *robotics_genpo
  n_timesteps: !!float 5e5
  n_steps: 256
  gamma: 0.99

AdroitHandDoor-v1:
  <<: *robotics_genpo
  policy: 'MlpPolicy'
  n_timesteps: !!float 1e6
  n_steps: 256
  gamma: 0.99

FrankaKitchen-v1:  # nested-Dict goals flattened to one Box, as in ppo.yml
  <<: *robotics_genpo
  policy: 'MlpPolicy'
  env_wrapper:
    - gymnasium.wrappers.FlattenObservation
  n_timesteps: !!float 1e6
  n_steps: 256
  gamma: 0.99

# ----- mjlab tasks (mjlab installed beside sgpo: scripts/setup.sh --mjlab): thousands of MuJoCo Warp simulations in one
# MjlabVecEnv on the run's device (--device cuda); the paper's G1 table at its scale (24-step rollouts of 4,096 envs,
# 4 mini-batches, the KL-adaptive rate it was written for).
Mjlab-Cartpole-Balance:  # mjlab's smallest task: the CPU tests and the benchmark's smoke scale
  n_envs: 256
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 24
  batch_size: 1536
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  desired_kl: 0.01
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  compress_coef: 0.01
  compress_norm: 'l2'
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.ELU, time_net_arch=[32, 32], time_embed_dim=16, flow_steps=5, mixing=0.9)"

Mjlab-Velocity-Flat-Unitree-G1: &mjlab_g1_genpo  # paper table "Agent and training hyperparameters" (G1)
  n_envs: 4096
  n_timesteps: !!float 1e8  # 1,017 iterations of 4,096 x 24 steps (paper: 20,000)
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 24
  batch_size: 24576  # 4 mini-batches
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  desired_kl: 0.01
  clip_range: 0.2
  clip_range_vf: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  compress_coef: 0.01
  compress_norm: 'l2'
  policy_kwargs: "dict(net_arch=dict(pi=[512, 256, 128], vf=[512, 256, 128]), activation_fn=nn.ELU, time_net_arch=[64, 64], time_embed_dim=32, flow_steps=5, mixing=0.95)"

Mjlab-Velocity-Rough-Unitree-G1:
  <<: *mjlab_g1_genpo

Mjlab-Velocity-Flat-Unitree-Go1:  # paper table (Go2); Go1 stands in, as in sgpo_envs/Velocity-Rough-Go1-v0
  <<: *mjlab_g1_genpo

Mjlab-Velocity-Rough-Unitree-Go1:
  <<: *mjlab_g1_genpo
