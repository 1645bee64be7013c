"""Reward terms of the tasks, one function per row of the paper's table; a task lists its terms as records.

A velocity-task term is ``term(s, **params) -> float``: it reads one step's state ``s`` (a
:class:`~sgpo_envs.tasks.legged_velocity.StepState`; each field is documented there) and returns the
unweighted value. A robot's spec holds one :class:`RewardTerm` per term (function, weight, params), as Isaac
Lab's manager-based tasks do; the task adds weight * value * dt. Joint quantities are numpy arrays; base
quantities (3-vectors) and per-foot quantities (2 or 4 feet) are lists of floats: on so few entries plain
Python costs less than numpy's per-call overhead, which is what the step's overhead is made of.
"""

import inspect
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class RewardTerm:
    """One reward term: ``func(state, **params)`` weighted by ``weight`` (and by the policy step dt).

    :param func: the term, a function of the step's state and the parameters
    :param weight: its coefficient in the reward
    :param params: its parameters, by name (checked against ``func``'s signature)
    """

    func: Callable[..., float]
    weight: float
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        try:
            inspect.signature(self.func).bind(None, **self.params)
        except TypeError as error:
            raise ValueError(
                f"reward term {self.func.__name__}: parameters {dict(self.params)} do not fit ({error})"
            ) from None
        if not math.isfinite(self.weight):
            raise ValueError(f"reward term {self.func.__name__}: weight must be finite, got {self.weight}")

    def __call__(self, state: Any) -> float:
        return self.func(state, **self.params)


# ----- helpers -----


def squared_norm(x: "np.ndarray | Sequence[float]") -> float:
    """||x||^2."""
    if isinstance(x, np.ndarray):
        x = x.ravel()
        return float(x @ x)
    return sum([v * v for v in x])


def l1_deviation(q: np.ndarray, q_default: np.ndarray, membership: np.ndarray) -> np.ndarray:
    """||q_G - q_default_G||_1 for every joint group G: membership (n_joints, n_groups) of 0/1 -> (n_groups,)."""
    return np.abs(q - q_default) @ membership


def dof_pos_limit_violation(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """max(q_i - q_max_i, 0) + max(q_min_i - q_i, 0) per joint, (n_joints,)."""
    excess = np.maximum(q - upper, lower - q)  # with lower <= upper at most one of the two is positive
    return np.maximum(excess, 0.0, out=excess)


def planar_speed(velocity_xy: Iterable[Sequence[float]]) -> list[float]:
    """||v_xy|| per foot from (v_x, v_y) per foot: (n_feet, 2) -> (n_feet,)."""
    return [math.hypot(v_x, v_y) for v_x, v_y in velocity_xy]


def gait_phases(phase: float, offsets: Sequence[float]) -> list[float]:
    """phi_i = (phi + Delta_i) mod 1 for each foot."""
    return [(phase + offset) % 1.0 for offset in offsets]


def _tracking_xy(command: np.ndarray, velocity_xy: Sequence[float], sigma: float) -> float:
    error_x, error_y = command[0] - velocity_xy[0], command[1] - velocity_xy[1]
    return math.exp(-(error_x * error_x + error_y * error_y) / sigma**2)


def _command_moves(command_xy: np.ndarray) -> bool:
    """||v_cmd_xy|| > 0.1 (or ||v_cmd|| > 0.1 for the full command)."""
    return float(command_xy @ command_xy) > 0.01


# ----- velocity-tracking terms -----


def track_lin_vel_xy(s, sigma: float) -> float:
    """exp(-||v_cmd_xy - v_xy||^2 / sigma^2), base-frame velocity."""
    return _tracking_xy(s.command, s.velocity, sigma)


def track_lin_vel_xy_yaw_frame(s, sigma: float) -> float:
    """exp(-||v_cmd_xy - v_xy||^2 / sigma^2), velocity in the heading (yaw-only) frame (Isaac Lab's H1)."""
    return _tracking_xy(s.command, s.yaw_frame_velocity, sigma)


def track_ang_vel_z(s, sigma: float) -> float:
    """exp(-(w_cmd_z - w_z)^2 / sigma^2), base-frame yaw rate (gyro)."""
    return math.exp(-((s.command[2] - s.gyro[2]) ** 2) / sigma**2)


def track_ang_vel_z_world(s, sigma: float) -> float:
    """exp(-(w_cmd_z - w_z)^2 / sigma^2), world-frame yaw rate (Isaac Lab's H1)."""
    return math.exp(-((s.command[2] - s.world_yaw_rate) ** 2) / sigma**2)


def alive(s) -> float:
    """1 every step."""
    return 1.0


def termination(s) -> float:
    """1 on the step that ends the episode by a fall."""
    return float(s.terminated)


def base_linear_velocity(s) -> float:
    """v_z^2 (base frame)."""
    return squared_norm(s.velocity[2:3])


def base_angular_velocity(s) -> float:
    """||w_xy||^2 (base frame)."""
    return squared_norm(s.gyro[:2])


def joint_vel(s) -> float:
    """||qdot||^2."""
    return squared_norm(s.joint_velocity)


def joint_acc(s) -> float:
    """||qddot||^2."""
    return squared_norm(s.joint_acc)


def joint_torques(s) -> float:
    """||tau||^2."""
    return squared_norm(s.actuator_force)


def action_rate(s) -> float:
    """||a_t - a_t-1||^2."""
    return squared_norm(s.action - s.last_action)


def dof_pos_limits(s, group: str | None = None) -> float:
    """sum_i max(q_i - q_max_i, 0) + max(q_min_i - q_i, 0), over all joints or over one joint group."""
    return float(s.limit_violation.sum()) if group is None else s.group_limit_violation[group]


def joint_deviation(s, group: str) -> float:
    """||q_G - q_default_G||_1 over one joint group G."""
    return s.group_deviation[group]


def energy(s) -> float:
    """``sum_i |tau_i| |qdot_i|``."""
    return float(np.abs(s.actuator_force) @ np.abs(s.joint_velocity))


def flat_orientation(s) -> float:
    """||g_xy||^2, projected gravity g = -R[2, :]."""
    return squared_norm(s.rotation[6:8])


def base_height(s, target: float) -> float:
    """(h - h*)^2, h the base height above the terrain under it."""
    return float((s.base_height - target) ** 2)


def gait(s, stance_fraction: float) -> float:
    """sum_i 1[c_i == 1(phi_i < stance_fraction)] * 1[||v_cmd|| > 0.1]."""
    if not _command_moves(s.command):
        return 0.0
    return float(sum(bool(c) == (phi < stance_fraction) for c, phi in zip(s.contacts, s.foot_phases)))


def feet_slide(s) -> float:
    """sum_i ||v_foot_i_xy|| 1[c_i = 1]."""
    return float(sum(speed for c, speed in zip(s.contacts, s.foot_speed) if c))


def feet_clearance(s, target: float, scale: float) -> float:
    """exp(-sum_i (z_i - z*)^2 tanh(2 ||v_foot_i_xy||) / scale), as the paper writes it (full weight for still feet)."""
    return math.exp(-sum((z - target) ** 2 * math.tanh(2.0 * speed) for z, speed in zip(s.foot_height, s.foot_speed)) / scale)


def feet_clearance_shifted(s, target: float, scale: float) -> float:
    """feet_clearance - 1, in (-1, 0]: 0 for still feet and for moving feet at the target height, so standing
    earns nothing from it (the paper's form pays its full weight to feet that never move)."""
    return feet_clearance(s, target, scale) - 1.0


def feet_air_time(s, threshold: float) -> float:
    """Isaac Lab's feet_air_time: sum_i (t_air_i - threshold) * 1[foot i lands now], when ||v_cmd_xy|| > 0.1."""
    if not _command_moves(s.command[:2]):
        return 0.0
    return float(sum(t_air - threshold for t_air in s.landing_air_time if t_air > 0.0))


def feet_air_time_biped(s, threshold: float, turning_counts: bool = False) -> float:
    """Isaac Lab's feet_air_time_positive_biped: min(t_mode_i, threshold) in single stance, else 0.

    t_mode_i is foot i's time in its current mode (contact time if in contact, else air time); the
    reward is the smaller of the two feet's, only while exactly one foot touches and ||v_cmd_xy|| > 0.1
    (``turning_counts``: ``||v_cmd_xy|| + |w_cmd_z| > 0.1``, mjlab's gate for its gait terms, so stepping
    is paid while turning in place too).
    """
    if turning_counts:
        moves = float(np.linalg.norm(s.command[:2])) + abs(float(s.command[2])) > 0.1
    else:
        moves = _command_moves(s.command[:2])
    if sum(bool(c) for c in s.contacts) != 1 or not moves:
        return 0.0
    in_mode_time = [t_contact if c else t_air for c, t_contact, t_air in zip(s.contacts, s.contact_time, s.air_time)]
    return float(min(min(in_mode_time), threshold))


def undesired_contacts(s, threshold: float) -> float:
    """sum_j 1[F_j > threshold] over the undesired geoms' contact-force magnitudes."""
    return float((s.undesired_contact_forces > threshold).sum())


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
