# Confirmation of the stage-2 recipe on seeds, start states and GenPO bases that no earlier study used: does the
# steered controller beat its frozen base's zero latent? Frozen (this file committed) before its first cell ran.
#
# The recipe and where it was chosen (development data only: seeds 0-2 and 100-104, whose results are known):
# - stage 2 as in `heldout` (initial latent std 1.0, LatentWarmStart, latent penalty 0.001, latent bound 3.0, 300k
#   env steps on a 1M GenPO base): in `heldout_latent_std` the paper's 0.3 did no better than 1.0 on Hopper, Walker2d
#   and Ant and about as well on HalfCheetah, so 1.0 stays;
# - new: the checkpoint is selected on validation start states (methods.steergenpo.validation: step 0 = the zero
#   latent under the warm start, and each of the ten checkpoints, 10 episodes each, reset seeds 900000..900009),
#   because in `heldout` the last checkpoint's steered return fell below the zero latent on 9 of 23 seeds, some by
#   more than 1,000; the selected controller cannot lose to its zero latent except by the validation's own noise.
# Every stage-2 cell reports both: `steer` (the last checkpoint, the paper's recipe) and `validated` (the selection).
#
# Evaluation: 30 episodes per rule, reset seeds 7000..7029 (used by no other study). Ant and Humanoid: 3 seeds each
# (a GenPO cell there costs about an hour of one core).
study: stage2_confirmation
tasks: [Hopper-v5, HalfCheetah-v5, Walker2d-v5, Ant-v5, Humanoid-v5]
seeds: [200, 201, 202, 203, 204]
task_seeds: {Ant-v5: [200, 201, 202], Humanoid-v5: [200, 201, 202]}
episodes: 30
eval_seed: 7000
methods:
  genpo: {n_timesteps: 1000000}
  steergenpo:
    n_timesteps: 300000
    settings: {latent_init_std: 1.0, warm_start: true, latent_penalty: 0.001, latent_bound: 3.0}
    validation: {episodes: 10}
