"""Velocity commands from the shared planner on random paths: a velocity task trained on what deployment asks.

A controller deployed behind the path planner (``sgpo path``, ``sgpo robustness --paths``) meets commands the task's
generator seldom draws: a slow approach to a corner or the goal, a turn at a corner onto the next leg, small lateral
corrections, each held for a step and changed the next. In a share of the episodes this wrapper draws a random path
from the start pose (``random_path``) and sets each step's command from the planner following it, as the evaluation
does; after the goal the command is (0, 0, 0) until the episode ends. The other episodes keep the task's own commands.
The task's rewards and events are untouched: the tracking terms score the planner's commands.

In a zoo config or ``-params``: ``env_wrapper: [{sgpo_envs.PathCommands: {share: 0.5, turn_speed: 0.3}}]``.
"""

import math
from dataclasses import fields
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from sgpo_envs.planning import PathFrame, PathPlanner, PlannerParams, check_random_path_bounds, random_path


class PathCommands(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """A velocity task whose commands come from the planner on a random path in a share of the episodes.

    :param env: a velocity task (``set_command``, ``command_low``, ``command_high`` and the base pose in ``info``)
    :param share: the share of episodes on a path, in [0, 1]
    :param legs: (fewest, most) legs of a random path
    :param leg_length: (shortest, longest) leg (m)
    :param max_turn_deg: the largest turn between legs (degrees)
    :param planner: ``PlannerParams`` fields (``turn_speed=0.3``, ...)

    ``info["path_commands"]`` says whether the episode follows a path. The draws come from the task's own generator,
    so seeded resets stay reproducible.
    """

    def __init__(
        self,
        env: gym.Env,
        share: float = 0.5,
        legs: tuple[int, int] = (2, 4),
        leg_length: tuple[float, float] = (0.5, 2.0),
        max_turn_deg: float = 150.0,
        **planner: Any,
    ):
        arguments: dict[str, Any] = dict(share=share, legs=legs, leg_length=leg_length, max_turn_deg=max_turn_deg, **planner)
        gym.utils.RecordConstructorArgs.__init__(self, **arguments)
        super().__init__(env)
        task: Any = env.unwrapped
        missing = [name for name in ("set_command", "command_low", "command_high") if not hasattr(task, name)]
        if missing:
            raise ValueError(f"PathCommands needs a velocity task; {type(task).__name__} lacks {missing}")
        if not (isinstance(share, (int, float)) and math.isfinite(share) and 0.0 <= share <= 1.0):
            raise ValueError(f"PathCommands share must be in [0, 1], got {share!r}")
        self.share = float(share)
        try:
            if len(legs) != 2 or len(leg_length) != 2:
                raise TypeError
            self.legs = (int(legs[0]), int(legs[1]))
            self.leg_length = (float(leg_length[0]), float(leg_length[1]))
            self.max_turn = math.radians(max_turn_deg)
        except (TypeError, ValueError):
            raise ValueError(
                f"PathCommands legs and leg_length must be (low, high) pairs and max_turn_deg a number; got {legs!r}, "
                f"{leg_length!r}, {max_turn_deg!r}"
            ) from None
        check_random_path_bounds(self.legs, self.leg_length, self.max_turn)
        unknown = sorted(set(planner) - {field.name for field in fields(PlannerParams)})
        if unknown:
            raise ValueError(f"PathCommands: {unknown} are not planner parameters (sgpo_envs.planning.PlannerParams)")
        self.params = PlannerParams(**planner)
        self.planner: PathPlanner | None = None
        self.frame: PathFrame | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        task: Any = self.env.unwrapped
        rng: np.random.Generator = task.np_random
        self.planner = None
        if self.share > 0 and rng.uniform() < self.share:
            path = random_path(rng, self.legs, self.leg_length, self.max_turn)
            self.planner = PathPlanner(path, task.command_low, task.command_high, self.params)
            self.frame = PathFrame.at_start(info)
            obs = self._planned_observation(info)
        info["path_commands"] = self.planner is not None
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.planner is not None and not (terminated or truncated):
            obs = self._planned_observation(info)
        info["path_commands"] = self.planner is not None
        return obs, reward, terminated, truncated, info

    def _planned_observation(self, info: dict[str, Any]) -> np.ndarray:
        """The observation with the planner's command for the base pose in ``info`` (0 once the goal is reached)."""
        assert self.planner is not None and self.frame is not None
        command = self.planner.update(*self.frame.pose(info))
        task: Any = self.env.unwrapped
        return task.set_command(*command)
