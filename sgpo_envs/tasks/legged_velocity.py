"""Legged velocity tracking on MuJoCo (the paper's Unitree G1 task; H1; Spot for ANYmal-D), Gymnasium MujocoEnv conventions.

Policy at 50 Hz: the action a (one entry per actuated joint, in [-action_bound, action_bound]) sets
joint-position targets q_default + action_scale * a, tracked by the model's position actuators (PD:
kp from the actuators, damping from the joints). Commands (v_x, v_y, w_z) come from the spec's command
generator (``sgpo_envs.tasks.commands.VelocityCommands``: resampling interval, standing, turning-in-place and
heading commands) unless held fixed; ``set_command`` sets them from outside (values outside the configured
ranges are rejected with a ValueError). Episodes last 20 s (1,000 steps,
a TimeLimit) and terminate when the base falls.

Observation (float32): the spec's observation terms (``sgpo_envs.tasks.observations``, one record each), in this order::

    base angular velocity (gyro, base frame)         3
    projected gravity (base frame)                    3
    base linear velocity (base frame)                 3
    command (v_x, v_y, w_z)                           3
    joint positions - default                         n_joints
    joint velocities                                  n_joints
    previous action                                   n_joints
    gait phase (cos, sin) per foot                    2 * n_feet
    height scan (rough tasks only)                    187: base z - terrain z - 0.5, clipped to [-1, 1], on
                                                      a 1.6 m x 1.0 m yaw-aligned grid every 0.1 m

G1: 29 joints -> 103 dims (legs-only G1: the 12 leg joints, the others held at the default pose,
-> 52); H1 flat: 19 joints -> 73 dims, H1 rough: 260; Spot: 12 joints and 4 feet -> 56
dims; Go1 rough: 12 joints, 4 feet -> 243 dims. The paper's Isaac Lab versions have no gait phase and
Isaac Lab's own base-velocity and gyro sensors; otherwise the layout follows Isaac Lab's velocity tasks.

Rough tasks: the base height for the fall check is measured above the terrain under the base, and an
episode is truncated (``info["out_of_terrain"]``, not a failure) when the base leaves the height field.

Reward: the weighted sum of the robot's terms, each one record (function, weight, params) in its spec's
``rewards`` (G1: the paper's 19 terms, table "Reward terms, formulae, and coefficients"; H1: Isaac Lab's H1
flat terms; quadrupeds: Isaac Lab's velocity-task terms), each scaled by the policy step dt as Isaac Lab
does; ``info["reward_terms"]`` holds every weighted term. A term with a ``group`` parameter acts on the
spec's joint group of that name. The robots and their reward terms live in ``sgpo_envs.tasks.robots``; to
change a task's reward, ``replace`` its spec's ``rewards``.
"""

import math
from dataclasses import replace
from functools import cached_property
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.envs.mujoco import MujocoEnv

from sgpo_envs.tasks import rewards
from sgpo_envs.tasks.actions import checked_action
from sgpo_envs.tasks.events import with_params
from sgpo_envs.tasks.robots import ROBOTS, LeggedSpec
from sgpo_envs.tasks.symmetry import SignedPermutation, feet_mirror, joint_mirror
from sgpo_envs.tasks.terrain import HeightScanner, add_height_field

BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
NO_FORCES = np.zeros(0)


def _contiguous(addresses: np.ndarray, array: str) -> slice:
    """The actuated joints' addresses in qpos or qvel as one slice (so reading them is a view, not a copy)."""
    if not np.array_equal(addresses, np.arange(addresses[0], addresses[0] + len(addresses))):
        raise ValueError(
            f"the actuated joints must be contiguous and in actuator order in {array}; got addresses {addresses.tolist()}"
        )
    return slice(int(addresses[0]), int(addresses[0]) + len(addresses))


class StepState:
    """What the reward terms read from the state after one step (n = n_joints, f = n_feet).

    The derived quantities are computed on first use, once per step, and only when one of the robot's terms
    reads them. Base and per-foot quantities are lists of Python floats (see ``rewards``).
    """

    def __init__(self, env: "LeggedVelocityEnv", action: np.ndarray, terminated: bool):
        self.env = env
        self.action = action  # this step's action, (n,)
        self.last_action = env.last_action  # the previous step's action, (n,)
        self.terminated = terminated  # the step ended the episode by a fall
        self.command = env.command  # (v_x, v_y, w_z), (3,)
        # every sensor as one list: one conversion costs less than one fancy-index gather, the readers index it
        self.sensors = env._sensordata.tolist()
        self.contacts = env._foot_contacts(self.sensors)  # whether each foot touches the floor, f entries
        self.q = env._joint_pos  # joint positions, (n,)
        self.joint_velocity = env._joint_vel  # (n,)
        self.joint_acc = env._joint_acc  # (n,)
        self.actuator_force = env._actuator_force  # joint torques, (n,)
        self.gyro = self.sensors[env.gyro_slice]  # base angular velocity, base frame, 3
        self.velocity = self.sensors[env.local_velocity_slice]  # base linear velocity, base frame, 3
        self.rotation = env._base_rotation.tolist()  # base rotation matrix R, row-major, 9

    # per-foot times after this step's contacts are counted (the env updates them between the step and the terms)
    @property
    def air_time(self) -> list[float]:
        """Each foot's time in the air (0 in contact), f entries."""
        return self.env.air_time

    @property
    def contact_time(self) -> list[float]:
        """Each foot's time in contact (0 in the air), f entries."""
        return self.env.contact_time

    @property
    def landing_air_time(self) -> list[float]:
        """The air time of the feet that touch down this step, else 0, f entries."""
        return self.env.landing_air_time

    @cached_property
    def yaw_frame_velocity(self) -> tuple[float, float]:
        """Base linear velocity (v_x, v_y) in the heading (yaw-only) frame."""
        return self.env._yaw_frame_velocity_xy()

    @cached_property
    def world_yaw_rate(self) -> float:
        """World-frame yaw rate w_z."""
        return self.env._world_yaw_rate()

    @cached_property
    def base_height(self) -> float:
        """Base height above the terrain under the base (m)."""
        return self.env._base_height_above_terrain()

    @cached_property
    def foot_speed(self) -> list[float]:
        """Feet's planar world speeds ||v_foot_xy||, f entries."""
        sensors = self.sensors
        return rewards.planar_speed([(sensors[i], sensors[i + 1]) for i in self.env.foot_velocity_addresses])

    @cached_property
    def foot_height(self) -> list[float]:
        """Feet sites' world heights z, f entries."""
        return self.env._site_xpos[self.env.feet_site_ids, 2].tolist()

    @cached_property
    def foot_phases(self) -> list[float]:
        """Each foot's gait phase in [0, 1), f entries."""
        return rewards.gait_phases(self.env.phase, self.env.gait_offsets)

    @cached_property
    def undesired_contact_forces(self) -> np.ndarray:
        """Force magnitudes of the contacts that touch an undesired geom, (n_contacts_found,)."""
        return self.env._undesired_contact_forces()

    @cached_property
    def limit_violation(self) -> np.ndarray:
        """How far each joint is past its limits, (n,)."""
        return rewards.dof_pos_limit_violation(self.q, self.env.joint_lower, self.env.joint_upper)

    @cached_property
    def group_deviation(self) -> dict[str, float]:
        """||q - q_default||_1 per joint group."""
        values = rewards.l1_deviation(self.q, self.env.default_joint_pos, self.env.group_membership)
        return dict(zip(self.env.joint_groups, values.tolist()))

    @cached_property
    def group_limit_violation(self) -> dict[str, float]:
        """limit_violation summed per joint group."""
        return dict(zip(self.env.joint_groups, (self.limit_violation @ self.env.group_membership).tolist()))


def _task_spec(robot: "str | LeggedSpec", command_curriculum: bool, command_params: dict[str, Any]) -> LeggedSpec:
    """The spec a task runs: the named (or given) robot's, its command generator as the task's arguments change it."""
    if isinstance(robot, str) and robot not in ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; choose one of {sorted(ROBOTS)} or pass a LeggedSpec")
    spec = ROBOTS[robot]() if isinstance(robot, str) else robot
    commands = spec.commands
    if not command_curriculum:  # the full ranges from the start (stage 2 on a generator trained to them, evaluation)
        commands = replace(commands, curriculum=None)
    try:
        commands = commands.with_params(command_params)
    except ValueError as error:
        raise ValueError(f"{spec.name}: {error}") from None
    return spec if commands == spec.commands else replace(spec, commands=commands)


class LeggedVelocityEnv(MujocoEnv):
    """Velocity tracking for a legged robot described by a :class:`LeggedSpec`.

    :param robot: a name in ``ROBOTS`` ("G1", "H1", "H1-rough", "Spot", "Go1-rough", ...) or a :class:`LeggedSpec`
    :param resample_commands: draw commands from the spec's generator; False holds them
        fixed (set them with ``set_command`` or ``reset(options={"command": (vx, vy, wz)})``)
    :param command_curriculum: follow the generator's ``CommandCurriculum`` (if it has one); False samples its full
        ranges from the start
    :param events: the names of the spec's events (``sgpo_envs.tasks.events``) to run; None: all of them
    :param event_params: per event name, parameters that replace the spec's (mjlab's per-task overrides of a term), e.g.
        ``{"push_robot": {"velocity_range": {"x": (-1.0, 1.0), "y": (-1.0, 1.0)}}}``: mjlab's rough-task pushes
    :param command_params: fields of the spec's command generator that replace its own, e.g.
        ``{"turn_in_place_share": 0.4}`` (``VelocityCommands.with_params``)
    :param noise_scale: the spec's observation noise ranges times this (0: clean observations)
    :param render_mode: ``"rgb_array"`` works headless with ``MUJOCO_GL=egl``
    """

    observation_space: spaces.Box
    action_space: spaces.Box

    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 50}  # noqa: RUF012  (Gymnasium declares it an instance attribute)

    def __init__(
        self,
        robot: "str | LeggedSpec" = "G1",
        resample_commands: bool = True,
        command_curriculum: bool = True,
        events: "list[str] | tuple[str, ...] | None" = None,
        event_params: "dict[str, dict[str, Any]] | None" = None,
        command_params: "dict[str, Any] | None" = None,
        noise_scale: float = 1.0,
        render_mode: str | None = None,
        **kwargs: Any,
    ):
        self.robot = _task_spec(robot, command_curriculum, command_params or {})
        unknown = sorted(set(events or ()) - set(self.robot.events))
        if unknown:
            raise ValueError(f"{self.robot.name}: unknown event(s) {unknown}; its events: {sorted(self.robot.events)}")
        if not (isinstance(noise_scale, (int, float)) and math.isfinite(noise_scale) and noise_scale >= 0):
            raise ValueError(f"noise_scale must be a finite number >= 0, got {noise_scale!r}")
        event_params = event_params or {}
        self.events = {
            name: with_params(term, name, event_params.get(name, {}))
            for name, term in self.robot.events.items()
            if events is None or name in events
        }
        unknown = sorted(set(event_params) - set(self.events))
        if unknown:
            raise ValueError(
                f"{self.robot.name}: event_params name event(s) {unknown} it does not run; it runs {sorted(self.events)}"
            )
        self.noise_scale = float(noise_scale)
        self._started = False  # startup events run at the first reset
        self._event_clock: dict[str, float] = {}  # interval event -> seconds until it fires
        self.resample_commands = resample_commands
        self._policy_dt = self.robot.physics_dt * self.robot.frame_skip  # MujocoEnv.dt reads model.opt at each call
        if "camera_id" not in kwargs and "camera_name" not in kwargs:  # Gymnasium's own default is a free camera
            kwargs["camera_name"] = self.robot.tracking_camera  # that stays where the robot started
        camera = kwargs["camera_name"] if "camera_id" not in kwargs else None
        super().__init__(
            str(self.robot.scene),
            self.robot.frame_skip,
            observation_space=None,
            render_mode=render_mode,
            default_camera_config={"distance": 3.0, "elevation": -20.0},
            **kwargs,
        )
        model = self.model
        if camera is not None and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            raise ValueError(f"{self.robot.name}: the scene has no camera {camera!r} to render through")
        key = model.key(self.robot.keyframe)
        self.default_qpos = key.qpos.copy()
        self.n_joints = self.robot.policy_joints or model.nu  # the joints the policy commands (and observes)
        if not 1 <= self.n_joints <= model.nu:
            raise ValueError(
                f"{self.robot.name}: policy_joints must be in [1, {model.nu}] (the model's actuators), got "
                f"{self.robot.policy_joints}"
            )
        for actuator in range(model.nu):
            joint = model.actuator_trnid[actuator, 0]
            gains = next((kp_kd for part, kp_kd in self.robot.actuator_gains.items() if part in model.joint(joint).name), None)
            if gains is not None:
                model.actuator_gainprm[actuator, 0], model.actuator_biasprm[actuator, 1] = gains[0], -gains[0]
                model.dof_damping[model.jnt_dofadr[joint]] = gains[1]
        joint_ids = model.actuator_trnid[: self.n_joints, 0]
        self.qpos_index = _contiguous(model.jnt_qposadr[joint_ids], "qpos")
        self.qvel_index = _contiguous(model.jnt_dofadr[joint_ids], "qvel")
        self.default_joint_pos = self.default_qpos[self.qpos_index].copy()
        # every actuator's target at rest: the policy's joints' default, and the held joints' for good
        self.default_ctrl = self.default_qpos[model.jnt_qposadr[model.actuator_trnid[:, 0]]].copy()
        self.joint_lower, self.joint_upper = model.jnt_range[joint_ids].T
        self.joint_names = [model.joint(j).name for j in joint_ids]  # in actuator (= action) order
        self.joint_groups = {
            group: np.array([i for i, name in enumerate(self.joint_names) if any(part in name for part in parts)], dtype=int)
            for group, parts in self.robot.joint_groups.items()
        }
        # (n_joints, n_groups) 0/1: one product gives every group's deviation (and limit violation) per step
        self.group_membership = np.zeros((self.n_joints, len(self.joint_groups)))
        for k, joints in enumerate(self.joint_groups.values()):
            self.group_membership[joints, k] = 1.0
        # name lookups through data.sensor(name) cost more than the physics step: resolve them once
        self.sensor_slices = {
            model.sensor(i).name: slice(model.sensor_adr[i], model.sensor_adr[i] + model.sensor_dim[i])
            for i in range(model.nsensor)
        }
        self.contact_addresses = [
            [self.sensor_slices[name].start for name in foot] for foot in self.robot.foot_contact_sensors
        ]
        self.foot_velocity_addresses = [
            self.sensor_slices[name].start for name in self.robot.foot_velocity_sensors
        ]  # v_x; v_y next
        self.gyro_slice = self.sensor_slices[self.robot.gyro_sensor]
        self.local_velocity_slice = self.sensor_slices[self.robot.local_velocity_sensor]
        self.base_id = model.body(self.robot.base_body).id
        self.feet_site_ids = np.array([model.site(name).id for name in self.robot.feet_sites])
        # Views into MjData made once: each MjData attribute read costs about as much as the arithmetic done on it,
        # and MujocoEnv resets and sets the state in place, so the views stay valid
        data = self.data
        self._joint_pos, self._joint_vel, self._joint_acc = (
            data.qpos[self.qpos_index],
            data.qvel[self.qvel_index],
            data.qacc[self.qvel_index],
        )
        self._base_position, self._base_rotation = data.xpos[self.base_id], data.xmat[self.base_id]  # (3,), (9,) row-major
        self._base_velocity = data.qvel[0:6]  # free joint: world-frame linear, then base-frame angular velocity
        self._gyro, self._local_velocity = data.sensordata[self.gyro_slice], data.sensordata[self.local_velocity_slice]
        self._sensordata, self._site_xpos = data.sensordata, data.site_xpos
        self._actuator_force, self._ctrl = (
            data.actuator_force[: self.n_joints],
            data.ctrl[: self.n_joints],
        )  # the policy's joints
        self._warning_counts = data.warning.number
        self.undesired_geom_mask = np.zeros(model.ngeom, dtype=bool)
        self.undesired_geom_mask[list(self._undesired_geoms())] = True
        self.gait_offsets = list(self.robot.gait_offsets)
        self.commands = self.robot.commands
        self.command_low, self.command_high = self.commands.low, self.commands.high
        # (3, 2) low and high of (v_x, v_y, w_z) the generator samples within: a curriculum widens them
        self.command_ranges = np.array(self.commands.start_ranges, dtype=np.float64)
        self.curriculum_earned = {term: 0.0 for term in self._curriculum_terms()}  # this episode's S_k per gating term
        self.curriculum_scores: dict[str, list[float]] = {term: [] for term in self.curriculum_earned}  # since judged
        self.episode_s = 0.0
        bound = self.robot.action_bound
        self.action_space = spaces.Box(-bound, bound, shape=(self.n_joints,), dtype=np.float32)
        self.scanner = HeightScanner(model)
        # every episode starts at the keyframe's (x, y), facing +x: lifted by the highest terrain under the scan grid
        self.start_lift = float(self.scanner.height_at(self.scanner.points(self.default_qpos[:3], 0.0)).max())
        self.observation_terms = list(self.robot.observations.values())
        self.observation_slices, start = {}, 0  # term name -> where it lies in the observation vector
        for name, term in self.robot.observations.items():
            self.observation_slices[name] = slice(start, start + term.size(self))
            start += term.size(self)
        obs_dim = start
        unknown = sorted(set(self.robot.observation_noise) - set(self.observation_slices))
        if unknown:
            raise ValueError(f"{self.robot.name}: observation noise for terms it does not observe: {unknown}")
        self.observation_noise = (
            [(self.observation_slices[name], noise) for name, noise in self.robot.observation_noise.items()]
            if self.noise_scale > 0
            else []
        )
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(obs_dim,), dtype=np.float32)
        self.command = np.zeros(3)
        self._reset_events: dict[str, Any] = {}
        self.heading_target: float | None = None  # world-frame target heading of a heading command
        self.command_hold_s = self.commands.resample_s[0]  # time the current command is held
        self.last_action = np.zeros(self.n_joints)
        self.phase = 0.0
        self.elapsed = 0.0
        self._reset_air_time()
        self._check_reward_terms()

    def _reset_air_time(self) -> None:
        n_feet = len(self.robot.feet_sites)
        self.air_time, self.landing_air_time, self.contact_time = [0.0] * n_feet, [0.0] * n_feet, [0.0] * n_feet
        self.last_contacts = [True] * n_feet

    def _undesired_geoms(self) -> set[int]:
        """The spec's named geoms, or (None) every colliding robot geom that is not a foot."""
        model = self.model
        if self.robot.undesired_contact_geoms is not None:
            return {model.geom(name).id for name in self.robot.undesired_contact_geoms}
        feet = {model.geom(name).id for name in self.robot.feet_sites}
        return {
            g
            for g in range(model.ngeom)
            if model.geom_bodyid[g] != 0 and g not in feet and (model.geom_contype[g] or model.geom_conaffinity[g])
        }

    def _initialize_simulation(self):
        spec = mujoco.MjSpec.from_file(self.fullpath)
        if self.robot.terrain is not None:
            add_height_field(spec, self.robot.terrain)
        model = spec.compile()
        model.opt.timestep = self.robot.physics_dt
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)  # as MujocoEnv: grow the offscreen buffer
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        return model, mujoco.MjData(model)

    @property
    def dt(self) -> float:
        """Policy step in seconds: frame_skip physics steps of ``physics_dt``."""
        return self._policy_dt

    # ----- left-right symmetry (sgpo_envs.tasks.symmetry) -----

    @cached_property
    def joint_mirror(self) -> SignedPermutation:
        """The mirror map of the policy's joints (positions, velocities, actions), read at the default pose."""
        data = mujoco.MjData(self.model)
        data.qpos[:] = self.default_qpos
        data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)  # upright, facing +x: the sagittal plane is the world's xz plane
        mujoco.mj_forward(self.model, data)
        mirror = joint_mirror(self.model, data, self.model.actuator_trnid[: self.n_joints, 0])
        if not np.allclose(mirror(self.default_joint_pos), self.default_joint_pos, atol=1e-6):
            raise ValueError(f"{self.robot.name}: the default pose is not its own mirror image")
        return mirror

    @cached_property
    def feet_mirror(self) -> np.ndarray:
        """For each foot, the position of its mirror partner among ``robot.feet_sites``."""
        return feet_mirror(self.robot.feet_sites)

    def symmetry(self) -> dict[str, np.ndarray]:
        """The task's left-right mirror maps as signed permutations ``x -> sign * x[index]``: ``observation_index``,
        ``observation_sign`` (over the observation vector), ``action_index``, ``action_sign`` (over the action), the
        protocol ``sgpo_sb3.MirrorAugmentation`` reads. A ValueError names an observation term without a mirror."""
        parts = []
        for name, term in self.robot.observations.items():
            if term.mirror is None:
                raise ValueError(f"{self.robot.name}: observation term {name!r} has no mirror map")
            parts.append(term.mirror(self))
        observation = SignedPermutation.concatenate(parts)
        return {
            "observation_index": observation.index,
            "observation_sign": observation.sign,
            "action_index": self.joint_mirror.index,
            "action_sign": self.joint_mirror.sign,
        }

    # ----- commands (for a high-level planner) -----

    def set_command(self, v_x: float, v_y: float, w_z: float) -> np.ndarray:
        """Set the velocity command and return the current observation with it (for the policy's next step);
        values outside the configured ranges raise a ValueError."""
        command = np.array([v_x, v_y, w_z], dtype=np.float64)
        if not np.all(np.isfinite(command)) or np.any(command < self.command_low) or np.any(command > self.command_high):
            raise ValueError(f"command {tuple(command.tolist())} outside the ranges {self.commands.ranges} (v_x, v_y, w_z)")
        self.command = command
        self.heading_target = None
        return self._get_obs()

    def _sample_command(self) -> None:
        """Draw the next command and the time it is held."""
        ranges = None if self.commands.curriculum is None else self.command_ranges
        self.command, self.heading_target = self.commands.sample(self.np_random, self._base_yaw(), ranges)
        self.command_hold_s = self.commands.interval(self.np_random)

    # ----- command curriculum (sgpo_envs.tasks.commands.CommandCurriculum) -----

    def _curriculum_terms(self) -> list[str]:
        curriculum = self.commands.curriculum
        if curriculum is None:
            return []
        missing = sorted(set(curriculum.terms) - set(self.robot.rewards))
        if missing:
            raise ValueError(f"{self.robot.name}: the command curriculum is gated by reward terms it lacks: {missing}")
        return sorted(set(curriculum.terms))

    def _end_curriculum_episode(self) -> None:
        """Score the episode that just ended, judge each full window (widening the ranges it earns), start the next
        episode's sums."""
        curriculum = self.commands.curriculum
        if curriculum is None or self.episode_s <= 0.0:
            return
        steps = self.spec.max_episode_steps if self.spec is not None else None
        time_limit_s = steps * self.dt if steps else self.episode_s
        for term, earned in self.curriculum_earned.items():
            recent = self.curriculum_scores[term]
            recent.append(earned / (time_limit_s * self.robot.rewards[term].weight))
            del recent[: -curriculum.window]
        limits = np.array(self.commands.ranges)
        self.command_ranges, judged = curriculum.promoted(self.command_ranges, limits, self.curriculum_scores)
        for term in judged:
            self.curriculum_scores[term] = []
        self.curriculum_earned = dict.fromkeys(self.curriculum_earned, 0.0)
        self.episode_s = 0.0

    def curriculum_state(self) -> dict[str, Any] | None:
        """What a resumed training needs to continue the curriculum (JSON data; None without a curriculum): the
        current command ranges and each gating term's episode scores since it was last judged. ``sgpo train`` records
        it in each checkpoint's manifest."""
        if self.commands.curriculum is None:
            return None
        return {
            "command_ranges": self.command_ranges.tolist(),
            "scores": {k: list(v) for k, v in self.curriculum_scores.items()},
        }

    def set_curriculum_state(self, state: dict[str, Any]) -> None:
        """Continue the curriculum from ``curriculum_state()``'s record (ranges inside the full ones and scores of
        this task's gating terms, else a ValueError)."""
        ranges = np.array(state["command_ranges"], dtype=np.float64)
        limits = np.array(self.commands.ranges)
        if ranges.shape != (3, 2) or np.any(ranges[:, 0] < limits[:, 0]) or np.any(ranges[:, 1] > limits[:, 1]):
            raise ValueError(f"{self.robot.name}: curriculum ranges {ranges.tolist()} outside {self.commands.ranges}")
        scores = state.get("scores", {})
        if set(scores) - set(self.curriculum_scores):
            raise ValueError(f"{self.robot.name}: curriculum scores for terms it is not gated by: {sorted(scores)}")
        self.command_ranges = ranges
        self.curriculum_scores = {term: [float(v) for v in scores.get(term, [])] for term in self.curriculum_scores}

    # ----- state -----

    def _projected_gravity(self) -> np.ndarray:
        """R^T (0, 0, -1): minus the last row of the base rotation matrix."""
        return -self._base_rotation[6:9]

    def _yaw_frame_velocity_xy(self) -> tuple[float, float]:
        """Base linear velocity in the heading (yaw-only) frame: R_z(-yaw) v_world_xy."""
        yaw = self._base_yaw()
        vx, vy = self._base_velocity[0:2].tolist()  # a free joint's linear velocity is in the world frame
        cos, sin = math.cos(yaw), math.sin(yaw)
        return cos * vx + sin * vy, -sin * vx + cos * vy

    def _world_yaw_rate(self) -> float:
        """World-frame w_z: the last row of the base rotation times the base-frame angular velocity."""
        r20, r21, r22 = self._base_rotation[6:9].tolist()
        w_x, w_y, w_z = self._base_velocity[3:6].tolist()
        return r20 * w_x + r21 * w_y + r22 * w_z

    def _base_yaw(self) -> float:
        rotation = self._base_rotation  # row-major 3x3: R[1, 0] at 3, R[0, 0] at 0
        return math.atan2(rotation[3], rotation[0])

    def _foot_contacts(self, sensors: list[float] | None = None) -> list[bool]:
        """Whether each foot touches the floor: any of its contact sensors found a contact (``sensors``:
        ``data.sensordata`` as a list, if already read)."""
        sensors = self._sensordata.tolist() if sensors is None else sensors
        return [max([sensors[i] for i in foot]) > 0.0 for foot in self.contact_addresses]

    def _undesired_contact_forces(self) -> np.ndarray:
        """Force magnitudes of the contacts that touch an undesired geom, (n_contacts_found,)."""
        touching = self.undesired_geom_mask[self.data.contact.geom]  # (n_contacts, 2)
        if not touching.any():  # the common case: one check instead of the per-contact work
            return NO_FORCES
        found = np.flatnonzero(touching.any(axis=1))
        forces, wrench = np.zeros(len(found)), np.zeros(6)
        for k, index in enumerate(found):
            mujoco.mj_contactForce(self.model, self.data, index, wrench)
            forces[k] = math.sqrt(wrench[0] ** 2 + wrench[1] ** 2 + wrench[2] ** 2)
        return forces

    def _base_height_above_terrain(self) -> float:
        x, y, z = self._base_position.tolist()
        return float(z - self.scanner.height_under(x, y))

    def _get_obs(self) -> np.ndarray:
        """The spec's observation terms in order, as one float32 vector, each noisy term with its noise added."""
        observation = np.concatenate([term.func(self) for term in self.observation_terms], dtype=np.float32)
        for where, noise in self.observation_noise:
            observation[where] += noise.sample(self.np_random, where.stop - where.start, self.noise_scale)
        return observation

    # ----- events (sgpo_envs.tasks.events) -----

    def _run_events(self, mode: str) -> dict[str, Any]:
        """Run the events of ``mode`` (interval: those whose clock ran out, each clock then drawn again); their records."""
        fired = {}
        for name, term in self.events.items():
            if term.mode != mode:
                continue
            if mode == "interval":
                self._event_clock[name] -= self.dt
                if self._event_clock[name] > 0:
                    continue
                self._event_clock[name] = term.next_interval(self.np_random)
            rng = self.np_random
            if mode == "startup":  # its own stream of the first seed, so later seeded resets replay alike
                seeds = self.np_random.bit_generator.seed_seq
                assert isinstance(seeds, np.random.SeedSequence)  # Gymnasium seeds its generator with one
                rng = np.random.Generator(np.random.PCG64(seeds.spawn(1)[0]))
            fired[name] = term(self, rng)
        return fired

    def _check_reward_terms(self) -> None:
        """Every term's joint group exists (a typo in a group name would otherwise fail at the first step)."""
        for name, term in self.robot.rewards.items():
            group = term.params.get("group")
            if group is not None and group not in self.joint_groups:
                raise ValueError(
                    f"{self.robot.name}: reward term {name!r} names joint group {group!r}; groups: {sorted(self.joint_groups)}"
                )

    def step_state(self, action: np.ndarray, terminated: bool = False) -> StepState:
        """What the reward terms read after a step with ``action`` (which ended the episode by a fall when
        ``terminated``)."""
        return StepState(self, action, terminated)

    def reward_terms(self, action: np.ndarray, terminated: bool = False) -> dict[str, float]:
        """The unweighted value of each of the robot's reward terms in the current state (arguments as ``step_state``)."""
        state = self.step_state(action, terminated)
        return {name: term(state) for name, term in self.robot.rewards.items()}

    def _update_air_time(self, contacts: list[bool]) -> None:
        """Per-foot time in the air and in contact; ``landing_air_time`` holds the air time of feet touching
        down this step (else 0)."""
        dt, air_time = self.dt, self.air_time
        self.landing_air_time = [
            t + dt if c and not last else 0.0 for t, c, last in zip(air_time, contacts, self.last_contacts)
        ]
        self.air_time = [0.0 if c else t + dt for t, c in zip(air_time, contacts)]
        self.contact_time = [t + dt if c else 0.0 for t, c in zip(self.contact_time, contacts)]
        self.last_contacts = contacts

    def _fallen(self) -> bool:
        # projected gravity g_z = -R[2, 2] > -0.5: tilted by more than 60 degrees
        return bool(self._base_height_above_terrain() < self.robot.termination_height or self._base_rotation[8] < 0.5)

    def _diverged(self) -> bool:
        """MuJoCo silently resets a simulation whose accelerations blow up; catch it and end the episode."""
        counts = self._warning_counts  # a view: reset in place
        diverged = counts[BADQACC] > 0
        counts[BADQACC] = 0
        return bool(diverged)

    def step(self, action: np.ndarray):
        action = checked_action(action, self.action_space)
        # MujocoEnv.do_simulation without its second shape check and mj_rnePostConstraint (no term reads
        # cacc or cfrc_*): the same physics work as the raw control-step rate of bench_tasks.py
        np.multiply(action, self.robot.action_scale, out=self._ctrl)  # ctrl = q_default + scale * a, in place
        self._ctrl += self.default_joint_pos
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        dt = self.dt
        self.elapsed += dt
        self.phase = (self.phase + self.robot.gait_frequency * dt) % 1.0
        diverged = self._diverged()
        terminated = diverged or self._fallen()
        state = self.step_state(action, terminated)
        self._update_air_time(state.contacts)  # before the terms: the air-time terms read this step's times
        weighted = {name: term.weight * term(state) * dt for name, term in self.robot.rewards.items()}
        fired = self._run_events("interval") if self.events else {}
        for term in self.curriculum_earned:
            self.curriculum_earned[term] += weighted[term]
        self.episode_s += dt
        self.last_action = action
        out_of_terrain = not self.scanner.contains(self._base_position[:2])
        info = {**self._info(weighted), "simulation_diverged": diverged, "out_of_terrain": out_of_terrain}
        if fired:
            info["events"] = fired
        if self.resample_commands and self.elapsed >= self.command_hold_s:
            self._sample_command()
            self.elapsed = 0.0
        elif self.heading_target is not None:  # a heading command: w_z follows the heading error each step
            self.command[2] = self.commands.heading_rate(self.heading_target, self._base_yaw(), tuple(self.command_ranges[2]))
        if self.render_mode == "human":
            self.render()
        return self._get_obs(), float(sum(weighted.values())), terminated, out_of_terrain and not terminated, info

    def _info(self, weighted_terms: dict[str, float] | None = None) -> dict[str, Any]:
        return {
            "base_position": self._base_position.copy(),
            "base_yaw": self._base_yaw(),
            "command": self.command.copy(),
            "reward_terms": weighted_terms or {},
        }

    def reset_model(self) -> np.ndarray:
        qpos = self.default_qpos.copy()
        qpos[self.qpos_index] += self.np_random.uniform(-0.05, 0.05, size=self.n_joints)
        qpos[2] += self.start_lift  # start above the terrain
        self.set_state(qpos, np.zeros(self.model.nv))
        self._reset_events = {}
        if self.events:
            if not self._started:
                self._reset_events.update(self._run_events("startup"))
            self._reset_events.update(self._run_events("reset"))
            mujoco.mj_forward(self.model, self.data)  # the reset events moved the base
            self._event_clock = {
                name: term.next_interval(self.np_random) for name, term in self.events.items() if term.mode == "interval"
            }
        self._started = True
        self.data.ctrl[:] = self.default_ctrl
        self.last_action = np.zeros(self.n_joints)
        self.phase, self.elapsed = 0.0, 0.0
        self._reset_air_time()
        self.heading_target = None
        self._end_curriculum_episode()
        if self.resample_commands:
            self._sample_command()
        return self._get_obs()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, _info = super().reset(seed=seed, options=options)
        if options and "command" in options:
            obs = self.set_command(*options["command"])
        info = self._info()
        if self._reset_events:
            info["events"] = self._reset_events
        return obs, info
