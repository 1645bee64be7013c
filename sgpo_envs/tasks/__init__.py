"""Benchmark tasks on MuJoCo, registered under the ``sgpo_envs/`` namespace."""

from gymnasium.envs.registration import register

register(
    id="sgpo_envs/Velocity-Flat-G1-v0",
    entry_point="sgpo_envs.tasks.legged_velocity:LeggedVelocityEnv",
    max_episode_steps=1000,  # 20 s at 50 Hz
)

register(
    id="sgpo_envs/Velocity-Flat-H1-v0",
    entry_point="sgpo_envs.tasks.legged_velocity:LeggedVelocityEnv",
    kwargs={"robot": "H1"},
    max_episode_steps=1000,
)

register(
    id="sgpo_envs/Lift-Cube-Franka-v0",
    entry_point="sgpo_envs.tasks.franka_lift:FrankaLiftEnv",
    max_episode_steps=250,  # 5 s at 50 Hz, Isaac Lab's episode length
)

register(
    id="sgpo_envs/Velocity-Flat-Spot-v0",  # stands in for the paper's ANYmal-D
    entry_point="sgpo_envs.tasks.legged_velocity:LeggedVelocityEnv",
    kwargs={"robot": "Spot"},
    max_episode_steps=1000,
)

register(
    id="sgpo_envs/Velocity-Rough-H1-v0",
    entry_point="sgpo_envs.tasks.legged_velocity:LeggedVelocityEnv",
    kwargs={"robot": "H1-rough"},
    max_episode_steps=1000,
)

register(
    id="sgpo_envs/Velocity-Rough-Go1-v0",  # stands in for the paper's Go2
    entry_point="sgpo_envs.tasks.legged_velocity:LeggedVelocityEnv",
    kwargs={"robot": "Go1-rough"},
    max_episode_steps=1000,
)
