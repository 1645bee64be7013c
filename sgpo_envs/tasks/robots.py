"""The legged robots of the velocity tasks: one LeggedSpec per robot (every robot-specific constant in one place) and
its reward as one RewardTerm per term (function, weight, params), as Isaac Lab's manager-based tasks write them."""

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

from sgpo_envs.tasks import rewards
from sgpo_envs.tasks.assets import PLAYGROUND_LOCOMOTION, asset_file, playground_humanoid_scene
from sgpo_envs.tasks.commands import CommandCurriculum, VelocityCommands
from sgpo_envs.tasks.events import (
    EventTerm,
    UniformNoise,
    push_by_adding_velocity,
    randomize_foot_friction,
    reset_base_pose,
)
from sgpo_envs.tasks.observations import ROUGH_VELOCITY_OBSERVATIONS, VELOCITY_OBSERVATIONS, ObservationTerm
from sgpo_envs.tasks.rewards import RewardTerm
from sgpo_envs.tasks.terrain import RoughTerrain

# One record per term: (function, weight, params). The paper's table "Reward terms, formulae, and coefficients" (G1).
G1_REWARDS = {
    "track_lin_vel_xy": RewardTerm(rewards.track_lin_vel_xy, 1.0, {"sigma": 0.5}),
    "track_ang_vel_z": RewardTerm(rewards.track_ang_vel_z, 0.5, {"sigma": 0.5}),
    "alive": RewardTerm(rewards.alive, 0.15),
    "base_linear_velocity": RewardTerm(rewards.base_linear_velocity, -2.0),
    "base_angular_velocity": RewardTerm(rewards.base_angular_velocity, -0.05),
    "joint_vel": RewardTerm(rewards.joint_vel, -0.001),
    "joint_acc": RewardTerm(rewards.joint_acc, -2.5e-7),
    "action_rate": RewardTerm(rewards.action_rate, -0.01),
    "dof_pos_limits": RewardTerm(rewards.dof_pos_limits, -5.0),
    "energy": RewardTerm(rewards.energy, -2e-5),
    "joint_deviation_arms": RewardTerm(rewards.joint_deviation, -0.1, {"group": "arms"}),
    "joint_deviation_waists": RewardTerm(rewards.joint_deviation, -1.0, {"group": "waists"}),
    "joint_deviation_legs": RewardTerm(rewards.joint_deviation, -1.0, {"group": "legs"}),
    "flat_orientation": RewardTerm(rewards.flat_orientation, -5.0),
    "base_height": RewardTerm(rewards.base_height, -10.0, {"target": 0.78}),
    "gait": RewardTerm(rewards.gait, 0.5, {"stance_fraction": 0.55}),
    "feet_slide": RewardTerm(rewards.feet_slide, -0.2),
    # this project's: the paper's exp(-sum_i (z_i - 0.1)^2 tanh(2 ||v_i||) / 0.05) less its value for still feet (1),
    # which paid a robot that stands its full weight (docs/experiments.md, "G1")
    "feet_clearance": RewardTerm(rewards.feet_clearance_shifted, 1.0, {"target": 0.1, "scale": 0.05}),
    "undesired_contacts": RewardTerm(rewards.undesired_contacts, -1.0, {"threshold": 1.0}),
}


# The humanoids' commands (G1's ranges; H1 narrows them to Isaac Lab's H1 ranges): mjlab's velocity tasks' resampling
# every 3-8 s, 10% standing and heading control at stiffness 0.5, plus this project's 20% of turning in place, so the
# commands a path planner sends at corners ((0, 0, w_z)) and on straights occur in training.
HUMANOID_COMMANDS = VelocityCommands(
    ranges=((-1.0, 1.0), (-0.5, 0.5), (-1.0, 1.0)),
    resample_s=(3.0, 8.0),
    standing_share=0.1,
    turn_in_place_share=0.2,
    heading_share=0.3,
    heading_stiffness=0.5,
)

# G1's: the same generator behind Unitree RL Lab's G1 command curriculum (its lin_vel_cmd_levels: ranges from
# +/-0.1 m/s widened by 0.1 m/s at both ends after each episode that earns 80% of the tracking term's weight per
# second); w_z starts at +/-0.2 rad/s, Unitree's G1 limit, and widens the same way (on track_ang_vel_z) up to the
# +/-1 rad/s a path planner's corners need.
G1_COMMANDS = replace(
    HUMANOID_COMMANDS, curriculum=CommandCurriculum(start=((-0.1, 0.1), (-0.1, 0.1), (-0.2, 0.2)), step=(0.1, 0.1, 0.1))
)


@dataclass(frozen=True, kw_only=True)
class LeggedSpec:
    """Everything robot-specific of a legged velocity task, in one place per robot.

    The defaults are MuJoCo Playground's timing (sim 0.004 s, control 0.02 s) and its joystick tasks' gait
    frequency and command period.
    """

    name: str
    scene: Path
    keyframe: str  # default pose (joint targets at a = 0)
    physics_dt: float = 0.004
    frame_skip: int = 5
    action_scale: float
    action_bound: float = 2.0
    base_body: str
    tracking_camera: str = "track"  # the scene's camera that follows the robot: rgb frames are rendered through it
    feet_sites: tuple[str, ...]
    foot_contact_sensors: tuple[tuple[str, ...], ...]  # per foot: touch sensors, any one found = contact
    foot_velocity_sensors: tuple[str, ...]
    gyro_sensor: str = "gyro"
    local_velocity_sensor: str = "local_linvel"
    joint_groups: dict[str, tuple[str, ...]] = field(default_factory=dict)  # group -> substrings of joint names
    undesired_contact_geoms: tuple[str, ...] | None = None  # None: every colliding robot geom except the feet
    gait_frequency: float = 1.25  # Hz
    gait_offsets: tuple[float, ...]
    commands: VelocityCommands  # the command generator: ranges, resampling, standing / turning / heading shares
    termination_height: float
    rewards: dict[str, RewardTerm]  # term name -> record
    terrain: RoughTerrain | None = None  # generated onto the scene's floor; None keeps the scene's own floor
    observations: dict[str, ObservationTerm] = field(default_factory=lambda: dict(VELOCITY_OBSERVATIONS))  # in order
    # DefaultPosePolicy's feedback gains K towards the default pose, per joint-name substring (others 0)
    default_pose_gains: dict[str, float] = field(default_factory=dict)
    # the policy commands (and observes) the model's first n actuators; the others hold the keyframe pose through
    # their own PD actuators. None: every actuator
    policy_joints: int | None = None
    # PD gains (kp, kd) of the position actuators, per joint-name substring (the first that matches), in place of the
    # model's: kp on the actuator, kd as the joint's damping (which MuJoCo integrates implicitly). Empty: the model's
    actuator_gains: dict[str, tuple[float, float]] = field(default_factory=dict)
    # events (pushes, start poses, friction) and additive noise per observation term (sgpo_envs.tasks.events)
    events: dict[str, EventTerm] = field(default_factory=dict)
    observation_noise: dict[str, UniformNoise] = field(default_factory=dict)


def g1_flat_spec() -> LeggedSpec:
    """Unitree G1 (29 joints), MuJoCo Menagerie model as MuJoCo Playground's feet-only flat scene.

    Sources: the scene's "knees_bent" keyframe and position actuators (kp 75 hips/knees/waist and
    shoulders, 20 ankle pitch, 2 ankle roll and wrists; joint damping from the model); MuJoCo
    Playground's G1 joystick task for the timing, command ranges and gait frequency; Isaac Lab's action
    scale 0.5; the paper for the reward terms (G1_REWARDS: target height 0.78, clearance 0.1; two changes there, stated).
    """
    return LeggedSpec(
        name="G1",
        scene=playground_humanoid_scene("g1", "scene_mjx_feetonly_flat_terrain.xml"),
        keyframe="knees_bent",
        action_scale=0.5,
        base_body="pelvis",
        feet_sites=("left_foot", "right_foot"),
        foot_contact_sensors=(("left_foot_floor_found",), ("right_foot_floor_found",)),
        foot_velocity_sensors=("left_foot_global_linvel", "right_foot_global_linvel"),
        gyro_sensor="gyro_pelvis",
        local_velocity_sensor="local_linvel_pelvis",
        # legs: hip roll and yaw, as Unitree RL Lab's G1 velocity task (whose weights the paper's table gives) has it
        joint_groups={"legs": ("hip_roll", "hip_yaw"), "waists": ("waist",), "arms": ("shoulder", "elbow", "wrist")},
        undesired_contact_geoms=(
            "left_thigh",
            "left_shin",
            "right_thigh",
            "right_shin",
            "left_hand_collision",
            "right_hand_collision",
        ),
        gait_offsets=(0.0, 0.5),
        commands=G1_COMMANDS,
        termination_height=0.4,
        rewards=dict(G1_REWARDS),
        # this project's: the model's gains do not hold the default pose on a = 0; DefaultPosePolicy adds these
        # (docs/experiments.md, "G1"; tests/envs/test_tasks.py, test_default_pose_policy_stands_a_full_episode)
        default_pose_gains={"hip": 4.0, "knee": 4.0, "ankle": 20.0, "waist": 2.0},
    )


def g1_legs_flat_spec() -> LeggedSpec:
    """G1 with the policy on its 12 leg joints (hips, knees, ankles): waist and arms hold the "knees_bent" pose through
    their own position actuators, as Unitree's 12-DoF G1 configurations have it. This project's adaptation of the
    paper's 29-joint G1 (docs/experiments.md: that one does not learn to walk within a CPU budget): the same scene,
    commands and reward terms, less the two that act on the held waist and arms."""
    return replace(
        g1_flat_spec(),
        name="G1-legs",
        policy_joints=12,
        joint_groups={"legs": ("hip_roll", "hip_yaw")},
        rewards={
            name: term for name, term in G1_REWARDS.items() if name not in ("joint_deviation_arms", "joint_deviation_waists")
        },
        default_pose_gains={"hip": 4.0, "knee": 4.0, "ankle": 20.0},
    )


# Isaac Lab's H1 flat velocity task (H1Rewards with the H1RoughEnvCfg and H1FlatEnvCfg overrides):
# undesired contacts, v_z and torque penalties off; air time weight 1.0 with threshold 0.6 s.
ISAAC_LAB_H1_REWARDS = {
    "termination": RewardTerm(rewards.termination, -200.0),
    "track_lin_vel_xy_yaw_frame": RewardTerm(rewards.track_lin_vel_xy_yaw_frame, 1.0, {"sigma": 0.5}),
    "track_ang_vel_z_world": RewardTerm(rewards.track_ang_vel_z_world, 1.0, {"sigma": 0.5}),
    "base_angular_velocity": RewardTerm(rewards.base_angular_velocity, -0.05),
    "joint_acc": RewardTerm(rewards.joint_acc, -1.25e-7),
    "action_rate": RewardTerm(rewards.action_rate, -0.005),
    "feet_air_time_biped": RewardTerm(rewards.feet_air_time_biped, 1.0, {"threshold": 0.6}),
    "feet_slide": RewardTerm(rewards.feet_slide, -0.25),
    "dof_pos_limits_ankles": RewardTerm(rewards.dof_pos_limits, -1.0, {"group": "ankles"}),
    "joint_deviation_hips": RewardTerm(rewards.joint_deviation, -0.2, {"group": "hips"}),
    "joint_deviation_arms": RewardTerm(rewards.joint_deviation, -0.2, {"group": "arms"}),
    "joint_deviation_torso": RewardTerm(rewards.joint_deviation, -0.1, {"group": "torso"}),
    "flat_orientation": RewardTerm(rewards.flat_orientation, -1.0),
}


def h1_flat_spec() -> LeggedSpec:
    """Unitree H1 (19 joints), MuJoCo Menagerie model as MuJoCo Playground's feet-only flat scene.

    Sources: the scene's "home" keyframe and position actuators (kp 800 legs, 400 torso and arms) and
    timestep 0.004 s; Isaac Lab's H1 flat task for the reward terms (ISAAC_LAB_H1_REWARDS, the paper
    benchmarks H1 on Isaac Lab), their joint groups and the command ranges (v_x in [0, 1], v_y = 0,
    w_z in [-1, 1]); everything else (timing, action scale 0.5, gait phase) as for G1.
    """
    return replace(
        g1_flat_spec(),
        name="H1",
        scene=playground_humanoid_scene("h1", "scene_mjx_feetonly.xml"),
        keyframe="home",
        foot_contact_sensors=(
            ("left_foot1_floor_found", "left_foot2_floor_found", "left_foot3_floor_found"),
            ("right_foot1_floor_found", "right_foot2_floor_found", "right_foot3_floor_found"),
        ),
        gyro_sensor="gyro",
        local_velocity_sensor="local_linvel",
        joint_groups={
            "hips": ("hip_yaw", "hip_roll"),
            "arms": ("shoulder", "elbow"),
            "torso": ("torso",),
            "ankles": ("ankle",),
        },
        undesired_contact_geoms=("head", "torso", "hip", "left_shoulder", "right_shoulder"),
        commands=replace(HUMANOID_COMMANDS, ranges=((0.0, 1.0), (0.0, 0.0), (-1.0, 1.0))),
        termination_height=0.5,
        # this project's: air time paid under turning-in-place commands as well (mjlab's gate), so the policy keeps
        # stepping where the planner asks it to turn on the spot; the rough task keeps Isaac Lab's gate
        rewards={
            **ISAAC_LAB_H1_REWARDS,
            "feet_air_time_biped": RewardTerm(rewards.feet_air_time_biped, 1.0, {"threshold": 0.6, "turning_counts": True}),
        },
        default_pose_gains={},  # kp 800 legs hold the pose on a = 0
    )


# Isaac Lab's G1 flat velocity task (G1Rewards with the G1RoughEnvCfg and G1FlatEnvCfg overrides) on the legs-only G1:
# the terms of the held arms, fingers and torso left out (their joints never leave the pose), undesired contacts off;
# joint_acc and joint_torques act on every actuated joint where Isaac Lab names the hips and knees.
ISAAC_LAB_G1_REWARDS = {
    "termination": RewardTerm(rewards.termination, -200.0),
    "track_lin_vel_xy_yaw_frame": RewardTerm(rewards.track_lin_vel_xy_yaw_frame, 1.0, {"sigma": 0.5}),
    "track_ang_vel_z_world": RewardTerm(rewards.track_ang_vel_z_world, 1.0, {"sigma": 0.5}),
    "base_linear_velocity": RewardTerm(rewards.base_linear_velocity, -0.2),
    "base_angular_velocity": RewardTerm(rewards.base_angular_velocity, -0.05),
    "joint_acc": RewardTerm(rewards.joint_acc, -1e-7),
    "joint_torques": RewardTerm(rewards.joint_torques, -2e-6),
    "action_rate": RewardTerm(rewards.action_rate, -0.005),
    # this project's, as H1's: air time paid under turning-in-place commands as well (mjlab's gate)
    "feet_air_time_biped": RewardTerm(rewards.feet_air_time_biped, 0.75, {"threshold": 0.4, "turning_counts": True}),
    "feet_slide": RewardTerm(rewards.feet_slide, -0.1),
    "dof_pos_limits_ankles": RewardTerm(rewards.dof_pos_limits, -1.0, {"group": "ankles"}),
    "joint_deviation_hips": RewardTerm(rewards.joint_deviation, -0.1, {"group": "hips"}),
    "flat_orientation": RewardTerm(rewards.flat_orientation, -1.0),
}


# Isaac Lab's G1 actuators (G1_CFG: "legs" and "feet" ImplicitActuatorCfg), (kp, kd) per joint: the scene's own are
# kp 75 on hips and knees, 20 on ankle pitch and 2 on ankle roll, too soft to stand on one foot
ISAAC_LAB_G1_LEG_GAINS = {
    "hip_yaw": (150.0, 5.0),
    "hip_roll": (150.0, 5.0),
    "hip_pitch": (200.0, 5.0),
    "knee": (200.0, 5.0),
    "ankle": (20.0, 2.0),
}


def g1_legs_isaac_lab_flat_spec() -> LeggedSpec:
    """Isaac Lab's G1 flat task on the legs-only G1: its leg actuator gains (ISAAC_LAB_G1_LEG_GAINS) and reward terms
    (ISAAC_LAB_G1_REWARDS), with H1's commands (Isaac Lab's G1 rough ranges: v_x in [0, 1], v_y = 0, w_z in [-1, 1];
    no curriculum). On the scene's own gains the legs-only G1 learnt to stand, not to step, with these terms and with
    the paper's (docs/experiments.md, "G1")."""
    return replace(
        g1_legs_flat_spec(),
        name="G1-legs-isaac-lab",
        joint_groups={"hips": ("hip_yaw", "hip_roll"), "ankles": ("ankle",)},
        commands=h1_flat_spec().commands,
        rewards=dict(ISAAC_LAB_G1_REWARDS),
        actuator_gains=dict(ISAAC_LAB_G1_LEG_GAINS),
        # the stiffer hips and knees hold themselves; the ankles (kp 20) still need DefaultPosePolicy's feedback
        default_pose_gains={"ankle": 20.0},
    )


def h1_rough_spec() -> LeggedSpec:
    """H1 on rough ground: Isaac Lab's H1 rough task (air time 0.25 with threshold 0.4 s, height scan) on a
    40 m x 40 m height field of Isaac Lab's random_rough kind (0.02-0.10 m in 0.02 m steps on a 0.2 m grid)."""
    return replace(
        h1_flat_spec(),
        name="H1-rough",
        rewards={
            **ISAAC_LAB_H1_REWARDS,
            "feet_air_time_biped": RewardTerm(rewards.feet_air_time_biped, 0.25, {"threshold": 0.4}),
        },
        terrain=RoughTerrain(noise_range=(0.02, 0.10), noise_step=0.02),
        observations=dict(ROUGH_VELOCITY_OBSERVATIONS),
    )


# Isaac Lab's locomotion velocity terms (LocomotionVelocityRoughEnvCfg with the flat-terrain overrides of
# its ANYmal-D flat task: flat_orientation -5.0, feet_air_time 0.25; dof_pos_limits weight 0 left out).
ISAAC_LAB_QUADRUPED_REWARDS = {
    "track_lin_vel_xy": RewardTerm(rewards.track_lin_vel_xy, 1.0, {"sigma": 0.5}),
    "track_ang_vel_z": RewardTerm(rewards.track_ang_vel_z, 0.5, {"sigma": 0.5}),
    "base_linear_velocity": RewardTerm(rewards.base_linear_velocity, -2.0),
    "base_angular_velocity": RewardTerm(rewards.base_angular_velocity, -0.05),
    "joint_torques": RewardTerm(rewards.joint_torques, -1e-5),
    "joint_acc": RewardTerm(rewards.joint_acc, -2.5e-7),
    "action_rate": RewardTerm(rewards.action_rate, -0.01),
    "feet_air_time": RewardTerm(rewards.feet_air_time, 0.25, {"threshold": 0.5}),
    "undesired_contacts": RewardTerm(rewards.undesired_contacts, -1.0, {"threshold": 1.0}),
    "flat_orientation": RewardTerm(rewards.flat_orientation, -5.0),
}


def spot_flat_spec() -> LeggedSpec:
    """Boston Dynamics Spot (12 joints) standing in for the paper's ANYmal-D, on flat ground.

    Sources: MuJoCo Menagerie's model in MuJoCo Playground's flat scene ("home" keyframe, position
    actuators kp 400, timestep 0.004 s); Isaac Lab's Spot action scale 0.2; Isaac Lab's ANYmal-D
    flat velocity rewards (ISAAC_LAB_QUADRUPED_REWARDS) and command ranges (+/-1 m/s, +/-1 rad/s);
    undesired contacts on every robot geom but the feet; trot phase offsets for the phase observation.
    """
    return LeggedSpec(
        name="Spot",
        scene=asset_file("envpool_assets_mujoco_large", f"{PLAYGROUND_LOCOMOTION}/spot/xmls/scene_mjx_flat_terrain.xml"),
        keyframe="home",
        action_scale=0.2,
        base_body="body",
        feet_sites=("FL", "FR", "HL", "HR"),
        foot_contact_sensors=(("FL_floor_found",), ("FR_floor_found",), ("HL_floor_found",), ("HR_floor_found",)),
        foot_velocity_sensors=("FL_global_linvel", "FR_global_linvel", "HL_global_linvel", "HR_global_linvel"),
        gait_offsets=(0.0, 0.5, 0.5, 0.0),
        commands=VelocityCommands(ranges=((-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0))),  # uniform, resampled every 10 s
        termination_height=0.2,
        rewards=dict(ISAAC_LAB_QUADRUPED_REWARDS),
    )


# The quadrupeds' commands of the curriculum tasks (Spot -v1, Go1 -v1): Isaac Lab's quadruped ranges (+/-1 m/s in x and
# y, +/-1 rad/s) on G1_COMMANDS (the humanoids' generator: mjlab's resampling every 3-8 s, standing, heading control,
# this project's turning in place; with Unitree RL Lab's command curriculum). On -v0's uniform commands every 10 s
# PPO stood on both quadrupeds (docs/results/robots/README.md).
QUADRUPED_CURRICULUM_COMMANDS = replace(G1_COMMANDS, ranges=((-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0)))


# Isaac Lab's Go2 rough velocity task (UnitreeGo2RoughEnvCfg): the base terms with its overrides; it turns
# undesired contacts and flat orientation off (Go1's feet-only model has no other colliding geoms anyway).
ISAAC_LAB_GO2_ROUGH_REWARDS = {
    name: replace(
        term,
        weight={"track_lin_vel_xy": 1.5, "track_ang_vel_z": 0.75, "joint_torques": -2e-4, "feet_air_time": 0.01}.get(
            name, term.weight
        ),
    )
    for name, term in ISAAC_LAB_QUADRUPED_REWARDS.items()
    if name not in ("undesired_contacts", "flat_orientation")
}


def go1_rough_spec() -> LeggedSpec:
    """Unitree Go1 (12 joints) on rough ground, standing in for the paper's Go2.

    Sources: MuJoCo Playground's Go1 feet-only rough scene as shipped (its 20 m x 20 m height field of up to
    0.05 m, "home" keyframe, position actuators kp 35, timestep 0.004 s); Isaac Lab's Go2 rough task for the
    action scale 0.25, the rewards (ISAAC_LAB_GO2_ROUGH_REWARDS), command ranges (+/-1 m/s, +/-1 rad/s)
    and the height scan; trot phase offsets for the phase observation.
    """
    return replace(
        spot_flat_spec(),
        name="Go1-rough",
        scene=asset_file(
            "envpool_assets_mujoco_large", f"{PLAYGROUND_LOCOMOTION}/go1/xmls/scene_mjx_feetonly_rough_terrain.xml"
        ),
        action_scale=0.25,
        base_body="trunk",
        feet_sites=("FR", "FL", "RR", "RL"),
        foot_contact_sensors=(("FR_floor_found",), ("FL_floor_found",), ("RR_floor_found",), ("RL_floor_found",)),
        foot_velocity_sensors=("FR_global_linvel", "FL_global_linvel", "RR_global_linvel", "RL_global_linvel"),
        termination_height=0.12,
        rewards=dict(ISAAC_LAB_GO2_ROUGH_REWARDS),
        observations=dict(ROUGH_VELOCITY_OBSERVATIONS),
        # this project's: kp 35 lets a = 0 sink and fall on the rough ground; DefaultPosePolicy's feedback at x 1.5
        # stands a full episode (tests/envs/test_tasks.py, test_default_pose_policy_stands_a_full_episode)
        default_pose_gains={"hip": 2.0, "thigh": 2.0, "calf": 2.0},
    )


# The quadrupeds' trot term (-v2): the humanoids' phase-contact match (Unitree RL Lab's gait, G1_REWARDS' weight and
# stance share) on the trot phases of gait_offsets. Under -v1's curriculum Spot's PPO kept its feet on the ground
# (docs/results/robots/README.md); Isaac Lab's own Spot flat task pays a trot too (its GaitReward).
QUADRUPED_GAIT = RewardTerm(rewards.gait, 0.5, {"stance_fraction": 0.55})

# -v3's commands: w_z at its full range from the start, only v_x and v_y widening. Under -v2's gate Spot's yaw range
# never widened (the stochastic policy's yaw noise keeps track_ang_vel_z under the gate, as on G1: docs/experiments.md,
# "G1"), so it never met the turning commands of sgpo track's grid.
QUADRUPED_LINEAR_CURRICULUM_COMMANDS = replace(
    QUADRUPED_CURRICULUM_COMMANDS,
    curriculum=CommandCurriculum(start=((-0.1, 0.1), (-0.1, 0.1), (-1.0, 1.0)), step=(0.1, 0.1, 0.1)),
)


def on_command_curriculum(spec: LeggedSpec) -> LeggedSpec:
    """-v1's change: QUADRUPED_CURRICULUM_COMMANDS."""
    return replace(spec, name=f"{spec.name}-curriculum", commands=QUADRUPED_CURRICULUM_COMMANDS)


def with_trot_term(spec: LeggedSpec) -> LeggedSpec:
    """-v2's change: QUADRUPED_GAIT added to the rewards."""
    return replace(spec, name=f"{spec.name}-gait", rewards={**spec.rewards, "gait": QUADRUPED_GAIT})


def with_full_yaw_range(spec: LeggedSpec) -> LeggedSpec:
    """-v3's change: QUADRUPED_LINEAR_CURRICULUM_COMMANDS."""
    return replace(spec, name=f"{spec.name}-full-yaw", commands=QUADRUPED_LINEAR_CURRICULUM_COMMANDS)


QUADRUPED_CHANGES = (on_command_curriculum, with_trot_term, with_full_yaw_range)  # -v1, -v2, -v3: each adds the next


def changed(base: Callable[[], LeggedSpec], *changes: Callable[[LeggedSpec], LeggedSpec]) -> LeggedSpec:
    """``base``'s spec with ``changes`` applied in order (each a task version's one change)."""
    spec = base()
    for change in changes:
        spec = change(spec)
    return spec


def quadruped_version(base: Callable[[], LeggedSpec], version: int) -> LeggedSpec:
    """A quadruped's ``-v<version>`` spec: its ``-v0`` spec with the first ``version`` of QUADRUPED_CHANGES applied."""
    return changed(base, *QUADRUPED_CHANGES[:version])


def with_action_scale(spec: LeggedSpec, scale: float) -> LeggedSpec:
    """A quadruped at MuJoCo Playground's joystick action scale for its scene and gains (its policies' actions are
    bounded to [-1, 1] as SB3's clipping bounds them; Isaac Lab's smaller scales are for unclipped actions)."""
    return replace(spec, name=f"{spec.name}-scale-{scale:g}", action_scale=scale)


def spot_flat_wide_action_spec() -> LeggedSpec:
    """Spot's -v4: -v3 at action scale 0.3, Playground's Spot joystick value: on -v3 the trot's stride at 0.2 rad per
    joint and 1.25 Hz capped PPO's walking speed (docs/results/robots/README.md)."""
    return with_action_scale(quadruped_version(spot_flat_spec, 3), 0.3)


# mjlab's velocity task's tracking weights (mjlab/tasks/velocity/velocity_env_cfg.py: track_linear_velocity and
# track_angular_velocity, 2.0 each; its Go1 task keeps them), against Isaac Lab's ANYmal-D 1.0 and 0.5 and Go2 1.5 and
# 0.75
MJLAB_TRACKING_WEIGHTS = {"track_lin_vel_xy": 2.0, "track_ang_vel_z": 2.0}


def with_mjlab_tracking_weights(spec: LeggedSpec) -> LeggedSpec:
    """Spot's -v5 (on its -v4) and Go1's -v4 (on its -v3): MJLAB_TRACKING_WEIGHTS. On the bases the tracking terms
    weighed less than the trot term (at most 2.0 per second): Spot's PPO walked and turned slower than every command
    asked, Go1's trotted in place (docs/results/robots/README.md)."""
    rewards = {
        name: replace(term, weight=MJLAB_TRACKING_WEIGHTS.get(name, term.weight)) for name, term in spec.rewards.items()
    }
    return replace(spec, name=f"{spec.name}-mjlab-tracking", rewards=rewards)


def go1_rough_wide_action_spec() -> LeggedSpec:
    """Go1's -v5: -v4 at 0.5, Playground's Go1 joystick value for the same scene and kp 35 (-v4 steps in place at
    0.25)."""
    return changed(go1_rough_spec, *QUADRUPED_CHANGES, with_mjlab_tracking_weights, partial(with_action_scale, scale=0.5))


def go1_flat_spec() -> LeggedSpec:
    """Go1 on flat ground (``Velocity-Flat-Go1-v0``): Rough -v5 on MuJoCo Playground's flat feet-only scene, without
    the height scan, as mjlab's Go1 flat task derives from its rough one (the floor a plane, ``height_scan`` dropped
    from the observation). On -v5's rough floor PPO turned in place and never walked (docs/results/robots/README.md)."""
    return replace(
        go1_rough_wide_action_spec(),
        name="Go1-flat",
        scene=asset_file(
            "envpool_assets_mujoco_large", f"{PLAYGROUND_LOCOMOTION}/go1/xmls/scene_mjx_feetonly_flat_terrain.xml"
        ),
        observations=dict(VELOCITY_OBSERVATIONS),
    )


GO1_GAIT_FREQUENCY = 2.0  # Hz: the low end of walk-these-ways' Go1 gait-frequency commands (2-4 Hz)


def go1_flat_fast_gait_spec() -> LeggedSpec:
    """Go1 flat ``-v1``: ``-v0`` with the trot term's clock at GO1_GAIT_FREQUENCY instead of the 1.25 Hz it inherits
    from Spot. At 1.25 Hz the stance (0.55 of a cycle) of a 1.0 m/s trot sweeps each foot 0.44 m under the body, a
    long stride for Go1, and ``-v0``'s PPO fell short of that command with its hind feet off the clock (measured in
    docs/results/robots/README.md with benchmarks/reward_terms.py); at 2 Hz the same stance sweeps 0.28 m."""
    return replace(go1_flat_spec(), name="Go1-flat-gait-2Hz", gait_frequency=GO1_GAIT_FREQUENCY)


# mjlab's velocity task (mjlab/tasks/velocity/velocity_env_cfg.py) with its G1 flat overrides, the values of the
# disturbed tasks: uniform noise on the policy's proprioceptive terms (the command, the previous action and the gait
# phase stay clean)
MJLAB_OBSERVATION_NOISE = {
    "base_ang_vel": UniformNoise(-0.2, 0.2),  # rad/s
    "projected_gravity": UniformNoise(-0.05, 0.05),
    "base_lin_vel": UniformNoise(-0.1, 0.1),  # m/s
    "joint_pos": UniformNoise(-0.01, 0.01),  # rad
    "joint_vel": UniformNoise(-1.5, 1.5),  # rad/s
}


def mjlab_events(foot_geoms: tuple[str, ...]) -> dict[str, EventTerm]:
    """mjlab's velocity-task events: foot friction 0.3-1.2 at start-up, the base reset at x, y in +-0.5 m and any yaw,
    and a push every 1-3 s adding up to +-0.5 m/s to the base's x and y velocity (its G1 flat value; rough: +-1.0)."""
    return {
        "foot_friction": EventTerm(
            randomize_foot_friction, "startup", params={"geoms": foot_geoms, "friction_range": (0.3, 1.2)}
        ),
        "reset_base": EventTerm(
            reset_base_pose, "reset", params={"pose_range": {"x": (-0.5, 0.5), "y": (-0.5, 0.5), "yaw": (-math.pi, math.pi)}}
        ),
        "push_robot": EventTerm(
            push_by_adding_velocity, "interval", (1.0, 3.0), {"velocity_range": {"x": (-0.5, 0.5), "y": (-0.5, 0.5)}}
        ),
    }


def h1_disturbed_spec() -> LeggedSpec:
    """H1 flat with mjlab's G1-flat noise, reset, friction and push terms (its own six foot geoms)."""
    feet = tuple(f"{side}_foot{k}" for side in ("left", "right") for k in (1, 2, 3))
    return replace(
        h1_flat_spec(), name="H1-disturbed", events=mjlab_events(feet), observation_noise=dict(MJLAB_OBSERVATION_NOISE)
    )


def g1_legs_disturbed_spec() -> LeggedSpec:
    """The legs-only G1 on Isaac Lab's terms (G1-legs-isaac-lab) with mjlab's G1-flat noise, reset, friction and push
    terms."""
    return replace(
        g1_legs_isaac_lab_flat_spec(),
        name="G1-legs-isaac-lab-disturbed",
        events=mjlab_events(("left_foot", "right_foot")),
        observation_noise=dict(MJLAB_OBSERVATION_NOISE),
    )


ROBOTS: dict[str, Callable[[], LeggedSpec]] = {
    "G1": g1_flat_spec,
    "G1-legs": g1_legs_flat_spec,
    "G1-legs-isaac-lab": g1_legs_isaac_lab_flat_spec,
    "H1": h1_flat_spec,
    "H1-rough": h1_rough_spec,
    "H1-disturbed": h1_disturbed_spec,
    "G1-legs-isaac-lab-disturbed": g1_legs_disturbed_spec,
    "Spot": spot_flat_spec,
    "Go1-rough": go1_rough_spec,
    "Spot-curriculum": partial(quadruped_version, spot_flat_spec, 1),
    "Go1-rough-curriculum": partial(quadruped_version, go1_rough_spec, 1),
    "Spot-curriculum-gait": partial(quadruped_version, spot_flat_spec, 2),
    "Go1-rough-curriculum-gait": partial(quadruped_version, go1_rough_spec, 2),
    "Spot-curriculum-gait-full-yaw": partial(quadruped_version, spot_flat_spec, 3),
    "Go1-rough-curriculum-gait-full-yaw": partial(quadruped_version, go1_rough_spec, 3),
    "Spot-curriculum-gait-full-yaw-scale-0.3": spot_flat_wide_action_spec,
    "Spot-curriculum-gait-full-yaw-scale-0.3-mjlab-tracking": partial(
        changed, spot_flat_wide_action_spec, with_mjlab_tracking_weights
    ),
    "Go1-rough-curriculum-gait-full-yaw-mjlab-tracking": partial(
        changed, go1_rough_spec, *QUADRUPED_CHANGES, with_mjlab_tracking_weights
    ),
    "Go1-rough-curriculum-gait-full-yaw-mjlab-tracking-scale-0.5": go1_rough_wide_action_spec,
    "Go1-flat": go1_flat_spec,
    "Go1-flat-gait-2Hz": go1_flat_fast_gait_spec,
}
# each noise-free robot's disturbed version: its controllers are measured under the same pushes, noise and friction
DISTURBED_ROBOTS = {"H1": "H1-disturbed", "G1-legs-isaac-lab": "G1-legs-isaac-lab-disturbed"}
