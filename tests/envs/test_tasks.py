"""Benchmark tasks: env checkers, reproducibility, stability, reward terms against their formulas."""

import copy
import math
import os
import subprocess
import sys
from dataclasses import replace
from types import SimpleNamespace

import gymnasium as gym
import mujoco
import numpy as np
import pytest
import torch as th
from conftest import load_script
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.evaluation import evaluate_policy

import sgpo_envs  # noqa: F401
from sgpo_envs import DefaultPosePolicy
from sgpo_envs.tasks import rewards
from sgpo_envs.tasks.commands import COMMAND_KINDS, CommandCurriculum, VelocityCommands, wrap_angle
from sgpo_envs.tasks.franka_lift import LIFT_REWARD_COEFFICIENTS, MINIMAL_HEIGHT, FrankaLiftEnv
from sgpo_envs.tasks.legged_velocity import LeggedVelocityEnv, _contiguous
from sgpo_envs.tasks.rewards import RewardTerm
from sgpo_envs.tasks.robots import (
    G1_COMMANDS,
    G1_REWARDS,
    HUMANOID_COMMANDS,
    ISAAC_LAB_G1_REWARDS,
    ISAAC_LAB_H1_REWARDS,
    ISAAC_LAB_QUADRUPED_REWARDS,
    QUADRUPED_GAIT,
    g1_legs_flat_spec,
    h1_flat_spec,
)
from sgpo_envs.tasks.terrain import HeightScanner, RoughTerrain, add_height_field
from sgpo_sb3.zoo.velocity import track_command

G1 = "sgpo_envs/Velocity-Flat-G1-v0"
G1_LEGS_ISAAC_LAB = "sgpo_envs/Velocity-Flat-G1-Legs-v1"
H1 = "sgpo_envs/Velocity-Flat-H1-v0"
SPOT = "sgpo_envs/Velocity-Flat-Spot-v0"
H1_ROUGH = "sgpo_envs/Velocity-Rough-H1-v0"
GO1_ROUGH = "sgpo_envs/Velocity-Rough-Go1-v0"
SPOT_CURRICULUM = "sgpo_envs/Velocity-Flat-Spot-v1"
GO1_ROUGH_CURRICULUM = "sgpo_envs/Velocity-Rough-Go1-v1"
SPOT_GAIT = "sgpo_envs/Velocity-Flat-Spot-v2"
GO1_ROUGH_GAIT = "sgpo_envs/Velocity-Rough-Go1-v2"
SPOT_FULL_YAW = "sgpo_envs/Velocity-Flat-Spot-v3"
GO1_ROUGH_FULL_YAW = "sgpo_envs/Velocity-Rough-Go1-v3"
SPOT_WIDE_ACTION = "sgpo_envs/Velocity-Flat-Spot-v4"
SPOT_MJLAB_TRACKING = "sgpo_envs/Velocity-Flat-Spot-v5"
GO1_ROUGH_MJLAB_TRACKING = "sgpo_envs/Velocity-Rough-Go1-v4"
GO1_ROUGH_WIDE_ACTION = "sgpo_envs/Velocity-Rough-Go1-v5"
GO1_FLAT = "sgpo_envs/Velocity-Flat-Go1-v0"
GO1_FLAT_FAST_GAIT = "sgpo_envs/Velocity-Flat-Go1-v1"
LIFT = "sgpo_envs/Lift-Cube-Franka-v0"
LIFT_V1 = "sgpo_envs/Lift-Cube-Franka-v1"
LIFT_V2 = "sgpo_envs/Lift-Cube-Franka-v2"
LIFT_V3 = "sgpo_envs/Lift-Cube-Franka-v3"
QUADRUPED_VERSIONS = [
    SPOT_CURRICULUM,
    GO1_ROUGH_CURRICULUM,
    SPOT_GAIT,
    GO1_ROUGH_GAIT,
    SPOT_FULL_YAW,
    GO1_ROUGH_FULL_YAW,
    SPOT_WIDE_ACTION,
    SPOT_MJLAB_TRACKING,
    GO1_ROUGH_MJLAB_TRACKING,
    GO1_ROUGH_WIDE_ACTION,
    GO1_FLAT,
    GO1_FLAT_FAST_GAIT,
]
TASKS = [G1, H1, SPOT, H1_ROUGH, GO1_ROUGH, *QUADRUPED_VERSIONS, LIFT, LIFT_V1, LIFT_V2, LIFT_V3]


@pytest.mark.parametrize("env_id", TASKS)
def test_env_checkers(env_id):
    gym_check_env(gym.make(env_id).unwrapped, skip_render_check=True)
    sb3_check_env(gym.make(env_id), warn=False)


@pytest.mark.parametrize(
    "env_id,obs_dim,n_joints,height",
    [
        (G1, 103, 29, 0.7),
        (G1_LEGS_ISAAC_LAB, 52, 12, 0.7),
        (H1, 73, 19, 0.9),
        (H1_ROUGH, 260, 19, 0.9),
        (SPOT, 56, 12, 0.4),
        (GO1_ROUGH, 243, 12, 0.2),
        (GO1_FLAT, 56, 12, 0.2),
    ],
)
def test_default_pose_policy_stands_a_full_episode(env_id, obs_dim, n_joints, height):
    """The default-pose policy stands for the whole 20 s episode with zero command (on H1 and Spot it is a = 0)."""
    env = gym.make(env_id, resample_commands=False)
    assert env.observation_space.shape == (obs_dim,) and env.action_space.shape == (n_joints,)
    policy = DefaultPosePolicy(env)
    obs, _ = env.reset(seed=0, options={"command": (0.0, 0.0, 0.0)})
    for step in range(1000):
        action, _ = policy.predict(obs)
        if env_id in (H1, H1_ROUGH, SPOT):
            assert not action.any()  # the model's own gains hold the pose
        obs, _, terminated, truncated, info = env.step(action)
        assert not terminated, f"fell at step {step}"
    assert truncated and info["base_position"][2] > height


def test_default_pose_policy_feedback_and_errors():
    env = gym.make(G1, resample_commands=False)
    policy = DefaultPosePolicy(env)
    obs, _ = env.reset(seed=0, options={"command": (0.0, 0.0, 0.0)})
    for step in range(100):  # noqa: B007  (G1's published gains alone, a = 0, tip it over its toes)
        obs, _, terminated, _, _ = env.step(np.zeros(29))
        if terminated:
            break
    assert terminated and step < 100
    names = [env.unwrapped.model.joint(j).name for j in env.unwrapped.model.actuator_trnid[:, 0]]
    batch = np.stack([obs, obs])
    actions, state = policy.predict(batch)
    assert actions.shape == (2, 29) and actions.dtype == np.float32 and state is None
    expected = np.clip(-policy.gains * obs[env.unwrapped.observation_slices["joint_pos"]], -2.0, 2.0)
    np.testing.assert_allclose(actions[1], expected, rtol=1e-6)
    assert policy.gains[names.index("left_ankle_pitch_joint")] == 20.0 and policy.gains[names.index("left_elbow_joint")] == 0.0
    with pytest.raises(ValueError, match="observation must have shape"):
        policy.predict(obs[:50])
    with pytest.raises(ValueError, match="NaN or inf"):
        policy.predict(np.full_like(obs, np.nan))
    assert not DefaultPosePolicy(env, gains={}).predict(obs)[0].any()  # K = 0: a = 0
    with pytest.raises(TypeError, match="legged velocity task"):
        DefaultPosePolicy(gym.make(LIFT))
    # SB3's evaluation loop takes it as a model
    h1 = gym.make(H1, max_episode_steps=50)
    mean_return, _ = evaluate_policy(DefaultPosePolicy(h1), h1, n_eval_episodes=1)
    assert np.isfinite(mean_return)


def test_spot_uses_isaac_lab_velocity_terms_and_air_time():
    env = gym.make(SPOT).unwrapped
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(12))
    assert set(info["reward_terms"]) == set(ISAAC_LAB_QUADRUPED_REWARDS)
    landing = [0.0, 0.7, 0.0, 0.2]
    assert rewards.feet_air_time(
        state(landing_air_time=landing, command=np.array([0.5, 0.0, 0.0])), threshold=0.5
    ) == pytest.approx(0.2 - 0.3)
    assert rewards.feet_air_time(state(landing_air_time=landing, command=np.array([0.05, 0.0, 0.5])), threshold=0.5) == 0.0
    env.last_contacts = [False] * 4  # all feet were in the air for 0.3 s; those in contact now have landed
    env.air_time, env.contact_time = [0.3] * 4, [0.1] * 4
    contacts = np.array(env._foot_contacts())
    assert contacts.any()
    env._update_air_time(env._foot_contacts())
    np.testing.assert_allclose(env.landing_air_time, np.where(contacts, 0.3 + env.dt, 0.0))
    np.testing.assert_allclose(env.air_time, np.where(contacts, 0.0, 0.3 + env.dt))
    np.testing.assert_allclose(env.contact_time, np.where(contacts, 0.1 + env.dt, 0.0))


def test_specs_that_the_task_cannot_serve_are_rejected():
    with pytest.raises(ValueError, match="names joint group 'ankle'"):  # a typo in a term's group
        LeggedVelocityEnv(
            robot=replace(
                h1_flat_spec(), rewards={"dof_pos_limits_ankles": RewardTerm(rewards.dof_pos_limits, -1.0, {"group": "ankle"})}
            )
        )
    with pytest.raises(ValueError, match="H1: the scene has no camera 'overhead' to render through"):
        LeggedVelocityEnv(robot=replace(h1_flat_spec(), tracking_camera="overhead"))
    with pytest.raises(ValueError, match="feet_air_time_biped: parameters"):  # a parameter the term does not take
        RewardTerm(rewards.feet_air_time_biped, 1.0, {"treshold": 0.4})
    with pytest.raises(ValueError, match="feet_clearance: parameters"):  # one it needs, missing
        RewardTerm(rewards.feet_clearance, 1.0, {"target": 0.1})
    with pytest.raises(ValueError, match="weight must be finite"):
        RewardTerm(rewards.alive, float("nan"))
    assert _contiguous(np.array([7, 8, 9]), "qpos") == slice(7, 10)
    with pytest.raises(ValueError, match="contiguous and in actuator order in qvel"):
        _contiguous(np.array([6, 8, 7]), "qvel")


def test_h1_uses_isaac_lab_h1_terms():
    env = gym.make(H1, resample_commands=False).unwrapped
    env.reset(seed=0, options={"command": (0.5, 0.0, 0.0)})
    _, _, _, _, info = env.step(np.zeros(19))
    assert set(info["reward_terms"]) == set(ISAAC_LAB_H1_REWARDS)
    with pytest.raises(ValueError, match="outside the ranges"):
        env.set_command(0.5, 0.1, 0.0)  # Isaac Lab's H1 commands have v_y = 0
    # joint groups by name: hip yaw/roll (not pitch), ankles, torso
    names = [env.model.joint(j).name for j in env.model.actuator_trnid[:, 0]]
    assert sorted(names[i] for i in env.joint_groups["hips"]) == sorted(n for n in names if "hip_yaw" in n or "hip_roll" in n)
    assert [names[i] for i in env.joint_groups["torso"]] == ["torso"]
    q = env.data.qpos[env.qpos_index].copy()
    q[env.joint_groups["hips"][0]] += 0.3
    env.data.qpos[env.qpos_index] = q
    raw = env.reward_terms(np.zeros(19))
    assert raw["joint_deviation_hips"] == pytest.approx(np.abs(q - env.default_joint_pos)[env.joint_groups["hips"]].sum())
    assert env.reward_terms(np.zeros(19), terminated=True)["termination"] == 1.0 and raw["termination"] == 0.0
    ankle = env.joint_groups["ankles"][0]
    q[ankle] = env.joint_upper[ankle] + 0.1  # past the limit: only the ankle group's limit term sees it
    env.data.qpos[env.qpos_index] = q
    assert env.reward_terms(np.zeros(19))["dof_pos_limits_ankles"] == pytest.approx(0.1)
    # the heading-frame velocity ignores the base's yaw: turn the base by 90 degrees and move along world +y
    qpos, qvel = env.data.qpos.copy(), np.zeros(env.model.nv)
    qpos[3:7] = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]
    qvel[1], qvel[5] = 0.5, 0.3  # world +y; body-frame yaw rate (upright: the world one)
    env.set_state(qpos, qvel)
    np.testing.assert_allclose(env._yaw_frame_velocity_xy(), [0.5, 0.0], atol=1e-9)
    assert env._world_yaw_rate() == pytest.approx(0.3)
    assert env.reward_terms(np.zeros(19))["track_lin_vel_xy_yaw_frame"] == pytest.approx(1.0)


def test_legs_only_g1_on_isaac_lab_terms():
    """Velocity-Flat-G1-Legs-v1: the legs-only G1 (12 actuated joints, the rest held) on Isaac Lab's G1 terms, with
    H1's commands (v_y = 0) and no command curriculum; its hip and ankle groups name those joints."""
    env = gym.make(G1_LEGS_ISAAC_LAB, resample_commands=False).unwrapped
    assert env.action_space.shape == (12,) and env.curriculum_state() is None
    env.reset(seed=0, options={"command": (0.5, 0.0, 0.8)})
    _, _, _, _, info = env.step(np.zeros(12))
    assert set(info["reward_terms"]) == set(ISAAC_LAB_G1_REWARDS)
    with pytest.raises(ValueError, match="outside the ranges"):
        env.set_command(0.5, 0.1, 0.0)
    names = [env.model.joint(j).name for j in env.model.actuator_trnid[:12, 0]]
    assert sorted(names[i] for i in env.joint_groups["hips"]) == sorted(n for n in names if "hip_yaw" in n or "hip_roll" in n)
    assert sorted(names[i] for i in env.joint_groups["ankles"]) == sorted(n for n in names if "ankle" in n)
    assert len(env.joint_groups["ankles"]) == 4
    # Isaac Lab's leg gains in place of the scene's: kp on the actuator, kd as the joint's damping
    kp = dict(zip(names, env.model.actuator_gainprm[:12, 0]))
    damping = dict(zip(names, env.model.dof_damping[env.model.jnt_dofadr[env.model.actuator_trnid[:12, 0]]]))
    assert kp["left_hip_pitch_joint"] == 200.0 and kp["right_ankle_roll_joint"] == 20.0 and damping["left_knee_joint"] == 5.0
    np.testing.assert_array_equal(env.model.actuator_biasprm[:12, 1], -env.model.actuator_gainprm[:12, 0])
    assert env.model.actuator_gainprm[12, 0] == 75.0  # the held waist keeps the scene's gain


def test_g1_layout_and_conventions():
    env = gym.make(G1)
    assert env.observation_space.shape == (103,) and env.action_space.shape == (29,)
    unwrapped = env.unwrapped
    assert unwrapped.frame_skip == 5 and math.isclose(unwrapped.dt, 0.02)
    assert isinstance(unwrapped.model, mujoco.MjModel) and isinstance(unwrapped.data, mujoco.MjData)
    assert env.spec.max_episode_steps == 1000  # 20 s
    env.reset(seed=0)
    assert set(unwrapped.reward_terms(np.zeros(29))) == set(G1_REWARDS)  # every weighted term is computed


@pytest.mark.parametrize("env_id", TASKS)
def test_seeded_resets_are_reproducible(env_id):
    runs = []
    for _ in range(2):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=5)
        env.action_space.seed(5)
        trajectory = [obs]
        for _ in range(30):
            obs, *_ = env.step(env.action_space.sample())
            trajectory.append(obs)
        runs.append(np.array(trajectory))
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize("env_id", TASKS)
def test_long_random_rollout_stays_finite_and_falls(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    env.action_space.seed(0)
    falls = 0
    for _ in range(1500):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        assert not info.get("simulation_diverged", False)
        assert math.isclose(reward, sum(info["reward_terms"].values()), rel_tol=1e-9, abs_tol=1e-12)
        if terminated or truncated:
            falls += int(terminated)
            env.reset()
    if env_id not in (LIFT, LIFT_V1, LIFT_V2, LIFT_V3):  # the arm has no fall; the cube rarely leaves the table
        assert falls > 0  # a random policy falls


def test_g1_commands_and_info():
    env = gym.make(G1, resample_commands=False).unwrapped
    env.reset(seed=0, options={"command": (0.5, 0.0, 0.2)})
    np.testing.assert_allclose(env.command, [0.5, 0.0, 0.2])
    for _ in range(10):
        _, _, _, _, info = env.step(np.zeros(29))
    np.testing.assert_allclose(info["command"], [0.5, 0.0, 0.2])
    assert info["base_position"].shape == (3,) and np.isfinite(info["base_yaw"])
    assert set(info["reward_terms"]) == set(G1_REWARDS)
    env.elapsed = 100.0  # well past the resampling period: held commands stay
    env.step(np.zeros(29))
    np.testing.assert_allclose(env.command, [0.5, 0.0, 0.2])
    with pytest.raises(ValueError, match="outside the ranges"):
        env.set_command(3.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(12))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.full(29, np.nan))
    with pytest.raises(ValueError, match="unknown robot"):
        LeggedVelocityEnv(robot="Atlas")


def test_g1_tracking_reward_rises_when_base_moves_with_command():
    env = LeggedVelocityEnv(resample_commands=False)
    env.reset(seed=0)
    env.set_command(0.8, 0.0, 0.0)
    qvel = np.zeros(env.model.nv)
    terms = {}
    for label, velocity in (("with", 0.8), ("against", -0.8), ("still", 0.0)):
        qvel[0] = velocity  # free joint: world-frame linear velocity; the base faces +x after reset
        env.set_state(env.data.qpos.copy(), qvel)
        terms[label] = env.reward_terms(np.zeros(29))["track_lin_vel_xy"]
    assert terms["with"] > 0.9 > terms["still"] > terms["against"]


def state(**fields) -> SimpleNamespace:
    """A stand-in for one step's StepState holding just the fields a term reads."""
    return SimpleNamespace(**fields)


def test_reward_terms_match_their_formulas():
    moving = np.array([1.0, 0.0, 1.0])
    assert rewards.track_lin_vel_xy(state(command=moving, velocity=[0.5, 0.5, 9.0]), sigma=0.5) == pytest.approx(
        math.exp(-0.5 / 0.25)
    )
    assert rewards.track_lin_vel_xy_yaw_frame(
        state(command=moving, yaw_frame_velocity=(0.5, 0.5)), sigma=1.0
    ) == pytest.approx(math.exp(-0.5))
    assert rewards.track_ang_vel_z(state(command=moving, gyro=[9.0, 9.0, 0.0]), sigma=0.5) == pytest.approx(math.exp(-4.0))
    assert rewards.track_ang_vel_z_world(state(command=moving, world_yaw_rate=0.5), sigma=0.5) == pytest.approx(math.exp(-1.0))
    assert rewards.termination(state(terminated=True)) == 1.0 and rewards.alive(state()) == 1.0
    assert rewards.base_linear_velocity(state(velocity=[9.0, 9.0, 2.0])) == 4.0
    assert rewards.base_angular_velocity(state(gyro=[3.0, 4.0, 9.0])) == 25.0
    assert rewards.action_rate(state(action=np.array([1.0, 2.0]), last_action=np.array([0.0, 4.0]))) == 5.0
    assert rewards.joint_vel(state(joint_velocity=np.array([3.0, 4.0]))) == 25.0
    assert rewards.flat_orientation(state(rotation=[9.0] * 6 + [0.3, 0.4, 9.0])) == pytest.approx(0.25)
    groups = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])  # joint 2 in both groups
    np.testing.assert_allclose(
        rewards.l1_deviation(np.array([1.0, -2.0, 0.25]), np.array([0.5, 0.0, 0.0]), groups), [0.75, 2.25]
    )
    violation = rewards.dof_pos_limit_violation(
        np.array([1.5, -2.0, 0.0]), np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    )
    np.testing.assert_allclose(violation, [0.5, 1.0, 0.0])
    limits = state(limit_violation=violation, group_limit_violation={"ankles": 0.5})
    assert rewards.dof_pos_limits(limits) == 1.5 and rewards.dof_pos_limits(limits, group="ankles") == 0.5
    assert rewards.joint_deviation(state(group_deviation={"arms": 0.75}), group="arms") == 0.75
    assert rewards.energy(state(actuator_force=np.array([2.0, -3.0]), joint_velocity=np.array([-1.0, 0.5]))) == 3.5
    assert rewards.base_height(state(base_height=0.7), target=0.78) == pytest.approx(0.0064)
    np.testing.assert_allclose(rewards.gait_phases(0.8, np.array([0.0, 0.5])), [0.8, 0.3])
    # stance when phi < 0.55: foot 0 in swing (0.8), foot 1 in stance (0.3)
    phases, walk = [0.8, 0.3], np.array([0.5, 0.0, 0.0])
    assert rewards.gait(state(contacts=[False, True], foot_phases=phases, command=walk), stance_fraction=0.55) == 2.0
    assert rewards.gait(state(contacts=[True, True], foot_phases=phases, command=walk), stance_fraction=0.55) == 1.0
    assert (
        rewards.gait(state(contacts=[False, True], foot_phases=phases, command=walk * 0.1), stance_fraction=0.55) == 0.0
    )  # no command
    speed = rewards.planar_speed(np.array([[0.3, 0.4], [1.0, 0.0]]))
    np.testing.assert_allclose(speed, [0.5, 1.0])
    assert rewards.feet_slide(state(contacts=[True, False], foot_speed=speed)) == pytest.approx(0.5)
    expected = math.exp(-((0.05 - 0.1) ** 2 * math.tanh(1.0) + (0.1 - 0.1) ** 2 * math.tanh(2.0)) / 0.05)
    assert rewards.feet_clearance(state(foot_height=[0.05, 0.1], foot_speed=speed), target=0.1, scale=0.05) == pytest.approx(
        expected
    )
    assert (
        rewards.feet_clearance(state(foot_height=[0.0, 0.0], foot_speed=[0.0, 0.0]), target=0.1, scale=0.05) == 1.0
    )  # still feet: full
    assert rewards.undesired_contacts(state(undesired_contact_forces=np.array([0.5, 1.5, 20.0])), threshold=1.0) == 2.0

    # biped air time: single stance only, the smaller in-mode time, capped at the threshold
    def biped(contact_time, air_time, contacts, command=walk, threshold=0.4):
        return rewards.feet_air_time_biped(
            state(contact_time=contact_time, air_time=air_time, contacts=contacts, command=command), threshold=threshold
        )

    assert biped([0.3, 0.0], [0.0, 0.2], [1, 0]) == pytest.approx(0.2)
    assert biped([0.9, 0.0], [0.0, 0.7], [1, 0], threshold=0.6) == 0.6
    assert biped([0.3, 0.3], [0.0, 0.0], [1, 1]) == 0.0
    assert biped([0.3, 0.0], [0.0, 0.2], [1, 0], command=walk * 0.1) == 0.0
    turn_in_place = np.array([0.0, 0.0, 0.8])
    assert biped([0.3, 0.0], [0.0, 0.2], [1, 0], command=turn_in_place) == 0.0  # Isaac Lab's gate: v_xy only
    turning = rewards.feet_air_time_biped(
        state(contact_time=[0.3, 0.0], air_time=[0.0, 0.2], contacts=[1, 0], command=turn_in_place), 0.4, True
    )
    assert turning == pytest.approx(0.2)


def test_g1_weighted_terms_use_paper_coefficients_and_dt():
    env = LeggedVelocityEnv(resample_commands=False)
    env.reset(seed=1)
    action = np.full(29, 0.1)
    _, _reward, _, _, info = env.step(action)
    raw = env.reward_terms(action)  # same state; action_rate now compares with the stored action
    for name in ("track_lin_vel_xy", "alive", "flat_orientation", "base_height", "energy"):
        assert info["reward_terms"][name] == pytest.approx(G1_REWARDS[name].weight * raw[name] * 0.02)
    assert info["reward_terms"]["action_rate"] == pytest.approx(-0.01 * 0.29 * 0.02)


def test_lift_layout_and_terms():
    env = gym.make(LIFT)
    assert env.observation_space.shape == (32,) and env.action_space.shape == (8,)
    assert env.spec.max_episode_steps == 250 and math.isclose(env.unwrapped.dt, 0.02)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(8))
    assert set(info["reward_terms"]) == set(LIFT_REWARD_COEFFICIENTS)


def test_lift_rewards_respond_to_the_cube():
    """Reaching rises as the gripper nears the cube; lifting and goal tracking switch on above 1.5 cm."""
    env = FrankaLiftEnv()
    env.reset(seed=0)
    qpos = env.data.qpos.copy()
    cube = env.cube_qpos
    action = np.zeros(8)

    def terms_with_cube_at(position):
        qpos[cube : cube + 3] = position
        env.set_state(qpos, np.zeros(env.model.nv))
        return env.reward_terms(action)

    gripper = env.data.site_xpos[env.gripper_site].copy()
    near, far = terms_with_cube_at(gripper + np.array([0.0, 0.0, -0.02])), terms_with_cube_at([0.5, 0.2, 0.03])
    assert near["reaching_object"] > 0.7 > far["reaching_object"]
    assert far["lifting_object"] == 0.0 and far["object_goal_tracking"] == 0.0
    at_goal = terms_with_cube_at(env.target)
    assert at_goal["lifting_object"] == 1.0 and at_goal["object_goal_tracking_fine_grained"] > 0.99
    just_above = terms_with_cube_at([0.5, 0.0, MINIMAL_HEIGHT + 0.001])
    assert just_above["lifting_object"] == 1.0


def test_manipulation_reward_formulas():
    assert rewards.reaching(0.1, 0.1) == pytest.approx(1 - math.tanh(1.0))
    assert rewards.lifted(0.05, 0.04) == 1.0 and rewards.lifted(0.03, 0.04) == 0.0
    assert rewards.goal_tracking(0.05, 0.3, std=0.3, minimal_height=0.04) == pytest.approx(1 - math.tanh(1.0))
    assert rewards.goal_tracking(0.03, 0.0, std=0.3, minimal_height=0.04) == 0.0


def test_height_scan_matches_mujoco_ray_casts():
    """The scanner's heights equal MuJoCo's own ray casts on a generated and on a shipped height field."""
    for env_id in (H1_ROUGH, GO1_ROUGH):
        env = gym.make(env_id).unwrapped
        env.reset(seed=0)
        model, data = env.model, env.data
        floor = model.geom("floor").id
        group = np.zeros(6, np.uint8)
        group[model.geom_group[floor]] = 1
        half = model.hfield_size[0][:2]
        points = np.random.default_rng(0).uniform(-half + 0.05, half - 0.05, size=(500, 2))
        geom = np.zeros(1, np.int32)
        ray = [
            10.0 - mujoco.mj_ray(model, data, np.array([x, y, 10.0]), np.array([0.0, 0.0, -1.0]), group, 1, -1, geom)
            for x, y in points
        ]
        np.testing.assert_allclose(env.scanner.height_at(points), ray, atol=1e-9)
        np.testing.assert_allclose([env.scanner.height_under(x, y) for x, y in points[:50]], ray[:50], atol=1e-9)
        assert np.ptp(ray) > 0.03  # the ground is rough


def test_rough_terrain_and_scan_layout():
    terrain = RoughTerrain(size=4.0, noise_range=(0.02, 0.10), noise_step=0.02, flat_half_size=0.5, seed=3)
    heights = terrain.heights()
    assert heights.shape == (41, 41)
    np.testing.assert_array_equal(
        heights, RoughTerrain(size=4.0, noise_range=(0.02, 0.10), noise_step=0.02, flat_half_size=0.5, seed=3).heights()
    )
    assert heights.min() >= 0.02 - 1e-12 and heights.max() <= 0.10 + 1e-12
    assert np.all(heights[15:26, 15:26] == 0.02)  # the flat start
    env = gym.make(H1_ROUGH).unwrapped
    env.reset(seed=0)
    scanner = env.scanner
    assert scanner.n_points == 17 * 11  # Isaac Lab's 1.6 m x 1.0 m grid every 0.1 m
    points = scanner.points(np.array([1.0, 2.0, 0.9]), math.pi / 2)  # facing +y: the grid's length lies along y
    np.testing.assert_allclose(np.ptp(points, axis=0), [1.0, 1.6], atol=1e-9)
    base = env.data.xpos[env.base_id]
    obs = env._get_obs()
    expected = np.clip(base[2] - scanner.height_at(scanner.points(base, env._base_yaw())) - 0.5, -1.0, 1.0)
    np.testing.assert_allclose(obs[-187:], expected, rtol=1e-6)
    spec = mujoco.MjSpec.from_file(str(env.robot.scene))
    spec.geom("floor").type = mujoco.mjtGeom.mjGEOM_BOX
    spec.geom("floor").size = [5.0, 5.0, 0.1]
    with pytest.raises(ValueError, match="plane or a height field"):
        HeightScanner(spec.compile())


def test_rough_episode_truncates_when_the_base_leaves_the_terrain():
    env = gym.make(GO1_ROUGH).unwrapped
    env.reset(seed=0)
    qpos = env.data.qpos.copy()
    qpos[0] = 10.5  # the shipped height field spans +/-10 m
    env.set_state(qpos, np.zeros(env.model.nv))
    _, _, terminated, truncated, info = env.step(np.zeros(12))
    assert info["out_of_terrain"] and truncated and not terminated
    assert not env.scanner.contains(np.array([10.5, 0.0])) and env.scanner.contains(np.array([9.0, -9.0]))


def test_add_height_field_keeps_floor_sensors():
    spec = mujoco.MjSpec.from_file(str(gym.make(H1).unwrapped.robot.scene))
    add_height_field(spec, RoughTerrain(size=2.0, flat_half_size=0.2))
    model = spec.compile()
    assert model.geom("floor").type[0] == mujoco.mjtGeom.mjGEOM_HFIELD and model.nhfield == 1
    assert model.sensor("left_foot1_floor_found").objid[0] >= 0


def test_track_command_measures_the_base_velocity():
    """The default pose stands still (H1): no falls, full episodes, base velocity ~0 under a forward command."""
    results = track_command(lambda obs: np.zeros(19), H1, (0.5, 0.0, 0.0), episodes=1, seed=0)
    assert results["falls"] == 0 and results["length_mean"] == 1000
    assert abs(results["forward_velocity"]) < 0.02 and abs(results["yaw_rate"]) < 0.02


@pytest.mark.e2e
def test_rgb_array_renders_headless_with_egl():
    """render_mode="rgb_array" gives frames with no display (MUJOCO_GL=egl), for every task."""
    script = """
import gymnasium as gym, numpy as np, sgpo_envs
for env_id in sorted(k for k in gym.registry if k.startswith("sgpo_envs/")):
    env = gym.make(env_id, render_mode="rgb_array", width=96, height=64)
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape))
    frame = env.render()
    env.close()
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8 and frame.std() > 1.0, env_id
    print(env_id)
"""
    environment = {**os.environ, "MUJOCO_GL": "egl", "DISPLAY": ""}
    done = subprocess.run([sys.executable, "-c", script], env=environment, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert set(done.stdout.split()) == {env_id for env_id in gym.registry if env_id.startswith("sgpo_envs/")}


def test_bench_tasks_raw_loop_replays_the_env_rollout():
    """The raw rate of benchmarks/bench_tasks.py must integrate the env's own trajectory (resets included),
    or its ratio would compare the env with other physics."""
    bench = load_script("benchmarks/bench_tasks.py")
    rollout = bench.Rollout(H1_ROUGH, 300, seed=0)
    assert rollout.resets  # random actions fall, so the replay has resets to reproduce
    raw = gym.make(H1_ROUGH).unwrapped
    mujoco.mj_setState(raw.model, raw.data, rollout.states[0], bench.INTEGRATION_STATE)
    mujoco.mj_forward(raw.model, raw.data)
    rollout.replay(raw.model, raw.data, range(299))
    state = np.empty_like(rollout.states[0])
    mujoco.mj_getState(raw.model, raw.data, state, bench.INTEGRATION_STATE)
    np.testing.assert_array_equal(state, rollout.states[299])


def test_a_uniform_command_generator_draws_what_uniform_draws():
    env = gym.make(SPOT).unwrapped  # Spot's generator: uniform commands every 10 s, no other kinds
    env.reset(seed=3)
    generator = copy.deepcopy(env.np_random)
    for _ in range(3):
        env._sample_command()
        np.testing.assert_array_equal(env.command, generator.uniform(env.command_low, env.command_high))
        assert env.command_hold_s == 10.0 and env.heading_target is None


@pytest.mark.parametrize("curriculum_id, base_id", [(SPOT_CURRICULUM, SPOT), (GO1_ROUGH_CURRICULUM, GO1_ROUGH)])
def test_a_quadruped_curriculum_task_changes_only_its_commands(curriculum_id, base_id):
    task, base = gym.make(curriculum_id).unwrapped, gym.make(base_id).unwrapped
    assert replace(task.robot, name=base.robot.name, commands=base.robot.commands) == base.robot
    assert task.commands.curriculum == G1_COMMANDS.curriculum and base.commands.curriculum is None
    np.testing.assert_array_equal(task.command_low, base.command_low)  # Isaac Lab's +-1 m/s, +-1 rad/s at the top
    np.testing.assert_array_equal(task.command_high, base.command_high)
    task.reset(seed=0)
    np.testing.assert_array_equal(task.command_ranges, [(-0.1, 0.1), (-0.1, 0.1), (-0.2, 0.2)])  # G1's first level
    kinds = {task.commands.kind(task.np_random) for _ in range(200)}
    assert kinds == set(COMMAND_KINDS)  # standing and turning in place, which sgpo track's grid asks for, occur


@pytest.mark.parametrize("gait_id, curriculum_id", [(SPOT_GAIT, SPOT_CURRICULUM), (GO1_ROUGH_GAIT, GO1_ROUGH_CURRICULUM)])
def test_a_quadruped_gait_task_adds_only_the_trot_term(gait_id, curriculum_id):
    task, base = gym.make(gait_id).unwrapped, gym.make(curriculum_id).unwrapped
    rewards_without_gait = {name: term for name, term in task.robot.rewards.items() if name != "gait"}
    assert replace(task.robot, name=base.robot.name, rewards=rewards_without_gait) == base.robot
    assert task.robot.rewards["gait"] == QUADRUPED_GAIT
    phases = rewards.gait_phases(0.3, task.robot.gait_offsets)
    assert phases[0] == phases[3] and phases[1] == phases[2] and phases[0] != phases[1]  # diagonal pairs: a trot
    state = SimpleNamespace(command=np.array([0.5, 0.0, 0.0]), contacts=[True, False, False, True], foot_phases=phases)
    assert rewards.gait(state, stance_fraction=0.55) == 4.0  # the diagonal in stance down, the other in swing up


@pytest.mark.parametrize("full_yaw_id, gait_id", [(SPOT_FULL_YAW, SPOT_GAIT), (GO1_ROUGH_FULL_YAW, GO1_ROUGH_GAIT)])
def test_a_quadruped_full_yaw_task_samples_every_yaw_rate_from_the_start(full_yaw_id, gait_id):
    task, base = gym.make(full_yaw_id).unwrapped, gym.make(gait_id).unwrapped
    assert replace(task.robot, name=base.robot.name, commands=base.robot.commands) == base.robot
    task.reset(seed=0)
    np.testing.assert_array_equal(task.command_ranges, [(-0.1, 0.1), (-0.1, 0.1), (-1.0, 1.0)])
    yaw_rates = []
    for _ in range(300):
        task._sample_command()
        assert np.all(np.abs(task.command[:2]) <= 0.1)
        yaw_rates.append(task.command[2])
    assert max(np.abs(yaw_rates)) > 0.8  # the grid's turning in place (0.8 rad/s) is trained from the first episode


@pytest.mark.parametrize(
    "task_id, base_id", [(SPOT_MJLAB_TRACKING, SPOT_WIDE_ACTION), (GO1_ROUGH_MJLAB_TRACKING, GO1_ROUGH_FULL_YAW)]
)
def test_a_mjlab_tracking_task_changes_only_its_tracking_weights(task_id, base_id):
    task, base = gym.make(task_id).unwrapped.robot, gym.make(base_id).unwrapped.robot
    assert {name: term.weight for name, term in task.rewards.items() if term != base.rewards[name]} == {
        "track_lin_vel_xy": 2.0,
        "track_ang_vel_z": 2.0,
    }
    assert replace(task, name=base.name, rewards=base.rewards) == base


@pytest.mark.parametrize(
    "task_id, base_id, scale", [(SPOT_WIDE_ACTION, SPOT_FULL_YAW, 0.3), (GO1_ROUGH_WIDE_ACTION, GO1_ROUGH_MJLAB_TRACKING, 0.5)]
)
def test_a_wide_action_task_changes_only_its_action_scale(task_id, base_id, scale):
    task, base = gym.make(task_id).unwrapped, gym.make(base_id).unwrapped
    assert task.robot.name == f"{base.robot.name}-scale-{scale:g}"
    assert replace(task.robot, name=base.robot.name, action_scale=base.robot.action_scale) == base.robot
    targets = []
    for env in (task, base):
        env.reset(seed=0)
        env.step(np.full(env.action_space.shape, 0.5, dtype=np.float32))
        targets.append(env.data.ctrl - env.default_ctrl)
    np.testing.assert_allclose(targets[0], scale * 0.5, atol=1e-12)
    np.testing.assert_allclose(targets[1], base.robot.action_scale * 0.5, atol=1e-12)


def test_the_flat_go1_task_is_rough_v5_on_a_plane_without_the_height_scan():
    task, base = gym.make(GO1_FLAT).unwrapped, gym.make(GO1_ROUGH_WIDE_ACTION).unwrapped
    unchanged = {"name": base.robot.name, "scene": base.robot.scene, "observations": base.robot.observations}
    assert replace(task.robot, **unchanged) == base.robot
    assert list(base.robot.observations) == [*task.robot.observations, "height_scan"]
    assert base.model.nhfield == 1 and task.model.nhfield == 0
    scan = base.observation_slices["height_scan"]
    assert task.observation_space.shape[0] == base.observation_space.shape[0] - (scan.stop - scan.start)


def test_the_fast_gait_go1_task_changes_only_the_trot_clock():
    """Flat ``-v1`` is ``-v0`` with the gait phase (observed, and the trot term's clock) advancing at 2 Hz."""
    task, base = gym.make(GO1_FLAT_FAST_GAIT).unwrapped, gym.make(GO1_FLAT).unwrapped
    assert task.robot.gait_frequency == 2.0 and base.robot.gait_frequency == 1.25
    assert replace(task.robot, name=base.robot.name, gait_frequency=base.robot.gait_frequency) == base.robot
    for env in (task, base):
        env.reset(seed=0)
        start = env.phase
        for _ in range(10):
            env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        np.testing.assert_allclose((env.phase - start) % 1.0, env.robot.gait_frequency * 10 * env.dt, atol=1e-9)


def test_command_generator_draws_each_kind_in_its_share():
    commands = HUMANOID_COMMANDS
    rng = np.random.default_rng(0)
    kinds = [commands.kind(rng) for _ in range(20_000)]
    shares = {kind: kinds.count(kind) / len(kinds) for kind in COMMAND_KINDS}
    expected = {"standing": 0.1, "turn_in_place": 0.2, "heading": 0.3, "uniform": 0.4}
    assert all(abs(shares[kind] - expected[kind]) < 0.015 for kind in COMMAND_KINDS), shares
    intervals = [commands.interval(rng) for _ in range(2_000)]
    assert 3.0 <= min(intervals) < 3.1 and 7.9 < max(intervals) <= 8.0
    for _ in range(200):
        command, target = commands.sample(rng, yaw=1.0)
        assert np.all(command >= commands.low) and np.all(command <= commands.high)
        assert target is None or abs(target - 1.0) <= math.pi


def test_command_params_replace_the_generators_fields_and_are_checked():
    g1 = "sgpo_envs/Velocity-Flat-G1-Legs-v2"
    env = gym.make(g1, command_params={"turn_in_place_share": 0.4, "resample_s": [2.0, 4.0]}).unwrapped
    assert env.robot.commands.turn_in_place_share == 0.4 and env.robot.commands.resample_s == (2.0, 4.0)
    assert gym.make(g1).unwrapped.robot.commands.turn_in_place_share == 0.2  # the spec itself unchanged
    rng = np.random.default_rng(0)
    kinds = [env.robot.commands.kind(rng) for _ in range(10_000)]
    assert abs(kinds.count("turn_in_place") / len(kinds) - 0.4) < 0.015
    for params, message in [
        ({"turn_rate": 0.4}, "lacks"),
        ({"curriculum": None}, "lacks"),
        ({"turn_in_place_share": 0.7}, "sum to at most 1"),
        ({"turn_in_place_share": "0.4"}, "shaped like"),
        ({"resample_s": (2.0,)}, "shaped like"),
        ({"ranges": ((0.0, 1.0), (0.0, 0.0), (1.0, -1.0))}, "low <= high"),
    ]:
        with pytest.raises(ValueError, match=message):
            gym.make(g1, command_params=params)


def test_standing_and_turning_in_place_commands_have_no_planar_speed():
    for kind, draw in (("standing", 0.05), ("turn_in_place", 0.2)):
        rng = SimpleNamespace(random=lambda size=None, u=draw: u if size is None else np.full(size, u))
        command, target = HUMANOID_COMMANDS.sample(rng, yaw=0.0)
        assert HUMANOID_COMMANDS.kind(rng) == kind and target is None
        assert command[0] == command[1] == 0.0 and (kind != "standing" or command[2] == 0.0)


def test_a_heading_command_turns_w_z_towards_its_target_each_step():
    env = gym.make(H1).unwrapped
    env.reset(seed=0)
    env.heading_target, env.command_hold_s = env._base_yaw() + 1.0, 100.0
    env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    error = wrap_angle(env.heading_target - env._base_yaw())
    assert env.command[2] == pytest.approx(np.clip(0.5 * error, -1.0, 1.0))
    env.heading_target = env._base_yaw() - 3.0  # a large error saturates at the w_z range
    env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert env.command[2] == -1.0
    env.set_command(0.5, 0.0, 0.2)  # a command from outside ends the heading control
    env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert env.heading_target is None and env.command[2] == 0.2


def test_command_curriculum_judges_each_window_of_episodes_once():
    curriculum = CommandCurriculum(start=((-0.1, 0.1), (-0.1, 0.1), (-0.2, 0.2)), step=(0.1, 0.1, 0.2), window=3)
    limits = np.array(((-1.0, 0.25), (-0.5, 0.5), (-1.0, 1.0)))
    ranges = np.array(curriculum.start)
    widened, judged = curriculum.promoted(ranges, limits, {"track_lin_vel_xy": [0.95, 0.95]})  # not yet a window
    np.testing.assert_array_equal(widened, ranges)
    assert not judged
    # a full window whose mean (0.78) misses 0.8: judged, so its scores start anew, and nothing widens
    widened, judged = curriculum.promoted(ranges, limits, {"track_lin_vel_xy": [0.95, 0.5, 0.9], "track_ang_vel_z": [0.9]})
    np.testing.assert_array_equal(widened, ranges)
    assert judged == {"track_lin_vel_xy"}
    widened, judged = curriculum.promoted(
        ranges, limits, {"track_lin_vel_xy": [0.85, 0.85, 0.9], "track_ang_vel_z": [0.9] * 2}
    )
    np.testing.assert_allclose(widened, [(-0.2, 0.2), (-0.2, 0.2), (-0.2, 0.2)])  # v_x and v_y on the linear term
    assert judged == {"track_lin_vel_xy"}
    widened, _ = curriculum.promoted(widened, limits, {"track_lin_vel_xy": [0.9] * 3, "track_ang_vel_z": [0.9] * 3})
    np.testing.assert_allclose(widened, [(-0.3, 0.25), (-0.3, 0.3), (-0.4, 0.4)])  # v_x clipped at its limit


def test_a_standing_robot_s_lucky_episodes_rarely_pass_a_window_of_ten():
    """Episode scores of mean 0.72 and spread 0.2 (what a standing G1 scored, docs/experiments.md "G1"): judged one
    episode at a time they pass 0.8 about a third of the time; the mean of a window of 10 rarely does."""
    limits = np.array(((-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0)))
    reached = {}
    for window in (1, 10):
        rng = np.random.default_rng(0)
        curriculum = CommandCurriculum(start=((-0.1, 0.1), (-0.1, 0.1), (-0.2, 0.2)), window=window)
        ranges, recent = np.array(curriculum.start), []
        for _episode in range(200):  # 20 windows of 10
            recent.append(float(np.clip(rng.normal(0.72, 0.2), 0.0, 1.0)))
            ranges, judged = curriculum.promoted(ranges, limits, {"track_lin_vel_xy": recent})
            recent = [] if judged else recent
        reached[window] = ranges[0, 1]
    assert reached[1] == 1.0 and reached[10] <= 0.3, reached  # one at a time: the full range; by windows: at most 2 steps


def test_a_curriculum_task_samples_within_its_level_and_carries_it_through_a_resume():
    eager = CommandCurriculum(start=((0.0, 0.1), (0.0, 0.0), (-0.2, 0.2)), promote_at=1e-9, window=1)  # every episode
    ranges = ((0.0, 1.0), (0.0, 0.0), (-1.0, 1.0))
    spec = replace(g1_legs_flat_spec(), commands=replace(HUMANOID_COMMANDS, ranges=ranges, curriculum=eager))
    env = LeggedVelocityEnv(robot=spec)
    env.reset(seed=0)
    for _ in range(300):
        env._sample_command()
        assert np.all(env.command >= env.command_ranges[:, 0]) and np.all(env.command <= env.command_ranges[:, 1])
    assert env.curriculum_state() == {
        "command_ranges": [[0.0, 0.1], [0.0, 0.0], [-0.2, 0.2]],
        "scores": {"track_ang_vel_z": [], "track_lin_vel_xy": []},
    }
    env.set_command(1.0, 0.0, -1.0)  # a planner's commands: the full ranges at any level
    for _episode in range(3):
        for _ in range(5):
            env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        env.reset()
    np.testing.assert_allclose(env.command_ranges, [(0.0, 0.4), (0.0, 0.0), (-0.5, 0.5)])  # v_x low clipped at 0
    patient = LeggedVelocityEnv(robot=replace(spec, commands=replace(spec.commands, curriculum=replace(eager, window=4))))
    patient.reset(seed=0)
    for _episode in range(3):
        patient.step(np.zeros(patient.action_space.shape, dtype=np.float32))
        patient.reset()
    assert [len(v) for v in patient.curriculum_state()["scores"].values()] == [3, 3]  # a window of 4: no promotion yet
    fresh = LeggedVelocityEnv(robot=patient.robot)
    fresh.set_curriculum_state(patient.curriculum_state())
    assert fresh.curriculum_state() == patient.curriculum_state()
    fresh.step(np.zeros(fresh.action_space.shape, dtype=np.float32))
    fresh.reset()  # the fourth episode completes the restored window
    np.testing.assert_allclose(fresh.command_ranges, [(0.0, 0.2), (0.0, 0.0), (-0.3, 0.3)])
    with pytest.raises(ValueError, match="outside"):
        fresh.set_curriculum_state({"command_ranges": [[-2.0, 0.4], [0.0, 0.0], [-0.5, 0.5]]})
    assert LeggedVelocityEnv(robot="H1").curriculum_state() is None  # no curriculum: nothing to carry
    full = LeggedVelocityEnv(robot=spec, command_curriculum=False)  # stage 2 and evaluation: the full ranges
    assert full.curriculum_state() is None and np.array_equal(full.command_ranges, np.array(ranges))
    h1_with_g1_terms = replace(h1_flat_spec(), commands=replace(h1_flat_spec().commands, curriculum=eager))
    with pytest.raises(ValueError, match="lacks"):  # H1's tracking terms have other names
        LeggedVelocityEnv(robot=h1_with_g1_terms)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(ranges=((0.0, 1.0), (0.0, 0.0))), "three finite"),
        (dict(ranges=((1.0, 0.0), (0.0, 0.0), (-1.0, 1.0))), "low <= high"),
        (dict(resample_s=(0.0, 2.0)), "resample_s"),
        (dict(standing_share=0.6, heading_share=0.6), "sum to at most 1"),
        (dict(turn_in_place_share=float("nan")), "shares"),
        (dict(heading_stiffness=0.0), "heading_stiffness"),
        (dict(curriculum=CommandCurriculum(start=((0.0, 2.0), (0.0, 0.0), (0.0, 0.0)))), "inside the command ranges"),
        (dict(curriculum=CommandCurriculum(start=((0.5, 0.0), (0.0, 0.0), (0.0, 0.0)))), "low <= high"),
    ],
)
def test_command_generator_refuses_bad_settings(kwargs, message):
    with pytest.raises(ValueError, match=message):
        VelocityCommands(**{"ranges": ((0.0, 1.0), (0.0, 0.0), (-1.0, 1.0)), **kwargs})


def test_mjlab_ids_are_registered_and_name_the_install_when_mjlab_is_absent():
    from sgpo_envs.mjlab_vec_env import mjlab_available, resolve_device
    from sgpo_envs.tasks import MJLAB_TASKS

    assert all(task_id in gym.envs.registry for task_id in MJLAB_TASKS)
    assert resolve_device("cpu") == th.device("cpu")
    with pytest.raises(ValueError, match="'cpu' or 'cuda'"):
        resolve_device("meta")
    if not mjlab_available():
        with pytest.raises(ImportError, match=r"scripts/setup\.sh --mjlab"):
            gym.make("Mjlab-Velocity-Flat-Unitree-G1")


def test_franka_lift_reports_success_when_the_cube_is_within_2_cm_of_its_target():
    from sgpo_envs.tasks.franka_lift import SUCCESS_DISTANCE

    env = gym.make(LIFT)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert info["is_success"] == (np.linalg.norm(info["cube_position"] - info["target"]) < SUCCESS_DISTANCE)
    assert not info["is_success"]  # the cube starts on the table, the target above it
    raw = env.unwrapped
    gravity = raw.model.opt.gravity.copy()
    for offset, expected in ((0.01, True), (0.03, False)):
        raw.reset(seed=0)
        raw.data.qpos[raw.cube_qpos : raw.cube_qpos + 3] = raw.target + np.array([offset, 0.0, 0.0])
        raw.data.qvel[:] = 0.0
        raw.model.opt.gravity[:] = 0.0  # the cube held where it was put for the one step
        _, _, _, _, info = raw.step(np.zeros(raw.action_space.shape, dtype=np.float32))
        raw.model.opt.gravity[:] = gravity
        assert info["is_success"] is expected, (offset, info["cube_position"], info["target"])
    env.close()


@pytest.mark.parametrize("version, scale", [("v0", 0.5), ("v1", 1.0)])
def test_franka_lift_arm_targets_are_the_default_plus_the_scaled_action(version, scale):
    raw = gym.make(f"sgpo_envs/Lift-Cube-Franka-{version}").unwrapped
    raw.reset(seed=0)
    action = np.linspace(-1.0, 1.0, 8, dtype=np.float32)
    raw.step(action)
    assert np.allclose(raw.data.ctrl[:7], raw.default_arm + scale * action[:7])
    assert raw.data.ctrl[7] == 0.04  # a_8 > 0 opens the gripper


def test_franka_lift_v3_moves_the_arm_targets_by_the_scaled_action_each_step():
    """-v3 (Playground's PandaPickCube action): the targets start at the home pose, move by 0.04 a per step, stay at
    the actuators' limits when pushed past them, and a = 0 holds them; everything else is -v2's."""
    raw, v2 = gym.make(LIFT_V3).unwrapped, gym.make(LIFT_V2).unwrapped
    assert (raw.delta_action, raw.action_scale, raw.reach_gate) == (True, 0.04, v2.reach_gate)
    raw.reset(seed=0)
    action = np.linspace(-1.0, 1.0, 8, dtype=np.float32)
    raw.step(action)
    raw.step(action)
    assert np.allclose(raw.data.ctrl[:7], raw.default_arm + 2 * 0.04 * action[:7])
    held = raw.data.ctrl[:7].copy()
    raw.step(np.zeros(8, dtype=np.float32))
    assert np.array_equal(raw.data.ctrl[:7], held) and raw.data.ctrl[7] == 0.0  # a_8 = 0 closes the gripper
    for _ in range(200):
        raw.step(np.ones(8, dtype=np.float32))
    assert np.array_equal(raw.data.ctrl[:7], raw.model.actuator_ctrlrange[:7, 1])
    raw.reset(seed=1)
    assert np.allclose(raw.data.ctrl[:7], raw.default_arm)
    with pytest.raises(ValueError, match="delta_action"):
        FrankaLiftEnv(delta_action="yes")


def test_franka_lift_refuses_a_bad_action_scale():
    for scale in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="action_scale"):
            FrankaLiftEnv(action_scale=scale)


def test_franka_lift_v2_pays_lifting_only_after_the_gripper_reached_the_cube():
    """-v2's reach gate: the lifting and goal terms are 0 for a cube in the air the gripper never touched, then paid
    for the rest of the episode once the gripper site came within 1.2 cm of the cube's centre; a reset closes it."""
    from sgpo_envs.tasks.franka_lift import GATED_TERMS

    raw = gym.make("sgpo_envs/Lift-Cube-Franka-v2").unwrapped
    assert raw.action_scale == 1.0 and raw.reach_gate == 0.012
    raw.reset(seed=0)
    gravity = raw.model.opt.gravity.copy()
    raw.model.opt.gravity[:] = 0.0  # the cube stays where it is put
    open_gripper = np.zeros(8, dtype=np.float32)
    open_gripper[-1] = 1.0

    def step_with_cube_at(position):
        raw.data.qpos[raw.cube_qpos : raw.cube_qpos + 3] = position
        raw.data.qvel[:] = 0.0
        return raw.step(open_gripper)[4]

    thrown = step_with_cube_at(raw.target)  # at the goal, far above the table, never held
    assert not thrown["reached_object"] and all(thrown["reward_terms"][name] == 0.0 for name in GATED_TERMS)
    assert thrown["reward_terms"]["reaching_object"] != 0.0
    reached = step_with_cube_at(raw.data.site_xpos[raw.gripper_site].copy())
    assert reached["reached_object"]
    carried = step_with_cube_at(raw.target)
    assert carried["reached_object"] and carried["reward_terms"]["lifting_object"] > 0.0
    assert carried["reward_terms"]["object_goal_tracking_fine_grained"] > 0.0
    raw.model.opt.gravity[:] = gravity
    raw.reset(seed=1)
    assert not raw.reached_object
    ungated = gym.make("sgpo_envs/Lift-Cube-Franka-v1").unwrapped
    ungated.reset(seed=0)
    assert ungated.reached_object and ungated.step(open_gripper)[4]["reached_object"]
    with pytest.raises(ValueError, match="reach_gate"):
        FrankaLiftEnv(reach_gate=float("nan"))
