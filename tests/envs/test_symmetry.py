"""Left-right mirror symmetry of the legged tasks: the maps send a simulated state's observation to the observation of
its mirror-image state, and a task without a mirror is refused by name."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import sgpo_envs  # noqa: F401
from sgpo_envs.tasks import rewards
from sgpo_envs.tasks.symmetry import COMMAND_SIGNS, PSEUDOVECTOR_SIGNS, VECTOR_SIGNS, SignedPermutation, joint_mirror

# (task, tolerance): H1's velocity sensor sits 19 mm right of its sagittal plane, so in the mirror image it reads
# w x (38 mm) off (w reaches 3.5 rad/s in this state)
SYMMETRIC_TASKS = [
    ("sgpo_envs/Velocity-Flat-H1-v0", 0.15),
    ("sgpo_envs/Velocity-Flat-G1-v0", 1e-4),
    ("sgpo_envs/Velocity-Flat-G1-Legs-v0", 1e-4),
    ("sgpo_envs/Velocity-Flat-G1-Legs-v1", 1e-4),
    ("sgpo_envs/Velocity-Flat-Spot-v0", 1e-4),
]


def mirror_image(env) -> None:
    """Put the simulation in the mirror image of its state (y -> -y): base pose and velocity, every hinge joint, the
    command, the last action and the gait clock (the feet trade phases)."""
    model, data = env.model, env.data
    hinges = np.array([j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE])
    at_rest = mujoco.MjData(model)
    at_rest.qpos[:] = env.default_qpos
    at_rest.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    mujoco.mj_forward(model, at_rest)
    hinge_mirror = joint_mirror(model, at_rest, hinges)
    qpos, qvel = data.qpos.copy(), data.qvel.copy()
    qpos[0:3] *= VECTOR_SIGNS
    qpos[3:7] *= (1.0, -1.0, 1.0, -1.0)  # the rotation S R S, S = diag(1, -1, 1)
    qvel[0:3] *= VECTOR_SIGNS  # world-frame linear velocity
    qvel[3:6] *= PSEUDOVECTOR_SIGNS  # base-frame angular velocity
    qpos[model.jnt_qposadr[hinges]] = hinge_mirror(qpos[model.jnt_qposadr[hinges]])
    qvel[model.jnt_dofadr[hinges]] = hinge_mirror(qvel[model.jnt_dofadr[hinges]])
    env.set_state(qpos, qvel)
    env.command = env.command * COMMAND_SIGNS
    env.last_action = env.joint_mirror(env.last_action)
    phases = rewards.gait_phases(env.phase, env.gait_offsets)
    env.phase = (env.phase + 0.5) % 1.0
    assert np.allclose(rewards.gait_phases(env.phase, env.gait_offsets), np.array(phases)[env.feet_mirror])


@pytest.mark.parametrize("env_id, tolerance", SYMMETRIC_TASKS)
def test_the_mirror_maps_give_the_observation_of_the_mirror_image_state(env_id, tolerance):
    env = gym.make(env_id, resample_commands=False).unwrapped
    env.reset(seed=0)
    low, high = env.command_low, env.command_high
    env.set_command(*(low + 0.7 * (high - low)))  # turning and, where the task has it, sideways
    rng = np.random.default_rng(0)
    for _ in range(15):  # off the default pose: joints, base and feet all moving
        env.step(0.5 * rng.standard_normal(env.action_space.shape).astype(np.float32))
    mujoco.mj_forward(env.model, env.data)  # after mj_step the sensors hold the last substep's state, not this one
    observation = env._get_obs()
    maps = env.symmetry()
    mirror = SignedPermutation(maps["observation_index"], maps["observation_sign"])
    mirror_image(env)
    assert np.abs(mirror(observation)).max() > 0.1
    assert np.allclose(env._get_obs(), mirror(observation), atol=tolerance)
    # each map is its own inverse
    assert np.array_equal(mirror(mirror(observation)), observation)
    action = SignedPermutation(maps["action_index"], maps["action_sign"])
    joints = np.arange(env.n_joints, dtype=np.float64)
    assert np.array_equal(action(action(joints)), joints)
    env.close()


def test_a_task_with_a_term_without_mirror_is_refused_by_name():
    env = gym.make("sgpo_envs/Velocity-Rough-H1-v0").unwrapped
    with pytest.raises(ValueError, match="'height_scan' has no mirror map"):
        env.symmetry()
    env.close()


@pytest.mark.parametrize(
    "index, sign, message",
    [([0, 0], [1, 1], "permutation"), ([1, 0], [1, 2], "signs must be"), ([0, 1], [1], "permutation")],
)
def test_bad_signed_permutations_are_refused(index, sign, message):
    with pytest.raises(ValueError, match=message):
        SignedPermutation(np.array(index), np.array(sign))
