# SteerGenPO (stage 2) hyper-parameters in rl-zoo3's format, keyed by env id: stock SB3 PPO trains a
# Gaussian latent actor on sgpo_envs.LatentSteerVecEnv around the frozen GenPO run. `sgpo steer` adds
# the frozen run's model and VecNormalize statistics (base, base_normalization) to the wrapper's
# arguments and records them in the run's config.yml, so rl-zoo3's enjoy re-creates the same env.
#
# Values from the paper's "Additional hyperparameters used in SteerGenPO" table: latent actor and
# critic sizes, initial latent std (log_std_init = ln std), 3 epochs x 4 minibatches, latent
# learning rate, entropy and value coefficients, desired KL (KLAdaptiveLR callback), latent penalty
# 0.001. CPU adaptation: 8 envs x 256 steps (batch_size = 2048 / 4), budgets of 1e5 to 1e6 steps.
# The latent Box is [-3, 3]^(2d) (three prior standard deviations; the paper does not state a bound).
# The ablation text reports 0.3 as the best initial latent std; the tables use 0.01 / 0.001.
# One rule for the activation: the latent actor's is its frozen GenPO's (the paper's table says ELU; GenPO's
# default is Mish): LatentWarmStart copies the GenPO critic, and SB3's MlpExtractor has one activation for actor
# and critic, so a saved model rebuilds both with it (a test checks every entry).

Pendulum-v1:  # not in the paper; the README's default task
  n_envs: 4
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0
  n_steps: 512
  batch_size: 512  # 4 minibatches
  n_epochs: 3
  gamma: 0.9
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Mish, log_std_init=-1.2)"  # std 0.3 (ablation)
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

Ant-v5:  # table column "Ant"
  n_envs: 8
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  normalize: true
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0
  n_steps: 256
  batch_size: 512
  n_epochs: 3
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 2e-4
  clip_range: 0.2
  ent_coef: 0.003
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), activation_fn=nn.Mish, log_std_init=0.0)"  # std 1.0: see below
  # CPU adaptations, chosen in the studies latent_std and stage2_recipe (docs/results; in-sample there, held out in
  # the heldout study): initial latent std 1.0 (the prior's own scale; the table's 0.01 stays at the zero latent on
  # Hopper) and stage 2 started from the frozen GenPO (LatentWarmStart: its critic and statistics, mu = 0).
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01
    - sgpo_sb3.LatentWarmStart

Humanoid-v5:  # table column "Humanoid"
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: true
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0
  n_steps: 256
  batch_size: 512
  n_epochs: 3
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 5e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), activation_fn=nn.Mish, log_std_init=0.0)"  # std 1.0
  # the project's stage 2 (initial latent std 1.0, LatentWarmStart), as on the other MuJoCo tasks; not tuned here
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.005
    - sgpo_sb3.LatentWarmStart

HalfCheetah-v5:  # not in the paper; the Ant column
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  normalize: true
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0
  n_steps: 256
  batch_size: 512
  n_epochs: 3
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 2e-4
  clip_range: 0.2
  ent_coef: 0.003
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), activation_fn=nn.Mish, log_std_init=0.0)"  # std 1.0: see below
  # CPU adaptations, chosen in the studies latent_std and stage2_recipe (docs/results; in-sample there, held out in
  # the heldout study): initial latent std 1.0 (the prior's own scale; the table's 0.01 stays at the zero latent on
  # Hopper) and stage 2 started from the frozen GenPO (LatentWarmStart: its critic and statistics, mu = 0).
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01
    - sgpo_sb3.LatentWarmStart

Hopper-v5:  # not in the paper; the Ant column
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  normalize: true
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0
  n_steps: 256
  batch_size: 512
  n_epochs: 3
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 2e-4
  clip_range: 0.2
  ent_coef: 0.003
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), activation_fn=nn.Mish, log_std_init=0.0)"  # std 1.0: see below
  # CPU adaptations, chosen in the studies latent_std and stage2_recipe (docs/results; in-sample there, held out in
  # the heldout study): initial latent std 1.0 (the prior's own scale; the table's 0.01 stays at the zero latent on
  # Hopper) and stage 2 started from the frozen GenPO (LatentWarmStart: its critic and statistics, mu = 0).
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01
    - sgpo_sb3.LatentWarmStart

Walker2d-v5:  # not in the paper; the Ant column
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  normalize: true
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0
  n_steps: 256
  batch_size: 512
  n_epochs: 3
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 2e-4
  clip_range: 0.2
  ent_coef: 0.003
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[400, 200, 100], vf=[400, 200, 100]), activation_fn=nn.Mish, log_std_init=0.0)"  # std 1.0: see below
  # CPU adaptations, chosen in the studies latent_std and stage2_recipe (docs/results; in-sample there, held out in
  # the heldout study): initial latent std 1.0 (the prior's own scale; the table's 0.01 stays at the zero latent on
  # Hopper) and stage 2 started from the frozen GenPO (LatentWarmStart: its critic and statistics, mu = 0).
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01
    - sgpo_sb3.LatentWarmStart

sgpo_envs/Velocity-Flat-G1-v0: &g1_steergenpo  # paper table "Agent and training hyperparameters", Stage 2 (G1)
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: true
  env_kwargs:
    command_curriculum: false  # the generator ended its command curriculum at the full ranges: steer it on them
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.03  # G1's latent penalty scale
        latent_bound: 3.0
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 2e-4
  clip_range: 0.2
  ent_coef: 0.003
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[1024, 512, 256], vf=[1024, 512, 256]), activation_fn=nn.ELU, log_std_init=-2.303)"  # latent init std 0.1
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

sgpo_envs/Velocity-Flat-H1-v0: &h1_steergenpo  # table column "Unitree-H1"
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: true
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0
  n_steps: 256
  batch_size: 512
  n_epochs: 3
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 2e-4  # CPU adaptation: the paper's initial rate, fixed (no KL-adaptive callback, desired_kl 0.005
  # in the paper): with 2,048-step rollouts the stage-1 H1 runs' adaptive rate collapsed (genpo.yml, README)
  clip_range: 0.2
  ent_coef: 0.008
  vf_coef: 1.0
  max_grad_norm: 1.0
  # CPU adaptations (the recipe of the MuJoCo studies, docs/results): the latent's initial std is the prior's own
  # scale, 0.5 here (the H1 GenPO entry's latent_std; paper: 0.001, log_std_init -6.908, which leaves the latent
  # unexplored in a few million steps), and stage 2 starts from the frozen GenPO (LatentWarmStart: its critic and
  # statistics, mu = 0)
  policy_kwargs: "dict(net_arch=dict(pi=[1024, 512, 256], vf=[1024, 512, 256]), activation_fn=nn.ELU, log_std_init=-0.693)"
  callback:
    - sgpo_sb3.LatentWarmStart

sgpo_envs/Velocity-Flat-G1-Legs-v0:  # this project's G1 with the policy on the 12 leg joints (waist and arms held)
  <<: *h1_steergenpo  # H1's CPU adaptations, with which H1 learnt to walk
  env_kwargs:
    command_curriculum: false  # the generator ended its command curriculum at the full ranges: steer it on them
  # the generator trains with mirror images (genpo.yml), so the latent actor does too (the latent mirrored half by half)
  callback:
    - sgpo_sb3.LatentWarmStart
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-G1-Legs-v1:  # the legs-only G1 on Isaac Lab's G1 reward terms and H1's commands
  <<: *h1_steergenpo
  callback:
    - sgpo_sb3.LatentWarmStart
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-H1-v1:  # H1 with mjlab's noise, start poses, foot friction and pushes
  <<: *h1_steergenpo
  callback:
    - sgpo_sb3.LatentWarmStart
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-G1-Legs-v2:  # the legs-only G1 of -v1 with mjlab's noise, start poses, foot friction and pushes
  <<: *h1_steergenpo
  callback:
    - sgpo_sb3.LatentWarmStart
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Lift-Cube-Franka-v0: &franka_steergenpo  # table column "Franka Arm"
  n_envs: 8
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  normalize: true
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0
  n_steps: 256
  batch_size: 512
  n_epochs: 3
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.008
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[512, 256, 128], vf=[512, 256, 128]), activation_fn=nn.Mish, log_std_init=-4.605)"  # std 0.01
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.005

sgpo_envs/Lift-Cube-Franka-v1:  # -v0 with the arm's action scale 1.0, so clipped actions reach the cube
  <<: *franka_steergenpo

sgpo_envs/Lift-Cube-Franka-v2:  # -v1 with lifting and carrying paid only after the gripper has reached the cube
  <<: *franka_steergenpo

sgpo_envs/Lift-Cube-Franka-v3:  # -v2 with Playground's delta joint-target action (0.04 rad per step)
  <<: *franka_steergenpo

sgpo_envs/Velocity-Flat-Spot-v0:  # table column "Anymal-D" (Spot stands in for ANYmal-D)
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: true
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0
  n_steps: 256
  batch_size: 512
  n_epochs: 3
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.005
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128, 128], vf=[128, 128, 128]), activation_fn=nn.Mish, log_std_init=-4.605)"  # std 0.01
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.005

sgpo_envs/Velocity-Rough-H1-v0:  # the paper's H1 task is Isaac Lab's rough one: the flat H1 settings above
  <<: *h1_steergenpo

sgpo_envs/Velocity-Rough-Go1-v0:  # table column "Unitree-Go2" (Go1 stands in for Go2)
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: true
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0
  n_steps: 256
  batch_size: 512
  n_epochs: 3
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 2e-4
  clip_range: 0.2
  ent_coef: 0.008
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[512, 256, 128], vf=[512, 256, 128]), activation_fn=nn.Mish, log_std_init=-6.908)"  # std 0.001
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.005

# The quadrupeds on a command curriculum: stage 2 as the humanoids', on the full command ranges the generator ends on
sgpo_envs/Velocity-Flat-Spot-v1:
  <<: *h1_steergenpo
  env_kwargs:
    command_curriculum: false
  callback:
    - sgpo_sb3.LatentWarmStart
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-Spot-v2:  # -v1 with a trot term
  <<: *h1_steergenpo
  env_kwargs:
    command_curriculum: false
  callback:
    - sgpo_sb3.LatentWarmStart
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-Spot-v3:  # -v2 with w_z at its full range from the start
  <<: *h1_steergenpo
  env_kwargs:
    command_curriculum: false
  callback:
    - sgpo_sb3.LatentWarmStart
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-Spot-v4:  # -v3 at action scale 0.3
  <<: *h1_steergenpo
  env_kwargs:
    command_curriculum: false
  callback:
    - sgpo_sb3.LatentWarmStart
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-Spot-v5:  # -v4 with mjlab's tracking weights
  <<: *h1_steergenpo
  env_kwargs:
    command_curriculum: false
  callback:
    - sgpo_sb3.LatentWarmStart
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Rough-Go1-v1:
  <<: *h1_steergenpo
  env_kwargs:
    command_curriculum: false

sgpo_envs/Velocity-Rough-Go1-v2:  # -v1 with a trot term
  <<: *h1_steergenpo
  env_kwargs:
    command_curriculum: false

sgpo_envs/Velocity-Rough-Go1-v3:  # -v2 with w_z at its full range from the start
  <<: *h1_steergenpo
  env_kwargs:
    command_curriculum: false

sgpo_envs/Velocity-Rough-Go1-v4:  # -v3 with mjlab's tracking weights
  <<: *h1_steergenpo
  env_kwargs:
    command_curriculum: false

sgpo_envs/Velocity-Rough-Go1-v5:  # -v4 at Playground's Go1 action scale, 0.5
  <<: *h1_steergenpo
  env_kwargs:
    command_curriculum: false

sgpo_envs/Velocity-Flat-Go1-v0:  # Rough -v5 on Playground's flat floor, without the height scan
  <<: *h1_steergenpo
  env_kwargs:
    command_curriculum: false
  callback:
    - sgpo_sb3.LatentWarmStart
    - sgpo_sb3.MirrorAugmentation

sgpo_envs/Velocity-Flat-Go1-v1:  # -v0 with the trot term's clock at 2 Hz
  <<: *h1_steergenpo
  env_kwargs:
    command_curriculum: false
  callback:
    - sgpo_sb3.LatentWarmStart
    - sgpo_sb3.MirrorAugmentation

# ----- gymnasium-robotics (not in the paper): stage 2 over the genpo.yml entries; the MuJoCo studies' recipe
# (initial latent std = the prior's, 0.5 here; LatentWarmStart). The latent actor sees the same Dict observations.
FetchReachDense-v4: &robotics_steergenpo
  n_envs: 8
  n_timesteps: !!float 1e5
  policy: 'MultiInputPolicy'
  normalize: true
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0
  n_steps: 128
  batch_size: 512
  n_epochs: 3
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: !!float 2e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.Mish, log_std_init=-0.693)"
  callback:
    - sgpo_sb3.LatentWarmStart

FetchPushDense-v4:
  <<: *robotics_steergenpo
  n_timesteps: !!float 3e5

PointMaze_UMazeDense-v3:
  <<: *robotics_steergenpo
  n_timesteps: !!float 2e5
  n_steps: 256
  gamma: 0.99

AdroitHandDoor-v1:
  <<: *robotics_steergenpo
  policy: 'MlpPolicy'
  n_timesteps: !!float 3e5
  n_steps: 256
  gamma: 0.99

FrankaKitchen-v1:
  <<: *robotics_steergenpo
  policy: 'MlpPolicy'
  env_wrapper:
    - gymnasium.wrappers.FlattenObservation
  n_timesteps: !!float 3e5
  n_steps: 256
  gamma: 0.99

# ----- mjlab tasks (mjlab installed beside sgpo: scripts/setup.sh --mjlab): stage 2 over MjlabVecEnv; the frozen generator
# decodes on the run's device (LatentSteerVecEnv's device "auto"). The paper's G1 stage-2 table at its scale.
Mjlab-Cartpole-Balance:  # mjlab's smallest task: the CPU tests and the benchmark's smoke scale
  n_envs: 256
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: true
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0
  n_steps: 24
  batch_size: 1536
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 2e-4
  clip_range: 0.2
  ent_coef: 0.003
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.ELU, log_std_init=-2.303)"

Mjlab-Velocity-Flat-Unitree-G1: &mjlab_g1_steergenpo  # paper table "Agent and training hyperparameters", Stage 2 (G1)
  n_envs: 4096
  n_timesteps: !!float 1e8  # 1,017 iterations of 4,096 x 24 steps (paper: 10,000)
  policy: 'MlpPolicy'
  normalize: true
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.03  # G1's latent penalty scale
        latent_bound: 3.0
  n_steps: 24
  batch_size: 24576  # 4 mini-batches
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 2e-4
  clip_range: 0.2
  ent_coef: 0.003
  vf_coef: 1.0
  max_grad_norm: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[1024, 512, 256], vf=[1024, 512, 256]), activation_fn=nn.ELU, log_std_init=-2.303)"  # latent init std 0.1
  callback:
    - sgpo_sb3.KLAdaptiveLR:
        desired_kl: 0.01

Mjlab-Velocity-Rough-Unitree-G1:
  <<: *mjlab_g1_steergenpo

Mjlab-Velocity-Flat-Unitree-Go1:  # paper table (Go2): its latent penalty 0.001
  <<: *mjlab_g1_steergenpo
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0

Mjlab-Velocity-Rough-Unitree-Go1:
  <<: *mjlab_g1_steergenpo
  vec_env_wrapper:
    - sgpo_envs.LatentSteerVecEnv:
        latent_penalty: 0.001
        latent_bound: 3.0
