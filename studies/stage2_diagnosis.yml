# Why stage 2 fails, measured on development data (seed 0, whose results nothing else used; not evidence for any
# recipe's held-out performance). Walker2d is where the held-out stage 2 lost most to its zero latent. Stage 2 runs
# 1M env steps so that its validation table (the deterministic steered return at step 0 = the zero latent, then at
# every 100k checkpoint, on the same 10 validation start states) is the learning curve of the controller that is
# deployed, against its base, for 300k against 1M; beside it the initial latent std (the paper's 0.3 against 1.0).
# The latent penalty's effect was measured in-sample by `latent_penalty`.
study: stage2_diagnosis
tasks: [Walker2d-v5]
seeds: [0]
episodes: 30
eval_seed: 8000
methods:
  genpo: {n_timesteps: 1000000}
  steergenpo:
    n_timesteps: 1000000
    settings: {warm_start: true, latent_bound: 3.0, latent_penalty: 0.001}
    sweep: {latent_init_std: [0.3, 1.0]}
    validation: {episodes: 10}
