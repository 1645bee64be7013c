"""Reward terms of the velocity-tracking tasks, one pure function per row of the paper's table.

Each takes one state and returns the (unweighted) term; the tasks weight them with the coefficients
of their robot's spec and, as Isaac Lab does, by the policy step dt. Joint quantities are numpy arrays;
base quantities (3-vectors) and per-foot quantities (2 or 4 feet) are any sequence of floats, the tasks pass
lists: on so few entries plain Python costs less than numpy's per-call overhead, which is what the step's
overhead is made of.
"""

import math
from collections.abc import Iterable, Sequence

import numpy as np


def track_lin_vel_xy(command_xy: np.ndarray, velocity_xy: "np.ndarray | tuple[float, float]", sigma: float = 0.5) -> float:
    """exp(-||v_cmd_xy - v_xy||^2 / sigma^2), base-frame (or heading-frame) velocities."""
    error_x, error_y = command_xy[0] - velocity_xy[0], command_xy[1] - velocity_xy[1]
    return math.exp(-(error_x * error_x + error_y * error_y) / sigma**2)


def track_ang_vel_z(command_wz: float, wz: float, sigma: float = 0.5) -> float:
    """exp(-(w_cmd_z - w_z)^2 / sigma^2)."""
    return math.exp(-((command_wz - wz) ** 2) / sigma**2)


def squared_norm(x: "np.ndarray | Sequence[float]") -> float:
    """||x||^2: base_linear_velocity (v_z), base_angular_velocity (w_xy), joint_vel, joint_acc,
    action_rate (a_t - a_t-1), flat_orientation (projected gravity g_xy)."""
    if isinstance(x, np.ndarray):
        x = x.ravel()
        return float(x @ x)
    return sum([v * v for v in x])


def l1_deviation(q: np.ndarray, q_default: np.ndarray, membership: np.ndarray) -> np.ndarray:
    """||q_G - q_default_G||_1 for every joint group G (joint_deviation_*): membership (n_joints, n_groups) of
    0/1 -> (n_groups,)."""
    return np.abs(q - q_default) @ membership


def dof_pos_limit_violation(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """max(q_i - q_max_i, 0) + max(q_min_i - q_i, 0) per joint, (n_joints,): dof_pos_limits sums it over all
    joints, dof_pos_limits_<group> over the group's."""
    excess = np.maximum(q - upper, lower - q)  # with lower <= upper at most one of the two is positive
    return np.maximum(excess, 0.0, out=excess)


def energy(torque: np.ndarray, joint_velocity: np.ndarray) -> float:
    """sum_i |tau_i| |qdot_i|."""
    return float(np.abs(torque) @ np.abs(joint_velocity))


def base_height(height: float, target: float) -> float:
    """(h - h*)^2."""
    return float((height - target) ** 2)


def planar_speed(velocity_xy: Iterable[Sequence[float]]) -> list[float]:
    """||v_xy|| per foot from (v_x, v_y) per foot: (n_feet, 2) -> (n_feet,)."""
    return [math.hypot(v_x, v_y) for v_x, v_y in velocity_xy]


def gait_phases(phase: float, offsets: Sequence[float]) -> list[float]:
    """phi_i = (phi + Delta_i) mod 1 for each foot."""
    return [(phase + offset) % 1.0 for offset in offsets]


def gait(contacts: Sequence[float], foot_phases: Sequence[float], command: np.ndarray, stance_fraction: float = 0.55) -> float:
    """sum_i 1[c_i == 1(phi_i < 0.55)] * 1[||v_cmd|| > 0.1]."""
    if float(command @ command) <= 0.01:  # ||v_cmd|| <= 0.1
        return 0.0
    return float(sum(bool(c) == (phi < stance_fraction) for c, phi in zip(contacts, foot_phases)))


def feet_slide(contacts: Sequence[float], foot_speed: Sequence[float]) -> float:
    """sum_i ||v_foot_i_xy|| 1[c_i = 1]; foot_speed = ||v_foot_i_xy|| per foot."""
    return float(sum(speed for c, speed in zip(contacts, foot_speed) if c))


def feet_clearance(foot_height: Sequence[float], foot_speed: Sequence[float], target: float = 0.1, scale: float = 0.05) -> float:
    """exp(-sum_i (z_i - z*)^2 tanh(2 ||v_foot_i_xy||) / 0.05); foot_speed = ||v_foot_i_xy|| per foot."""
    return math.exp(-sum((z - target) ** 2 * math.tanh(2.0 * speed) for z, speed in zip(foot_height, foot_speed)) / scale)


def feet_air_time(landing_air_time: Sequence[float], command_xy: np.ndarray, threshold: float = 0.5) -> float:
    """Isaac Lab's feet_air_time: sum_i (t_air_i - 0.5) * 1[foot i lands now], when ||v_cmd_xy|| > 0.1."""
    if float(command_xy @ command_xy) <= 0.01:
        return 0.0
    return float(sum(t_air - threshold for t_air in landing_air_time if t_air > 0.0))


def feet_air_time_biped(
    contact_time: Sequence[float], air_time: Sequence[float], contacts: Sequence[float], command_xy: np.ndarray, threshold: float = 0.4
) -> float:
    """Isaac Lab's feet_air_time_positive_biped: min(t_mode_i, threshold) in single stance, else 0.

    t_mode_i is foot i's time in its current mode (contact time if in contact, else air time); the
    reward is the smaller of the two feet's, only while exactly one foot touches and ||v_cmd_xy|| > 0.1.
    """
    if sum(bool(c) for c in contacts) != 1 or float(command_xy @ command_xy) <= 0.01:
        return 0.0
    in_mode_time = [t_contact if c else t_air for c, t_contact, t_air in zip(contacts, contact_time, air_time)]
    return float(min(min(in_mode_time), threshold))


def undesired_contacts(contact_forces: np.ndarray, threshold: float = 1.0) -> float:
    """sum_j 1[F_j > 1] over the non-ankle bodies' contact-force magnitudes."""
    return float((contact_forces > threshold).sum())


# ----- manipulation (Isaac Lab's lift task) -----


def reaching(distance: float, std: float) -> float:
    """1 - tanh(d / std): end-effector to object (reaching_object) or object to goal (tracking)."""
    return 1.0 - math.tanh(distance / std)


def lifted(object_height: float, minimal_height: float) -> float:
    """1[z_object > minimal_height] (lifting_object)."""
    return float(object_height > minimal_height)


def goal_tracking(object_height: float, goal_distance: float, std: float, minimal_height: float) -> float:
    """1[z_object > minimal_height] * (1 - tanh(||goal - object|| / std)) (object_goal_tracking)."""
    return lifted(object_height, minimal_height) * reaching(goal_distance, std)
