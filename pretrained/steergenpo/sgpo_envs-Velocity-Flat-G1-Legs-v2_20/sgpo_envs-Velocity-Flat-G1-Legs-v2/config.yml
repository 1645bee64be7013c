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
          base: ../../genpo/sgpo_envs-Velocity-Flat-G1-Legs-v2_3/sgpo_envs-Velocity-Flat-G1-Legs-v2.zip
          base_sha256: 7a39acd12eb3326d91ae1061245371bac2d930fc9a29a4385bba2c411e8abaa0
          base_normalization: ../../genpo/sgpo_envs-Velocity-Flat-G1-Legs-v2_3/sgpo_envs-Velocity-Flat-G1-Legs-v2/vecnormalize.npz
          latent_bound: 3.0
          latent_penalty: 0.001
  - - vf_coef
    - 1.0
