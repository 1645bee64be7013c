"""Franka Panda lifts a cube to a sampled target position (Isaac Lab's ``Isaac-Lift-Cube-Franka-v0`` on MuJoCo).

Model: MuJoCo Menagerie's Panda in MuJoCo Playground's single-cube scene (position actuators, kp
from the model), timestep 0.005 s, 4 substeps: 50 Hz. Isaac Lab's task definition otherwise:
arm joint-position targets q_default + s a (7 joints), a binary gripper (a_8 > 0 opens to 0.04,
else closes), cube reset within x +/- 0.1, y +/- 0.25 of (0.5, 0, table), target position
x in [0.4, 0.6], y in [-0.25, 0.25], z in [0.25, 0.5] resampled every 5 s, 5 s episodes,
"lifted" meaning 1.5 cm above the resting height (Isaac Lab's 0.04 m for its smaller cube),
termination when the cube drops below the table.

Action scale s: Isaac Lab's 0.5 in ``-v0``. Isaac Lab's RSL-RL runner does not clip the Gaussian's actions, so its
targets reach any joint angle; SB3 clips them to the Box [-1, 1], and from this scene's home pose 0.5 rad per joint
leaves much of the cube's reset range out of reach with the hand pointing down (the cube at (0.4, 0) needs ``|a|`` = 1.7
on one joint). ``-v1`` takes s = 1.0, which covers the cube and target ranges with ``|a|`` < 1
(``benchmarks/franka_reach.py`` prints the smallest ``|a|`` each needs).

Reach gate: ``-v2`` is ``-v1`` whose lifting and goal-tracking terms pay only once the gripper site has come within
1.2 cm of the cube's centre in the episode (latched until the reset; ``info["reached_object"]``), MuJoCo Playground's
``PandaPickCube`` gating of its ``box_target`` term (``reached_box``, the same 0.012 m, on this scene). Without it, at
8 envs SB3's PPO settles on hitting the cube into the air, which the lifting term pays without a grasp.

Delta action: ``-v3`` is ``-v2`` with MuJoCo Playground's ``PandaPickCube`` arm action on the same scene: each step
moves the arm's joint targets by s a from where they are (s = 0.04 rad, Playground's ``action_scale``), clipped to the
actuators' ranges, instead of setting them to q_default + s a. With ``-v2``'s targets PPO's Gaussian exploration
redraws every joint target each step (docs/results/robots/README.md has its std); a held grasp needs the targets to
stay put, which a delta action does at a = 0. The binary gripper is ``-v2``'s.

Observation (32, float32): joint positions - default (9: 7 arm + 2 fingers), joint velocities (9),
cube position in the robot base frame (3), target position (3), previous action (8). Isaac Lab's
has 36 dims (its command is a 7-D pose; the orientation part is unused by its rewards).

Reward (Isaac Lab weights, scaled by dt): reaching_object 1.0 * (1 - tanh(d_ee,cube / 0.1)),
lifting_object 15.0 * 1[z > 0.045], object_goal_tracking 16.0 (std 0.3), object_goal_tracking_fine
5.0 (std 0.05), action_rate -1e-4, joint_vel -1e-4. ``info["reward_terms"]`` holds the weighted terms.
"""

import math
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.envs.mujoco import MujocoEnv

from sgpo_envs.tasks import rewards
from sgpo_envs.tasks.actions import checked_action
from sgpo_envs.tasks.assets import playground_manipulation_scene

LIFT_REWARD_COEFFICIENTS = {
    "reaching_object": 1.0,
    "lifting_object": 15.0,
    "object_goal_tracking": 16.0,
    "object_goal_tracking_fine_grained": 5.0,
    "action_rate": -1e-4,
    "joint_vel": -1e-4,
}
ARM_JOINTS = 7
ACTION_SCALE = 0.5  # Isaac Lab's (-v0)
GRIPPER_OPEN, GRIPPER_CLOSED = 0.04, 0.0
CUBE_REST = np.array([0.5, 0.0, 0.03])  # Isaac Lab's (0.5, 0) on the table; this cube's half height is 0.03
MINIMAL_HEIGHT = 0.045  # Isaac Lab: 0.04 for a cube resting at ~0.025, i.e. lifted by ~1.5 cm
CUBE_RANGE = np.array([[-0.1, 0.1], [-0.25, 0.25]])
TARGET_RANGE = np.array([[0.4, 0.6], [-0.25, 0.25], [0.25, 0.5]])
TARGET_RESAMPLE_S = 5.0
SUCCESS_DISTANCE = 0.02  # m: the cube within 2 cm of the target is a success (read at the episode's end)
GATED_TERMS = ("lifting_object", "object_goal_tracking", "object_goal_tracking_fine_grained")


def _positive(value: Any) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value) and value > 0


class FrankaLiftEnv(MujocoEnv):
    """Lift a cube to a target position with a Franka Panda (see the module docstring)."""

    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 50}  # noqa: RUF012  (Gymnasium declares it an instance attribute)
    action_space: spaces.Box

    def __init__(
        self,
        action_scale: float = ACTION_SCALE,
        reach_gate: float | None = None,
        delta_action: bool = False,
        render_mode: str | None = None,
        **kwargs: Any,
    ):
        """
        :param action_scale: radians of arm joint target per unit of action (0.5 in ``-v0``, 1.0 in ``-v1``; with
            ``delta_action`` per step, 0.04 in ``-v3``)
        :param reach_gate: gripper-to-cube distance (m) that opens the lifting and goal-tracking terms for the rest of
            the episode (``-v2``: 0.012); None pays them from the start, as Isaac Lab does
        :param delta_action: the arm's targets move by ``action_scale * a`` from their current values each step (clipped
            to the actuators' ranges; ``-v3``) instead of being set to ``q_default + action_scale * a``
        """
        if not _positive(action_scale):
            raise ValueError(f"action_scale must be a finite number > 0, got {action_scale!r}")
        if reach_gate is not None and not _positive(reach_gate):
            raise ValueError(f"reach_gate must be a finite number > 0 or None, got {reach_gate!r}")
        if not isinstance(delta_action, bool):
            raise ValueError(f"delta_action must be True or False, got {delta_action!r}")
        self.action_scale = float(action_scale)
        self.delta_action = delta_action
        self.reach_gate = None if reach_gate is None else float(reach_gate)
        self.reached_object = reach_gate is None
        super().__init__(
            str(playground_manipulation_scene("franka_emika_panda", "mjx_single_cube.xml")),
            4,
            observation_space=None,
            render_mode=render_mode,
            default_camera_config={"distance": 1.8, "elevation": -25.0, "lookat": np.array([0.4, 0.0, 0.2])},  # type: ignore[dict-item]  # Gymnasium takes arrays here
            **kwargs,
        )
        model = self.model
        self.home = model.key("home")
        self.default_arm = self.home.qpos[:ARM_JOINTS].copy()
        self.default_joints = self.home.qpos[:9].copy()
        self.cube_qpos = model.jnt_qposadr[model.body("box").jntadr[0]]
        self.gripper_site = model.site("gripper").id
        self.cube_body = model.body("box").id
        self.base_body = model.body("link0").id
        self.mocap = model.body_mocapid[model.body("mocap_target").id]
        self.action_space = spaces.Box(-1.0, 1.0, shape=(ARM_JOINTS + 1,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(32,), dtype=np.float32)
        self.target = TARGET_RANGE.mean(axis=1)
        self.last_action = np.zeros(ARM_JOINTS + 1)
        self.elapsed = 0.0
        # views into MjData made once (as the legged tasks: an MjData attribute read costs as much as the math on it)
        data = self.data
        self._joint_pos, self._joint_vel = data.qpos[:9], data.qvel[:9]
        self._cube, self._gripper = data.xpos[self.cube_body], data.site_xpos[self.gripper_site]
        self._base_position, self._base_rotation = data.xpos[self.base_body], data.xmat[self.base_body].reshape(3, 3)
        self._arm_ctrl, self._ctrl = data.ctrl[:ARM_JOINTS], data.ctrl
        self._arm_low, self._arm_high = model.actuator_ctrlrange[:ARM_JOINTS].T.copy()

    def _cube_in_base_frame(self) -> np.ndarray:
        return self._base_rotation.T @ (self._cube - self._base_position)

    def _get_obs(self) -> np.ndarray:
        return np.concatenate(
            [
                self._joint_pos - self.default_joints,
                self._joint_vel,
                self._cube_in_base_frame(),
                self.target,
                self.last_action,
            ],
            dtype=np.float32,
        )

    def reward_terms(self, action: np.ndarray) -> dict[str, float]:
        """Unweighted reward terms in the current state (after a step with ``action``); the gated terms are 0 until
        the gripper has reached the cube (``reached_object``, always true without a reach gate)."""
        cube = self._cube.tolist()
        reach = math.dist(self._gripper.tolist(), cube)
        goal = math.dist(self.target.tolist(), cube)
        height = cube[2]
        terms = {
            "reaching_object": rewards.reaching(reach, std=0.1),
            "lifting_object": rewards.lifted(height, MINIMAL_HEIGHT),
            "object_goal_tracking": rewards.goal_tracking(height, goal, std=0.3, minimal_height=MINIMAL_HEIGHT),
            "object_goal_tracking_fine_grained": rewards.goal_tracking(height, goal, std=0.05, minimal_height=MINIMAL_HEIGHT),
            "action_rate": rewards.squared_norm(action - self.last_action),
            "joint_vel": rewards.squared_norm(self._joint_vel),
        }
        if not self.reached_object:
            for name in GATED_TERMS:
                terms[name] = 0.0
        return terms

    def _update_reach_gate(self) -> None:
        if self.reach_gate is not None and not self.reached_object:
            self.reached_object = math.dist(self._gripper.tolist(), self._cube.tolist()) < self.reach_gate

    def step(self, action: np.ndarray):
        action = checked_action(action, self.action_space)
        # MujocoEnv.do_simulation without mj_rnePostConstraint (no term reads cacc or cfrc_*), ctrl written in
        # place: arm targets q_default + scale * a (or the targets moved by scale * a), then the binary gripper
        if self.delta_action:
            self._arm_ctrl += self.action_scale * action[:ARM_JOINTS]
            np.clip(self._arm_ctrl, self._arm_low, self._arm_high, out=self._arm_ctrl)
        else:
            np.multiply(action[:ARM_JOINTS], self.action_scale, out=self._arm_ctrl)
            self._arm_ctrl += self.default_arm
        self._ctrl[ARM_JOINTS] = GRIPPER_OPEN if action[-1] > 0 else GRIPPER_CLOSED
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        dt = self.dt
        self.elapsed += dt
        self._update_reach_gate()
        weighted = {name: LIFT_REWARD_COEFFICIENTS[name] * value * dt for name, value in self.reward_terms(action).items()}
        self.last_action = action
        terminated = bool(self._cube[2] < -0.05)
        cube = self._cube.copy()
        info = {
            "reward_terms": weighted,
            "target": self.target.copy(),
            "cube_position": cube,
            "reached_object": self.reached_object,
            "is_success": bool(np.linalg.norm(cube - self.target) < SUCCESS_DISTANCE),  # SB3's and rl-zoo3's success key
        }
        if self.elapsed >= TARGET_RESAMPLE_S:
            self._sample_target()
        if self.render_mode == "human":
            self.render()
        return self._get_obs(), float(sum(weighted.values())), terminated, False, info

    def _sample_target(self) -> None:
        self.target = self.np_random.uniform(TARGET_RANGE[:, 0], TARGET_RANGE[:, 1])
        self.data.mocap_pos[self.mocap] = self.target
        self.elapsed = 0.0

    def reset_model(self) -> np.ndarray:
        qpos = self.home.qpos.copy()
        qpos[self.cube_qpos : self.cube_qpos + 2] = CUBE_REST[:2] + self.np_random.uniform(CUBE_RANGE[:, 0], CUBE_RANGE[:, 1])
        self.set_state(qpos, np.zeros(self.model.nv))
        self.data.ctrl[:] = self.home.ctrl
        self.last_action = np.zeros(ARM_JOINTS + 1)
        self.reached_object = self.reach_gate is None
        self._sample_target()
        return self._get_obs()
