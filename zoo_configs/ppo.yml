# PPO (Gaussian) baseline in rl-zoo3's format, keyed by env id: a fair baseline for genpo.yml, with the
# same budget, envs, rollout, epochs, minibatches, learning rate, coefficients and network sizes. The
# paper's PPO column uses ELU and rsl_rl's KL-adaptive learning rate: here the KLAdaptiveLR callback
# (adapts once per iteration, since SB3 runs no callback inside PPO.train). SB3's value clipping is not
# the max form, so clip_range_vf stays off; initial action std 1 (rsl_rl's init_noise_std).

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
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.ELU, log_std_init=0.0)"
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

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
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), activation_fn=nn.ELU, log_std_init=0.0)"
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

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
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 2.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), activation_fn=nn.ELU, log_std_init=0.0)"
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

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
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), activation_fn=nn.ELU, log_std_init=0.0)"
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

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
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), activation_fn=nn.ELU, log_std_init=0.0)"
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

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
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), activation_fn=nn.ELU, log_std_init=0.0)"
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

sgpo_envs/Velocity-Flat-G1-v0: &g1_ppo  # paper table "Agent and training hyperparameters" (G1)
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
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[512, 256, 128], vf=[512, 256, 128]), activation_fn=nn.ELU, log_std_init=0.0)"
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

sgpo_envs/Velocity-Flat-H1-v0: &h1_ppo  # paper table "Isaaclab-Unitree-H1-v0"
  n_envs: 8
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  # CPU adaptation: with 2,048-step rollouts the KL-adaptive schedule (1e-3, desired_kl 0.01) collapses the rate
  # while the policy std stays near 1 and the robot falls at once; a fixed rate, a smaller initial std
  # (log_std -1 instead of 0) and no entropy bonus instead (docs/experiments.md, "Walking on H1")
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[512, 256, 128], vf=[512, 256, 128]), activation_fn=nn.ELU, log_std_init=-1.0)"
  # each rollout sample joined by its left-right mirror image: H1 trained without them turned right at a fraction of
  # its left-turn rate (docs/experiments.md, "Symmetry on H1"; pretrained/ppo/sgpo_envs-Velocity-Flat-H1-v0_2)
  callback:
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-G1-Legs-v0:  # this project's G1 with the policy on the 12 leg joints (waist and arms held)
  <<: *h1_ppo  # H1's CPU adaptations (fixed rate, smaller initial std, no entropy bonus) and mirror images

sgpo_envs/Velocity-Flat-G1-Legs-v1:  # the legs-only G1 on Isaac Lab's G1 reward terms and H1's commands
  <<: *h1_ppo

sgpo_envs/Velocity-Flat-H1-v1:  # H1 with mjlab's noise, start poses, foot friction and pushes
  <<: *h1_ppo

sgpo_envs/Velocity-Flat-G1-Legs-v2:  # the legs-only G1 of -v1 with mjlab's noise, start poses, foot friction and pushes
  <<: *h1_ppo

sgpo_envs/Lift-Cube-Franka-v0: &franka_ppo  # paper table "Isaaclab-Franka-Arm-v0"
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
  policy_kwargs: "dict(net_arch=dict(pi=[256, 128, 64], vf=[256, 128, 64]), activation_fn=nn.ELU, log_std_init=0.0)"
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

sgpo_envs/Lift-Cube-Franka-v1:  # -v0 with the arm's action scale 1.0, so clipped actions reach the cube
  <<: *franka_ppo

sgpo_envs/Lift-Cube-Franka-v2:  # -v1 with lifting and carrying paid only after the gripper has reached the cube
  <<: *franka_ppo

sgpo_envs/Lift-Cube-Franka-v3:  # -v2 with Playground's delta joint-target action (0.04 rad per step)
  <<: *franka_ppo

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
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128, 128], vf=[128, 128, 128]), activation_fn=nn.ELU, log_std_init=0.0)"
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

sgpo_envs/Velocity-Rough-H1-v0:  # the paper's H1 task is Isaac Lab's rough one: the flat H1 settings above
  <<: *h1_ppo
  callback: []  # no mirror images: the height scan observation has no mirror map (MirrorAugmentation refuses it)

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
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[512, 256, 128], vf=[512, 256, 128]), activation_fn=nn.ELU, log_std_init=0.0)"
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

# The quadrupeds on a command curriculum take the humanoids' settings (H1's CPU adaptations, mirror images): on -v0's
# settings (KL-adaptive rate from 1e-3, std 1, entropy bonus) PPO stood on both (docs/results/robots/README.md)
sgpo_envs/Velocity-Flat-Spot-v1:
  <<: *h1_ppo
  n_timesteps: !!float 3e6

sgpo_envs/Velocity-Flat-Spot-v2:  # -v1 with a trot term
  <<: *h1_ppo
  n_timesteps: !!float 3e6

sgpo_envs/Velocity-Flat-Spot-v3:  # -v2 with w_z at its full range from the start
  <<: *h1_ppo
  n_timesteps: !!float 3e6

sgpo_envs/Velocity-Flat-Spot-v4:  # -v3 at action scale 0.3
  <<: *h1_ppo
  n_timesteps: !!float 3e6

sgpo_envs/Velocity-Flat-Spot-v5:  # -v4 with mjlab's tracking weights
  <<: *h1_ppo
  n_timesteps: !!float 3e6

sgpo_envs/Velocity-Rough-Go1-v1:
  <<: *h1_ppo
  n_timesteps: !!float 3e6
  callback: []  # no mirror images: the height scan observation has no mirror map (MirrorAugmentation refuses it)

sgpo_envs/Velocity-Rough-Go1-v2:  # -v1 with a trot term
  <<: *h1_ppo
  n_timesteps: !!float 3e6
  callback: []  # no mirror images: the height scan observation has no mirror map (MirrorAugmentation refuses it)

sgpo_envs/Velocity-Rough-Go1-v3:  # -v2 with w_z at its full range from the start
  <<: *h1_ppo
  n_timesteps: !!float 3e6
  callback: []  # no mirror images: the height scan observation has no mirror map (MirrorAugmentation refuses it)

sgpo_envs/Velocity-Rough-Go1-v4:  # -v3 with mjlab's tracking weights
  <<: *h1_ppo
  n_timesteps: !!float 3e6
  callback: []  # no mirror images: the height scan observation has no mirror map (MirrorAugmentation refuses it)

sgpo_envs/Velocity-Rough-Go1-v5:  # -v4 at Playground's Go1 action scale, 0.5
  <<: *h1_ppo
  n_timesteps: !!float 3e6
  callback: []  # no mirror images: the height scan observation has no mirror map (MirrorAugmentation refuses it)

sgpo_envs/Velocity-Flat-Go1-v0:  # Rough -v5 on Playground's flat floor, without the height scan
  <<: *h1_ppo
  n_timesteps: !!float 3e6

sgpo_envs/Velocity-Flat-Go1-v1:  # -v0 with the trot term's clock at 2 Hz
  <<: *h1_ppo
  n_timesteps: !!float 3e6

# ----- gymnasium-robotics (not in the paper). Goal-conditioned tasks give Dict observations: MultiInputPolicy
# (SB3's CombinedExtractor), VecNormalize per key. Dense-reward variants: PPO-family methods learn little from the
# sparse ones within CPU budgets. GenPO and SteerGenPO use the same settings (genpo.yml, steergenpo.yml).
FetchReachDense-v4: &robotics_ppo
  n_envs: 8
  n_timesteps: !!float 2e5
  policy: 'MultiInputPolicy'
  normalize: true
  n_steps: 128  # 50-step episodes
  batch_size: 512
  n_epochs: 5
  gamma: 0.95  # short horizon of a reaching task
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.ELU, log_std_init=-0.5)"
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

FetchPushDense-v4:
  <<: *robotics_ppo
  n_timesteps: !!float 1e6

PointMaze_UMazeDense-v3:  # 300-step episodes
  <<: *robotics_ppo
  n_timesteps: !!float 5e5
  n_steps: 256
  gamma: 0.99

AdroitHandDoor-v1:  # Box observations (39), 28 joints, 200-step episodes
  <<: *robotics_ppo
  policy: 'MlpPolicy'
  n_timesteps: !!float 1e6
  n_steps: 256
  gamma: 0.99

FrankaKitchen-v1:  # the paper's manipulation side; its goals are nested Dicts (per sub-task), flattened to one Box
  <<: *robotics_ppo
  policy: 'MlpPolicy'
  env_wrapper:
    - gymnasium.wrappers.FlattenObservation
  n_timesteps: !!float 1e6
  n_steps: 256
  gamma: 0.99

# ----- mjlab tasks (mjlab installed beside sgpo: scripts/setup.sh --mjlab): thousands of MuJoCo Warp simulations in one
# MjlabVecEnv on the run's device (--device cuda). The G1 entries are the paper's G1 table at its scale (24-step
# rollouts of 4,096 envs, 4 mini-batches); mjlab's own RSL-RL settings for these tasks are the same numbers.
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
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.ELU, log_std_init=0.0)"
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

Mjlab-Velocity-Flat-Unitree-G1: &mjlab_g1_ppo  # paper table "Agent and training hyperparameters" (G1)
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
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[512, 256, 128], vf=[512, 256, 128]), activation_fn=nn.ELU, log_std_init=0.0)"
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

Mjlab-Velocity-Rough-Unitree-G1:
  <<: *mjlab_g1_ppo

Mjlab-Velocity-Flat-Unitree-Go1:  # paper table (Go2); Go1 stands in, as in sgpo_envs/Velocity-Rough-Go1-v0
  <<: *mjlab_g1_ppo

Mjlab-Velocity-Rough-Unitree-Go1:
  <<: *mjlab_g1_ppo
