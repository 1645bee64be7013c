"""Benchmark tasks on MuJoCo, registered under the ``sgpo_envs/`` namespace."""

import warnings

from gymnasium.envs.registration import register

# the noise-free versions stay on purpose (their shipped controllers and results): Gymnasium's "out of date" note on
# making them is not for these tasks
warnings.filterwarnings("ignore", message=r".*sgpo_envs/.* is out of date", category=DeprecationWarning)

# Velocity tracking, 20 s at 50 Hz: env id -> robot spec name in legged_velocity.ROBOTS
LEGGED_VELOCITY_TASKS = {
    "sgpo_envs/Velocity-Flat-G1-v0": "G1",
    "sgpo_envs/Velocity-Flat-G1-Legs-v0": "G1-legs",  # the policy on the 12 leg joints, waist and arms held
    "sgpo_envs/Velocity-Flat-G1-Legs-v1": "G1-legs-isaac-lab",  # the same on Isaac Lab's G1 reward terms
    "sgpo_envs/Velocity-Flat-H1-v0": "H1",
    # mjlab's observation noise, start poses, foot friction and pushes (sgpo_envs.tasks.robots.mjlab_events)
    "sgpo_envs/Velocity-Flat-H1-v1": "H1-disturbed",
    "sgpo_envs/Velocity-Flat-G1-Legs-v2": "G1-legs-isaac-lab-disturbed",
    "sgpo_envs/Velocity-Rough-H1-v0": "H1-rough",
    "sgpo_envs/Velocity-Flat-Spot-v0": "Spot",  # stands in for the paper's ANYmal-D
    "sgpo_envs/Velocity-Rough-Go1-v0": "Go1-rough",  # stands in for the paper's Go2
    # the same on a command curriculum (sgpo_envs.tasks.robots.QUADRUPED_CURRICULUM_COMMANDS)
    "sgpo_envs/Velocity-Flat-Spot-v1": "Spot-curriculum",
    "sgpo_envs/Velocity-Rough-Go1-v1": "Go1-rough-curriculum",
    # and with a trot term (sgpo_envs.tasks.robots.QUADRUPED_GAIT)
    "sgpo_envs/Velocity-Flat-Spot-v2": "Spot-curriculum-gait",
    "sgpo_envs/Velocity-Rough-Go1-v2": "Go1-rough-curriculum-gait",
    # and with the yaw-rate command at its full range from the start (QUADRUPED_LINEAR_CURRICULUM_COMMANDS)
    "sgpo_envs/Velocity-Flat-Spot-v3": "Spot-curriculum-gait-full-yaw",
    "sgpo_envs/Velocity-Rough-Go1-v3": "Go1-rough-curriculum-gait-full-yaw",
    "sgpo_envs/Velocity-Flat-Spot-v4": "Spot-curriculum-gait-full-yaw-scale-0.3",  # MuJoCo Playground's action scale
    # and with mjlab's tracking weights (sgpo_envs.tasks.robots.MJLAB_TRACKING_WEIGHTS)
    "sgpo_envs/Velocity-Flat-Spot-v5": "Spot-curriculum-gait-full-yaw-scale-0.3-mjlab-tracking",
    "sgpo_envs/Velocity-Rough-Go1-v4": "Go1-rough-curriculum-gait-full-yaw-mjlab-tracking",
    "sgpo_envs/Velocity-Rough-Go1-v5": "Go1-rough-curriculum-gait-full-yaw-mjlab-tracking-scale-0.5",  # Playground's scale
    "sgpo_envs/Velocity-Flat-Go1-v0": "Go1-flat",  # Rough -v5 on Playground's flat floor, no height scan (mjlab's flat Go1)
    "sgpo_envs/Velocity-Flat-Go1-v1": "Go1-flat-gait-2Hz",  # the trot term's clock at 2 Hz (Spot's 1.25 Hz caps Go1's stride)
}

for env_id, robot in LEGGED_VELOCITY_TASKS.items():
    register(
        id=env_id,
        entry_point="sgpo_envs.tasks.legged_velocity:LeggedVelocityEnv",
        kwargs={"robot": robot},
        max_episode_steps=1000,
    )

# 5 s at 50 Hz, Isaac Lab's episode length; -v1 widens the arm's action scale so SB3's clipped actions reach the cube,
# -v2 pays lifting and carrying only after the gripper has reached the cube (Playground's PandaPickCube gate), -v3
# moves the arm's targets by 0.04 rad per unit of action each step (Playground's PandaPickCube action)
for version, lift_kwargs in (
    ("v0", {"action_scale": 0.5}),
    ("v1", {"action_scale": 1.0}),
    ("v2", {"action_scale": 1.0, "reach_gate": 0.012}),
    ("v3", {"action_scale": 0.04, "reach_gate": 0.012, "delta_action": True}),
):
    register(
        id=f"sgpo_envs/Lift-Cube-Franka-{version}",
        entry_point="sgpo_envs.tasks.franka_lift:FrankaLiftEnv",
        kwargs=lift_kwargs,
        max_episode_steps=250,
    )

# Tasks mjlab 1.6.0 registers (mjlab.tasks.registry.list_tasks()), registered with Gymnasium without importing
# mjlab (its import takes seconds); MjlabVecEnv takes any of mjlab's ids. Left out: the camera variants and the
# motion-tracking tasks (they need a motion dataset fetched from a registry at run time).
MJLAB_TASKS = (
    "Mjlab-Cartpole-Balance",
    "Mjlab-Cartpole-Swingup",
    "Mjlab-Lift-Cube-Yam",
    "Mjlab-Velocity-Flat-Unitree-G1",
    "Mjlab-Velocity-Flat-Unitree-Go1",
    "Mjlab-Velocity-Rough-Unitree-G1",
    "Mjlab-Velocity-Rough-Unitree-Go1",
)

# gym.make builds one simulation (MjlabEnv, with mjlab installed beside sgpo), training builds MjlabVecEnv with the
# config's n_envs; mjlab's time-out ends episodes (no TimeLimit here)
for task_id in MJLAB_TASKS:
    register(id=task_id, entry_point="sgpo_envs.mjlab_vec_env:MjlabEnv", kwargs={"task_id": task_id}, disable_env_checker=True)
