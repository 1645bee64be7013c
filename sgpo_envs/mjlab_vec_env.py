"""mjlab tasks (Isaac Lab's manager-based API on MuJoCo Warp, GPU-batched) as an SB3 VecEnv.

Needs mjlab 1.6.0 (MuJoCo Warp 3.11, the project's MuJoCo): ``bash scripts/setup.sh --mjlab``, or
``pip install mjlab==1.6.0 mujoco-warp==3.11.0 torch==2.13.0`` beside sgpo (the README says why it is not a pip extra).

:class:`MjlabVecEnv` is what training uses: one mjlab environment holding ``num_envs`` simulations on one device,
stepped as a batch; SB3 gets numpy arrays (one device-to-host copy of observations, rewards and dones per step).
:class:`MjlabEnv` is the same with one simulation behind Gymnasium's single-env API, for what runs episode by
episode (``sgpo eval``, ``sgpo track``, ``sgpo paths``); the task ids are registered with Gymnasium under their
mjlab names (``Mjlab-Velocity-Flat-Unitree-G1``, ...) with it as entry point.

SB3's conventions, and how they map onto mjlab's:

- observations: the ``actor`` observation group (``observation_group``), float32 (n, obs_dim);
- rewards: mjlab's, scaled by the step time as mjlab defines them (``scale_rewards_by_dt``);
- auto-reset: the environment runs with mjlab's ``auto_reset=False``, so an episode's last observation is the true
  terminal state: it goes into ``info["terminal_observation"]``, and the done simulations are then reset
  (``reset(env_ids=...)``, mjlab's explicit reset flow) and the new episode's first observation returned;
- ``info["TimeLimit.truncated"]``: mjlab's time-out without a termination (SB3 bootstraps the value there);
- seeding: mjlab seeds one generator for all its simulations (Python, NumPy, Warp and torch, process-wide), at the
  reset after ``seed(s)``. MuJoCo Warp documents that its GPU kernels are not fully deterministic; on the CPU
  device runs repeat exactly (tested).
"""

from __future__ import annotations

import contextlib
import difflib
import importlib.util
import io
from collections.abc import Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

INSTALL_HINT = (
    "install it beside sgpo: pip install mjlab==1.6.0 mujoco-warp==3.11.0 torch==2.13.0 "
    "(in a checkout: bash scripts/setup.sh --mjlab)"
)

VELOCITY_COMMAND = "twist"  # the command term of mjlab's velocity tasks


def mjlab_available() -> bool:
    return importlib.util.find_spec("mjlab") is not None


def resolve_device(device: th.device | str) -> th.device:
    """``auto`` -> cuda when there is one, else cpu; a CUDA device on a machine without one -> a clear error."""
    if str(device) == "auto":
        return th.device("cuda" if th.cuda.is_available() else "cpu")
    device = th.device(device)
    if device.type == "cuda" and not th.cuda.is_available():
        raise RuntimeError(
            f"device {str(device)!r} asked for, but torch sees no CUDA device on this machine: use device='cpu' (MuJoCo "
            "Warp's CPU device)"
        )
    if device.type not in ("cpu", "cuda"):
        raise ValueError(f"mjlab runs on 'cpu' or 'cuda' devices, got {str(device)!r}")
    return device


def _import_mjlab():
    if not mjlab_available():
        raise ImportError(f"mjlab tasks need mjlab: {INSTALL_HINT}")
    import warp as wp

    wp.config.quiet = True  # Warp prints one line per compiled kernel module
    with contextlib.redirect_stdout(io.StringIO()):
        import mjlab.tasks  # noqa: F401  (registers mjlab's tasks)
    from mjlab.envs import ManagerBasedRlEnv
    from mjlab.tasks import registry

    return ManagerBasedRlEnv, registry


def load_task_config(task_id: str, num_envs: int, seed: int | None, play: bool = False, held_command: bool = False) -> Any:
    """mjlab's config of ``task_id`` for ``num_envs`` simulations, with SB3's reset handling (``auto_reset=False``).

    ``held_command``: the velocity command is drawn once per episode from ranges that :class:`MjlabEnv` sets to the
    commanded values (no resampling, heading control, standing or world-frame envs, curriculum).
    """
    _, registry = _import_mjlab()
    if task_id not in registry.list_tasks():
        close = difflib.get_close_matches(task_id, registry.list_tasks(), n=3)
        raise ValueError(
            f"unknown mjlab task {task_id!r}"
            + (f"; did you mean {close}?" if close else "")
            + f" mjlab's tasks: {registry.list_tasks()}"
        )
    cfg = for_sb3(registry.load_env_cfg(task_id, play=play), num_envs, seed)
    if held_command:
        if VELOCITY_COMMAND not in cfg.commands:
            raise ValueError(f"{task_id} has no {VELOCITY_COMMAND!r} velocity command to hold")
        command = cfg.commands[VELOCITY_COMMAND]
        command.resampling_time_range = (1.0e9, 1.0e9)
        command.heading_command, command.ranges.heading = False, None
        command.rel_standing_envs = command.rel_world_envs = command.rel_forward_envs = command.init_velocity_prob = 0.0
        cfg.curriculum = {}
    return cfg


def check_num_envs(num_envs: int) -> int:
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    return int(num_envs)


def for_sb3(cfg: Any, num_envs: int, seed: int | None) -> Any:
    """``cfg`` set to ``num_envs`` simulations, ``seed``, and the explicit resets SB3's terminal observations need."""
    cfg.scene.num_envs, cfg.seed, cfg.auto_reset = check_num_envs(num_envs), seed, False
    return cfg


class MjlabVecEnv(VecEnv):
    """An mjlab task as an SB3 VecEnv: ``num_envs`` simulations on ``device``, stepped as one batch.

    :param task_id: an mjlab task id (``mjlab.tasks.registry.list_tasks()``), e.g. ``Mjlab-Velocity-Flat-Unitree-G1``
    :param num_envs: number of simulations (>= 1)
    :param device: ``cpu`` (MuJoCo Warp's CPU device), ``cuda`` / ``cuda:k``, or ``auto``
    :param seed: seed for the first reset (``seed()`` sets the next one)
    :param observation_group: the observation group the policy sees (mjlab's tasks: ``actor``; ``critic`` adds
        privileged terms)
    :param clip_actions: the action space is [-clip_actions, clip_actions]^d and actions are clamped to it (RSL-RL's
        ``clip_actions``). mjlab's own action space is unbounded and SB3 needs finite bounds: the default, 100, leaves
        every action a trained policy emits as it is (mjlab's actions are scaled joint-target offsets of order 1)
    :param play: mjlab's play configuration of the task (no observation noise or pushes, endless episodes)
    :param env_cfg: an mjlab ``ManagerBasedRlEnvCfg`` to use instead of the registered one (its ``num_envs``,
        ``seed`` and ``auto_reset`` are set here)
    :param held_command: see :func:`load_task_config`
    :param render_mode: ``rgb_array`` builds mjlab's offscreen renderer (``.env.render()``; needs an OpenGL backend,
        e.g. ``MUJOCO_GL=egl``)
    """

    def __init__(
        self,
        task_id: str,
        num_envs: int = 1,
        device: th.device | str = "cpu",
        seed: int | None = None,
        observation_group: str = "actor",
        clip_actions: float = 100.0,
        play: bool = False,
        env_cfg: Any | None = None,
        held_command: bool = False,
        render_mode: str | None = None,
    ):
        ManagerBasedRlEnv, _ = _import_mjlab()
        self.device = resolve_device(device)
        if not (np.isfinite(clip_actions) and clip_actions > 0):
            raise ValueError(f"clip_actions must be a positive finite number, got {clip_actions}")
        self.clip_actions = float(clip_actions)
        env_cfg = (
            load_task_config(task_id, num_envs, seed, play, held_command)
            if env_cfg is None
            else for_sb3(env_cfg, num_envs, seed)
        )
        with contextlib.redirect_stdout(io.StringIO()):  # mjlab prints its managers' tables on construction
            self.env = ManagerBasedRlEnv(env_cfg, device=str(self.device), render_mode=render_mode)
        self.task_id = task_id
        groups = self.env.single_observation_space.spaces
        if observation_group not in groups:
            raise ValueError(f"{task_id} has no observation group {observation_group!r}; its groups: {sorted(groups)}")
        group_space = groups[observation_group]
        if not hasattr(group_space, "shape") or group_space.shape is None or len(group_space.shape) != 1:
            raise ValueError(
                f"observation group {observation_group!r} of {task_id} is not one concatenated vector; MjlabVecEnv serves Box "
                "groups"
            )
        self.observation_group = observation_group
        action_dim = int(self.env.single_action_space.shape[0])
        observation_space = spaces.Box(-np.inf, np.inf, shape=(int(group_space.shape[0]),), dtype=np.float32)
        action_space = spaces.Box(-self.clip_actions, self.clip_actions, shape=(action_dim,), dtype=np.float32)
        super().__init__(int(env_cfg.scene.num_envs), observation_space, action_space)
        self.step_dt = float(self.env.step_dt)
        self.max_episode_length = int(self.env.max_episode_length)
        self._next_seed = seed
        self._actions: th.Tensor | None = None
        self._started = False

    # ----- the VecEnv interface -----

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next reset. mjlab has one generator for all simulations: every index reports the same seed."""
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.int32).max))
        self._next_seed = int(seed)
        return [self._next_seed] * self.num_envs

    def reset(self) -> np.ndarray:
        """Reset every simulation -> observations (n, obs_dim)."""
        seed, self._next_seed = self._next_seed, None
        with contextlib.redirect_stdout(io.StringIO()):  # mjlab prints the seed it sets
            observations, _ = self.env.reset(seed=seed)
        self._started = True
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._group(observations)

    def step_async(self, actions: np.ndarray) -> None:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions, dtype=np.float32)
        expected = (self.num_envs, int(self.env.single_action_space.shape[0]))
        if actions.shape != expected:
            raise ValueError(f"actions must have shape {expected}, got {actions.shape}")
        self._actions = th.as_tensor(actions, device=self.device).clamp(-self.clip_actions, self.clip_actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        observations, rewards, terminated, truncated, _ = self.env.step(self._actions)
        self._actions = None
        obs = self._group(observations)
        dones = (terminated | truncated).cpu().numpy()
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        done_ids = np.flatnonzero(dones)
        if len(done_ids):
            time_outs = (truncated & ~terminated).cpu().numpy()
            for index in done_ids:
                infos[index]["terminal_observation"] = obs[index].copy()
                infos[index]["TimeLimit.truncated"] = bool(time_outs[index])
            reset_observations, _ = self.env.reset(env_ids=th.as_tensor(done_ids, device=self.device))
            obs[done_ids] = self._group(reset_observations)[done_ids]  # the others keep this step's observation
        return obs, rewards.cpu().numpy().astype(np.float32), dones, infos

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """An attribute of the batched mjlab environment (``render_mode``, ``step_dt``, ...), once per index."""
        value = (
            getattr(self, attr_name)
            if attr_name in ("step_dt", "max_episode_length", "task_id")
            else getattr(self.env, attr_name)
        )
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise NotImplementedError(
            f"MjlabVecEnv holds one batched mjlab environment: set {attr_name!r} on its config or on .env (the "
            "ManagerBasedRlEnv)"
        )

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        raise NotImplementedError(
            f"MjlabVecEnv holds one batched mjlab environment, not one object per index: call {method_name!r} on .env (the "
            "ManagerBasedRlEnv)"
        )

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """mjlab renders one view of the scene: it is returned for the first index."""
        return [self.env.render()] + [None] * (self.num_envs - 1)

    # ----- helpers -----

    def _group(self, observations: dict[str, th.Tensor]) -> np.ndarray:
        """The policy's observation group as float32 numpy (n, obs_dim): the one host copy per step."""
        group = observations[self.observation_group].detach()
        array = group.to("cpu", th.float32).numpy()
        return array.copy() if group.device.type == "cpu" else array  # on the CPU device the array views mjlab's buffer

    def robot_root_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Base positions (n, 3) in the world and headings (n,) [rad] of the task's ``robot`` entity."""
        data = self.env.scene["robot"].data
        return data.root_link_pos_w.cpu().numpy().astype(np.float64), data.heading_w.cpu().numpy().astype(np.float64)


class MjlabEnv(gym.Env):
    """One simulation of an mjlab task behind Gymnasium's API (what ``gym.make("Mjlab-...")`` builds).

    ``info`` carries ``base_position`` (3,) and ``base_yaw`` for tasks with a ``robot`` entity, and
    ``resample_commands=False`` holds the velocity command that ``reset(options={"command": (vx, vy, wz)})`` sets
    for the whole episode. The velocity tasks' command protocol is the project's own tasks' (what ``sgpo track`` and
    ``sgpo paths`` drive): ``command_low`` / ``command_high`` are the task's configured command ranges (v_x, v_y, w_z)
    and ``set_command(v_x, v_y, w_z)`` holds a command from the next step on and returns the observation with it.
    Episodes end by mjlab's terminations; its time-out ends them as truncations.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"]}  # noqa: RUF012  (Gymnasium declares it an instance attribute)

    def __init__(
        self, task_id: str, device: str = "cpu", resample_commands: bool = True, render_mode: str | None = None, **kwargs: Any
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"MjlabEnv renders 'rgb_array' only, got render_mode={render_mode!r}")
        self.vec_env = MjlabVecEnv(
            task_id, num_envs=1, device=device, held_command=not resample_commands, render_mode=render_mode, **kwargs
        )
        self.render_mode = render_mode
        self.observation_space = self.vec_env.observation_space
        self.action_space = self.vec_env.action_space
        self.dt = self.vec_env.step_dt
        self.resample_commands = resample_commands
        self._has_robot = "robot" in self.vec_env.env.scene.entities
        self._observation: np.ndarray | None = None
        self._command_at: slice | None = None  # where the command sits in the observation, found on first use
        if VELOCITY_COMMAND in self.vec_env.env.command_manager.active_terms:
            ranges = self.vec_env.env.command_manager.get_term(VELOCITY_COMMAND).cfg.ranges
            self.command_low = np.array([ranges.lin_vel_x[0], ranges.lin_vel_y[0], ranges.ang_vel_z[0]], dtype=np.float64)
            self.command_high = np.array([ranges.lin_vel_x[1], ranges.lin_vel_y[1], ranges.ang_vel_z[1]], dtype=np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        command = (options or {}).get("command")
        if command is not None:
            self._set_command_ranges(self._checked_command(command))
        if seed is not None:
            self.vec_env.seed(seed)
        self._observation = self.vec_env.reset()[0]
        return self._observation, self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        self.vec_env.step_async(np.asarray(action, dtype=np.float32).reshape(1, -1))
        obs, rewards, dones, infos = self.vec_env.step_wait()
        info = self._info()
        if not dones[0]:
            self._observation = obs[0]
            return obs[0], float(rewards[0]), False, False, info
        truncated = infos[0]["TimeLimit.truncated"]
        # the episode's last observation; the VecEnv has already begun the next one, which reset() replaces
        self._observation = infos[0]["terminal_observation"]
        return infos[0]["terminal_observation"], float(rewards[0]), not truncated, truncated, info

    def set_command(self, v_x: float, v_y: float, w_z: float) -> np.ndarray:
        """Hold the command (v_x, v_y, w_z) from the next step on and return the current observation with it (for
        the policy's next step); values outside ``command_low`` / ``command_high`` raise a ValueError."""
        command = self._checked_command((v_x, v_y, w_z))
        if self._observation is None:
            raise RuntimeError("call reset() before set_command()")
        term = self.vec_env.env.command_manager.get_term(VELOCITY_COMMAND)
        term.vel_command_b[:] = th.as_tensor(command, dtype=th.float32, device=term.vel_command_b.device)
        self._set_command_ranges(command)
        observation = self._observation.copy()
        if self._command_at is None:
            self._command_at = self._command_slice()
        observation[self._command_at] = term.vel_command_b[0].cpu().numpy()
        self._observation = observation
        return observation

    def render(self) -> np.ndarray | None:
        return self.vec_env.env.render()

    def close(self) -> None:
        self.vec_env.close()

    def _checked_command(self, command: Sequence[float]) -> np.ndarray:
        """``command`` as (3,) float64 once it is a finite (v_x, v_y, w_z) inside the task's ranges, on an
        environment that holds commands; a ValueError saying which of these it is not."""
        if not hasattr(self, "command_low"):
            raise ValueError(f"{self.vec_env.task_id} has no {VELOCITY_COMMAND!r} velocity command")
        if self.resample_commands:
            raise ValueError("a held command needs resample_commands=False (gym.make(task_id, resample_commands=False))")
        checked = np.asarray(command, dtype=np.float64)
        if checked.shape != (3,):
            raise ValueError(f"a velocity command is (v_x, v_y, w_z), got {command}")
        if not np.all(np.isfinite(checked)) or np.any(checked < self.command_low) or np.any(checked > self.command_high):
            raise ValueError(
                f"command {tuple(checked.tolist())} outside the ranges {self.command_low.tolist()} .. "
                f"{self.command_high.tolist()} (v_x, v_y, w_z)"
            )
        return checked

    def _set_command_ranges(self, command: np.ndarray) -> None:
        ranges = self.vec_env.env.command_manager.get_term(VELOCITY_COMMAND).cfg.ranges
        ranges.lin_vel_x, ranges.lin_vel_y, ranges.ang_vel_z = [(float(c), float(c)) for c in command]

    def _command_slice(self) -> slice:
        """Where the velocity command sits in the policy's observation (mjlab's ``generated_commands`` term of the
        observation group, unscaled and without history or delay, as in mjlab's velocity tasks)."""
        manager = self.vec_env.env.observation_manager
        group = self.vec_env.observation_group
        start = 0
        for name, dims in zip(manager.active_terms[group], manager.group_obs_term_dim[group], strict=True):
            size = int(np.prod(dims))
            term_cfg = manager.get_term_cfg(group, name)
            if term_cfg.params.get("command_name") == VELOCITY_COMMAND:
                if size != 3 or term_cfg.scale is not None or term_cfg.history_length > 0 or term_cfg.delay_max_lag > 0:
                    raise ValueError(
                        f"the {group!r} observation term {name!r} is not the plain (v_x, v_y, w_z) command that set_command "
                        "can write"
                    )
                return slice(start, start + size)
            start += size
        raise ValueError(
            f"the {group!r} observation group of {self.vec_env.task_id} does not observe the {VELOCITY_COMMAND!r} command"
        )

    def _info(self) -> dict[str, Any]:
        if not self._has_robot:
            return {}
        positions, headings = self.vec_env.robot_root_state()
        return {"base_position": positions[0], "base_yaw": float(headings[0])}
