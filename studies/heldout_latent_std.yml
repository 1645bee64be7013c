# Post hoc, on the held-out bases: does a smaller initial latent std change what stage 2 buys? In `heldout` the
# stage-2 actors' latent std barely moved through their 300k steps (the "final latent std" column of its report),
# so stage 2 optimised a policy as noisy as GenPO's random rule and was then deployed at its mean. This study
# steers the same frozen GenPO bases (same tasks, seeds, budgets and evaluation episodes as `heldout`; its run
# folders are shared: pass --runs-folder runs/heldout) with the paper's "moderate" 0.3 beside the held-out recipe's
# 1.0 (whose cells are `heldout`'s own, reused, not rerun). The value 0.3 was picked after seeing `heldout`'s
# steering results: this is tuning on the held-out bases, not held-out evidence for it.
study: heldout_latent_std
tasks: [Hopper-v5, HalfCheetah-v5, Walker2d-v5, Ant-v5]
seeds: [100, 101, 102, 103, 104]
episodes: 10
eval_seed: 5000
methods:
  genpo: {n_timesteps: 1000000}
  steergenpo:
    n_timesteps: 300000
    settings: {warm_start: true, latent_penalty: 0.001, latent_bound: 3.0}
    sweep: {latent_init_std: [0.3, 1.0]}
