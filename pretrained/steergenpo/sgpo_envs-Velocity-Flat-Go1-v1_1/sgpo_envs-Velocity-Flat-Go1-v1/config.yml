!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 512
  - - callback
    - - sgpo_sb3.LatentWarmStart
      - sgpo_sb3.MirrorAugmentation
  - - clip_range
    - 0.2
  - - ent_coef
    - 0.008
  - - env_kwargs
    - command_curriculum: false
  - - gae_lambda
    - 0.95
  - - gamma
    - 0.99
  - - learning_rate
    - 0.0002
  - - max_grad_norm
    - 1.0
  - - n_envs
    - 8
  - - n_epochs
    - 3
  - - n_steps
    - 256
  - - n_timesteps
    - 1000000.0
  - - normalize
    - true
  - - policy
    - MlpPolicy
  - - policy_kwargs
    - dict(net_arch=dict(pi=[1024, 512, 256], vf=[1024, 512, 256]), activation_fn=nn.ELU,
      log_std_init=-0.693)
  - - vec_env_wrapper
    - - sgpo_envs.LatentSteerVecEnv:
          base: ../../genpo/sgpo_envs-Velocity-Flat-Go1-v1_1/sgpo_envs-Velocity-Flat-Go1-v1.zip
          base_sha256: 19569baf536f9248160c1e2a74499b7d8b051f421b71b30b1d05e4a4a762e1e1
          base_normalization: ../../genpo/sgpo_envs-Velocity-Flat-Go1-v1_1/sgpo_envs-Velocity-Flat-Go1-v1/vecnormalize.npz
          latent_bound: 3.0
          latent_penalty: 0.001
  - - vf_coef
    - 1.0
