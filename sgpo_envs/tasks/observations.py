"""The observation terms of the legged velocity tasks: one record per term (function, size), as Isaac Lab's
manager-based tasks list them. A robot's spec holds its terms in order (``LeggedSpec.observations``); the task
concatenates them into one float32 vector, and ``LeggedVelocityEnv.observation_slices`` says where each one lies.

A term is ``func(env) -> values`` (an array view or a list of floats, read from the simulation after a step) with
``size(env) -> int`` entries, and ``mirror(env)``, its left-right mirror image as a signed permutation of those
entries (``sgpo_envs.tasks.symmetry``; None where the term has none). n = the policy's joints, f = the feet.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sgpo_envs.tasks import rewards
from sgpo_envs.tasks.symmetry import COMMAND_SIGNS, PSEUDOVECTOR_SIGNS, VECTOR_SIGNS, SignedPermutation


@dataclass(frozen=True)
class ObservationTerm:
    """One term of the observation.

    :param func: the term's values in the current state, ``func(env)``
    :param size: how many entries it has, ``size(env)``
    :param mirror: its values in the mirrored state as a map of its values, ``mirror(env)``; None: not defined
    """

    func: Callable[[Any], Any]
    size: Callable[[Any], int]
    mirror: Callable[[Any], SignedPermutation] | None = None


def base_angular_velocity(env) -> Any:
    """Gyro, base frame (3)."""
    return env._gyro


def projected_gravity(env) -> Any:
    """R^T (0, 0, -1), base frame (3)."""
    return env._projected_gravity()


def base_linear_velocity(env) -> Any:
    """Base linear velocity sensor, base frame (3)."""
    return env._local_velocity


def velocity_command(env) -> Any:
    """(v_x, v_y, w_z) (3)."""
    return env.command


def joint_positions(env) -> Any:
    """q - q_default (n)."""
    return env._joint_pos - env.default_joint_pos


def joint_velocities(env) -> Any:
    """dq (n)."""
    return env._joint_vel


def previous_action(env) -> Any:
    """The last action (n)."""
    return env.last_action


def gait_phase(env) -> list[float]:
    """cos of each foot's phase angle, then sin (2 f)."""
    angles = [phase * 2.0 * math.pi for phase in rewards.gait_phases(env.phase, env.gait_offsets)]
    return [math.cos(angle) for angle in angles] + [math.sin(angle) for angle in angles]


def height_scan(env) -> Any:
    """Base z - terrain z - 0.5 on a 1.6 m x 1.0 m yaw-aligned grid every 0.1 m, clipped to [-1, 1] (187)."""
    return env.scanner.scan(env._base_position, env._base_yaw())


def _fixed(size: int) -> Callable[[Any], int]:
    return lambda env: size


def _joints(env) -> int:
    return env.n_joints


def _signs(signs: tuple[float, ...]) -> Callable[[Any], SignedPermutation]:
    return lambda env: SignedPermutation.signs(signs)


def _joint_mirror(env) -> SignedPermutation:
    return env.joint_mirror


def _gait_phase_mirror(env) -> SignedPermutation:
    """The feet trade phases: cos and sin entries each permuted by the feet's mirror pairs."""
    feet = env.feet_mirror
    return SignedPermutation(np.concatenate([feet, feet + len(feet)]), np.ones(2 * len(feet)))


# Isaac Lab's velocity-task policy observations in their order, with the gait phase of MuJoCo Playground's joystick tasks
VELOCITY_OBSERVATIONS = {
    "base_ang_vel": ObservationTerm(base_angular_velocity, _fixed(3), _signs(PSEUDOVECTOR_SIGNS)),
    "projected_gravity": ObservationTerm(projected_gravity, _fixed(3), _signs(VECTOR_SIGNS)),
    "base_lin_vel": ObservationTerm(base_linear_velocity, _fixed(3), _signs(VECTOR_SIGNS)),
    "velocity_command": ObservationTerm(velocity_command, _fixed(3), _signs(COMMAND_SIGNS)),
    "joint_pos": ObservationTerm(joint_positions, _joints, _joint_mirror),
    "joint_vel": ObservationTerm(joint_velocities, _joints, _joint_mirror),
    "actions": ObservationTerm(previous_action, _joints, _joint_mirror),
    "gait_phase": ObservationTerm(gait_phase, lambda env: 2 * len(env.robot.feet_sites), _gait_phase_mirror),
}
# the rough tasks add Isaac Lab's height scan
ROUGH_VELOCITY_OBSERVATIONS = {
    **VELOCITY_OBSERVATIONS,
    "height_scan": ObservationTerm(height_scan, lambda env: env.scanner.n_points),
}
