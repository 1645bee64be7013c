# The study runner end to end in about a minute: Pendulum-v1, 2 seeds, tiny budgets, all three methods.
# Not evidence of anything (budgets far too small to learn): the test of `sgpo study` runs it.
study: smoke
tasks: [Pendulum-v1]
seeds: [0, 1]
episodes: 2
eval_seed: 1000
methods:
  ppo: {n_timesteps: 4096, eval_at: [2048]}
  genpo: {n_timesteps: 2048}
  steergenpo: {n_timesteps: 2048, validation: {episodes: 2}}
