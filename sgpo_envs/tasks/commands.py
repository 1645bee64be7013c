"""The velocity commands of the legged tasks: one record per robot (ranges, resampling, the share of each kind of
command), as Isaac Lab's and mjlab's ``UniformVelocityCommandCfg`` write them.

At each resampling the generator draws the time until the next one, then the kind of command::

    standing        (0, 0, 0)                                              share ``standing_share``
    turn in place   (0, 0, w), w ~ U(w_z range)                            share ``turn_in_place_share``
    heading         (v_x, v_y) ~ U(ranges), target heading psi = yaw + U(heading_range);
                    every step w_z = clip(heading_stiffness * wrap(psi - yaw), w_z range)   share ``heading_share``
    uniform         (v_x, v_y, w_z) ~ U(ranges)                            the rest

Standing teaches the robot to stand still on a zero command, turning in place a yaw rate with no forward speed
(what a path planner asks at a sharp corner), heading commands walking turns that end on a heading. A generator
with every share 0 and a fixed interval draws exactly what ``np_random.uniform(low, high)`` draws (the tasks'
recorded reference relies on it).

With a ``CommandCurriculum`` every kind draws within the current ranges, which start narrow and widen as tracking
improves (below); ``set_command`` (a planner, ``sgpo track``) accepts the full ranges whatever the level.
"""

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

COMMAND_KINDS = ("standing", "turn_in_place", "heading", "uniform")


def wrap_angle(angle: float) -> float:
    """The angle in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


Ranges = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]


@dataclass(frozen=True, kw_only=True)
class CommandCurriculum:
    """Command ranges that widen as tracking improves: Unitree RL Lab's ``lin_vel_cmd_levels`` and
    ``ang_vel_cmd_levels``, kept by each env over its own episodes::

        ranges_0 = start
        after each episode, for each tracking term k:   score_k = S_k / (T * w_k)
        every ``window`` episodes, for each component c of (v_x, v_y, w_z) gated by term k(c):
            if the mean of those ``window`` scores of k exceeds ``promote_at``:
                ranges[c] = clip(ranges[c] + (-step_c, +step_c), the generator's ranges[c])
            and k's scores start anew (windows do not overlap)

    S_k is the episode's sum of the term's weighted reward (weight x value x dt), w_k its weight and T the episode's
    time limit in seconds (its own length where the env has none): an episode cut short by a fall scores low.
    v_x and v_y are gated by ``linear_term``, w_z by ``angular_term``. Unitree RL Lab averages over the thousands of
    envs that reset together and judges once per episode length; one env's episode is a handful of commands whose
    score varies widely, so each env judges the mean of ``window`` episodes, once per window: judged after every
    episode, or on a few episodes, a robot that stands is promoted by the luck of its draws
    (docs/experiments.md, "G1").

    :param start: (low, high) of v_x, v_y, w_z at level 0, inside the generator's ranges
    :param step: widening of each component's range at each end, per promotion
    :param promote_at: the share of the term's full reward the episodes must earn per second, on average
    :param window: episodes per judgement
    """

    start: Ranges
    step: tuple[float, float, float] = (0.1, 0.1, 0.1)
    promote_at: float = 0.8
    window: int = 10
    linear_term: str = "track_lin_vel_xy"
    angular_term: str = "track_ang_vel_z"

    def __post_init__(self):
        if not all(math.isfinite(v) and v >= 0 for v in self.step) or len(self.step) != 3:
            raise ValueError(f"curriculum step must be three finite values >= 0, got {self.step}")
        if not (math.isfinite(self.promote_at) and 0 < self.promote_at <= 1):
            raise ValueError(f"curriculum promote_at must be in (0, 1], got {self.promote_at}")
        if not (isinstance(self.window, int) and self.window >= 1):
            raise ValueError(f"curriculum window must be a whole number of episodes >= 1, got {self.window}")

    @property
    def terms(self) -> tuple[str, str, str]:
        """The tracking term that gates each component."""
        return (self.linear_term, self.linear_term, self.angular_term)

    def promoted(self, ranges: np.ndarray, limits: np.ndarray, scores: dict[str, list[float]]) -> tuple[np.ndarray, set[str]]:
        """The (3, 2) ranges after an episode, given each gating term's scores since it was last judged (the newest
        last), and the terms judged now (those with a full window: their scores start anew)."""
        judged = {term for term, recent in scores.items() if len(recent) >= self.window}
        passed = {term for term in judged if sum(scores[term][-self.window :]) / self.window > self.promote_at}
        widened = ranges.copy()
        for component, term in enumerate(self.terms):
            if term in passed:
                step = self.step[component]
                widened[component] = np.clip(ranges[component] + (-step, step), *limits[component])
        return widened, judged


@dataclass(frozen=True, kw_only=True)
class VelocityCommands:
    """A legged task's command generator.

    :param ranges: (low, high) of v_x (m/s), v_y (m/s), w_z (rad/s); ``set_command`` refuses values outside them
    :param resample_s: (shortest, longest) time between resamplings, drawn uniformly at each one
    :param standing_share: share of resamplings that command (0, 0, 0)
    :param turn_in_place_share: share that command (0, 0, w_z)
    :param heading_share: share that steer w_z towards a target heading (proportional, ``heading_stiffness``)
    :param heading_stiffness: w_z per radian of heading error (rad/s / rad)
    :param heading_range: (low, high) of the target heading relative to the yaw at resampling (rad)
    :param curriculum: ranges that start narrow and widen as tracking improves; None samples the full ranges
    """

    ranges: Ranges
    resample_s: tuple[float, float] = (10.0, 10.0)
    standing_share: float = 0.0
    turn_in_place_share: float = 0.0
    heading_share: float = 0.0
    heading_stiffness: float = 0.5
    heading_range: tuple[float, float] = (-math.pi, math.pi)
    curriculum: CommandCurriculum | None = None

    def __post_init__(self):
        for name, ranges in [("command ranges", self.ranges), ("curriculum start ranges", self.start_ranges)]:
            if len(ranges) != 3 or any(len(r) != 2 or not all(math.isfinite(v) for v in r) or r[0] > r[1] for r in ranges):
                raise ValueError(f"{name} must be three finite (low, high) pairs with low <= high, got {ranges}")
        if any(s[0] < r[0] or s[1] > r[1] for s, r in zip(self.start_ranges, self.ranges)):
            raise ValueError(f"curriculum start ranges {self.start_ranges} must lie inside the command ranges {self.ranges}")
        low, high = self.resample_s
        if not (math.isfinite(low) and math.isfinite(high) and 0 < low <= high):
            raise ValueError(f"resample_s must be (shortest, longest) with 0 < shortest <= longest, got {self.resample_s}")
        shares = (self.standing_share, self.turn_in_place_share, self.heading_share)
        if any(not math.isfinite(s) or s < 0 for s in shares) or sum(shares) > 1.0 + 1e-12:
            raise ValueError(
                f"command shares (standing, turn in place, heading) must be >= 0 and sum to at most 1, got {shares}"
            )
        if not (math.isfinite(self.heading_stiffness) and self.heading_stiffness > 0):
            raise ValueError(f"heading_stiffness must be positive, got {self.heading_stiffness}")
        if not (all(math.isfinite(v) for v in self.heading_range) and self.heading_range[0] <= self.heading_range[1]):
            raise ValueError(f"heading_range must be a finite (low, high), got {self.heading_range}")

    def with_params(self, params: dict[str, Any]) -> "VelocityCommands":
        """The generator with some of its fields replaced (a task's override, as ``event_params`` overrides an event
        term), checked as any generator is; a field it does not have is an error that names it. The curriculum is
        not one of them: ``command_curriculum`` switches it."""
        names = sorted(f.name for f in fields(self) if f.name != "curriculum")
        unknown = sorted(set(params) - set(names))
        if unknown:
            raise ValueError(f"command_params name field(s) {unknown} the command generator lacks; its fields: {names}")
        values = {}
        for name, value in params.items():
            shape = getattr(self, name)
            try:
                values[name] = _like(shape, value)
            except (TypeError, ValueError):
                raise ValueError(f"command_params {name!r} must be shaped like {shape!r}, got {value!r}") from None
        return replace(self, **values) if values else self

    @property
    def low(self) -> np.ndarray:
        """(3,) lower bounds of (v_x, v_y, w_z)."""
        return np.array([r[0] for r in self.ranges])

    @property
    def high(self) -> np.ndarray:
        """(3,) upper bounds of (v_x, v_y, w_z)."""
        return np.array([r[1] for r in self.ranges])

    @property
    def start_ranges(self) -> Ranges:
        """The ranges sampled before any promotion: the curriculum's start, or the full ranges."""
        return self.ranges if self.curriculum is None else self.curriculum.start

    def interval(self, rng: np.random.Generator) -> float:
        """Seconds until the next resampling (no draw when the interval is fixed)."""
        low, high = self.resample_s
        return low if low == high else low + (high - low) * float(rng.random())

    def kind(self, rng: np.random.Generator) -> str:
        """The kind of the next command, one of ``COMMAND_KINDS`` (no draw when every share is 0)."""
        shares = (self.standing_share, self.turn_in_place_share, self.heading_share)
        if not any(shares):
            return "uniform"
        u = float(rng.random())
        for kind, bound in zip(COMMAND_KINDS, np.cumsum(shares)):
            if u < bound:
                return kind
        return "uniform"

    def sample(
        self, rng: np.random.Generator, yaw: float, ranges: np.ndarray | None = None
    ) -> tuple[np.ndarray, float | None]:
        """A new command (3,) and its target heading (world frame; None unless a heading command), within ``ranges``
        ((3, 2) low and high of v_x, v_y, w_z: a curriculum's current ones; None: the full ranges)."""
        kind = self.kind(rng)
        low, high = (self.low, self.high) if ranges is None else (ranges[:, 0], ranges[:, 1])
        if kind == "standing":
            return np.zeros(3), None
        if kind == "turn_in_place":
            return np.array([0.0, 0.0, low[2] + (high[2] - low[2]) * float(rng.random())]), None
        command = low + (high - low) * rng.random(3)  # = rng.uniform(low, high) at a fifth of its per-call cost
        if kind == "uniform":
            return command, None
        target = yaw + self.heading_range[0] + (self.heading_range[1] - self.heading_range[0]) * float(rng.random())
        command[2] = self.heading_rate(target, yaw, (low[2], high[2]))
        return command, target

    def heading_rate(self, target: float, yaw: float, yaw_range: tuple[float, float] | None = None) -> float:
        """w_z = clip(heading_stiffness * wrap(target - yaw), w_z range) (``yaw_range``: a curriculum's current one)."""
        low, high = self.ranges[2] if yaw_range is None else yaw_range
        return min(max(self.heading_stiffness * wrap_angle(target - yaw), low), high)


def _like(shape: Any, value: Any) -> Any:
    """``value`` as floats nested the way ``shape`` is (a share, a (low, high) pair, three pairs): lists from a command
    line become tuples; a bool, a string or another nesting is a TypeError or ValueError."""
    if isinstance(shape, tuple):
        if not isinstance(value, (tuple, list)) or len(value) != len(shape):
            raise ValueError(value)
        return tuple(_like(s, v) for s, v in zip(shape, value))
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(value)
    return float(value)
