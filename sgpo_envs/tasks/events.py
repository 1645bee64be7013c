"""Events and observation noise of the legged velocity tasks, one record each, as mjlab's ``EventTermCfg`` and
``UniformNoiseCfg`` (and Isaac Lab's manager-based tasks) list them.

An :class:`EventTerm` is ``func(env, rng, **params) -> record`` run in one of three modes: ``"startup"`` (once, at
the first reset of an env: domain randomisation such as foot friction), ``"reset"`` (at every reset, after the
default pose is set: a random base pose) or ``"interval"`` (during an episode, each time a clock drawn from
``interval_range_s`` runs out, then drawn again: pushes). ``rng`` is the env's own generator, so a seeded reset
replays the same events. The record (JSON data) is what the event did; ``info["events"]`` holds the records of the
events that fired on a step (``reset``'s info those of the reset).

A :class:`UniformNoise` adds u ~ U(low, high), drawn per entry, to an observation term's values (mjlab's additive
``UniformNoiseCfg``); ``LeggedVelocityEnv(noise_scale=k)`` scales every range by k (0: no noise).
"""

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

EVENT_MODES = ("startup", "reset", "interval")


@dataclass(frozen=True)
class UniformNoise:
    """Additive uniform noise on an observation term: each entry gets u ~ U(low, high) (times the env's noise scale)."""

    low: float
    high: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.high):
            raise ValueError(f"UniformNoise needs finite low <= high, got ({self.low}, {self.high})")

    def sample(self, rng: np.random.Generator, size: int, scale: float = 1.0) -> np.ndarray:
        """(size,) draws of the noise at ``scale`` times its range."""
        return rng.uniform(scale * self.low, scale * self.high, size=size)


@dataclass(frozen=True)
class EventTerm:
    """One event of a task.

    :param func: ``func(env, rng, **params)``; returns a record of what it did (JSON data)
    :param mode: ``"startup"``, ``"reset"`` or ``"interval"``
    :param interval_range_s: for ``"interval"``: the seconds between two firings are drawn from this range
    :param params: keyword arguments of ``func``
    """

    func: Callable[..., dict[str, Any]]
    mode: str
    interval_range_s: tuple[float, float] | None = None
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.mode not in EVENT_MODES:
            raise ValueError(f"event mode must be one of {EVENT_MODES}, got {self.mode!r}")
        if (self.mode == "interval") != (self.interval_range_s is not None):
            raise ValueError("an interval event needs interval_range_s, and only an interval event has one")
        if self.interval_range_s is not None:
            low, high = self.interval_range_s
            if not 0 < low <= high < math.inf:
                raise ValueError(f"interval_range_s must be finite seconds 0 < low <= high, got {self.interval_range_s}")

    def __call__(self, env: Any, rng: np.random.Generator) -> dict[str, Any]:
        return self.func(env, rng, **self.params)

    def next_interval(self, rng: np.random.Generator) -> float:
        assert self.interval_range_s is not None  # checked at construction for interval events
        return float(rng.uniform(*self.interval_range_s))


def with_params(term: EventTerm, name: str, params: dict[str, Any]) -> EventTerm:
    """``term`` with some of its parameters replaced (a task's override of a term, as mjlab's task configs do); a key
    the term does not take is an error that names it."""
    unknown = sorted(set(params) - set(term.params))
    if unknown:
        raise ValueError(f"event {name!r} has no parameter(s) {unknown}; its parameters: {sorted(term.params)}")
    for key, value in params.items():
        _check_numbers(value, f"event {name!r} parameter {key!r}")
    return replace(term, params={**term.params, **params}) if params else term


def _check_numbers(value: Any, where: str) -> None:
    """Every number in ``value`` finite, every pair of numbers a range low <= high (a NaN push would poison qvel)."""
    if isinstance(value, dict):
        for key, item in value.items():
            _check_numbers(item, f"{where}[{key!r}]")
    elif isinstance(value, (list, tuple)):
        numbers = [v for v in value if isinstance(v, (int, float)) and not isinstance(v, bool)]
        if any(not math.isfinite(v) for v in numbers) or (len(value) == 2 == len(numbers) and numbers[0] > numbers[1]):
            raise ValueError(f"{where} must hold finite ranges low <= high, got {value!r}")
        for item in value:
            _check_numbers(item, where)
    elif isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isfinite(value):
        raise ValueError(f"{where} must be finite, got {value!r}")


def _uniform(rng: np.random.Generator, ranges: dict[str, tuple[float, float]], keys: tuple[str, ...]) -> list[float]:
    return [float(rng.uniform(*ranges.get(key, (0.0, 0.0)))) for key in keys]


def push_by_adding_velocity(
    env: Any, rng: np.random.Generator, velocity_range: dict[str, tuple[float, float]]
) -> dict[str, Any]:
    """Push the base: add (dx, dy, dz) ~ U(velocity_range) to its world-frame linear velocity (mjlab's and Isaac Lab's
    ``push_by_setting_velocity``, which add the sample to the current velocity). Keys ``x``, ``y``, ``z`` in m/s."""
    delta = _uniform(rng, velocity_range, ("x", "y", "z"))
    return apply_push(env, delta)


def apply_push(env: Any, delta: list[float]) -> dict[str, Any]:
    """Add ``delta`` (m/s, world frame, 3 entries) to the base's linear velocity; the record has both velocities."""
    before = env.data.qvel[0:3].tolist()
    env.data.qvel[0:3] += np.asarray(delta, dtype=np.float64)
    return {"delta": [float(v) for v in delta], "before": before, "after": env.data.qvel[0:3].tolist()}


def reset_base_pose(env: Any, rng: np.random.Generator, pose_range: dict[str, tuple[float, float]]) -> dict[str, Any]:
    """Shift the base by (x, y) ~ U(pose_range) and turn it by yaw ~ U(pose_range["yaw"]) about the world z axis (mjlab's
    ``reset_root_state_uniform`` without its velocity part); the joints keep their reset values."""
    x, y, yaw = _uniform(rng, pose_range, ("x", "y", "yaw"))
    qpos = env.data.qpos
    qpos[0] += x
    qpos[1] += y
    w, qx, qy, qz = qpos[3:7].tolist()
    c, s = math.cos(yaw / 2), math.sin(yaw / 2)  # (c, 0, 0, s) * q: the turn applied in the world frame
    qpos[3:7] = (c * w - s * qz, c * qx - s * qy, c * qy + s * qx, c * qz + s * w)
    return {"x": x, "y": y, "yaw": yaw}


def randomize_foot_friction(
    env: Any, rng: np.random.Generator, geoms: tuple[str, ...], friction_range: tuple[float, float]
) -> dict[str, Any]:
    """Give each named geom its own sliding friction f ~ U(friction_range) (mjlab's ``geom_friction`` startup event on
    the feet): ``geom_friction[geom, 0]`` with the geom's priority raised above the ground's (MuJoCo otherwise takes
    the larger of the two geoms' frictions, so a foot below the floor's 1.0 would change nothing), and the two
    tangential entries of every explicit contact pair of the geom with the ground (``pair_friction``: scenes such as
    G1's feet-only one collide through pairs, which ignore geom_friction; a pair of two feet keeps its own)."""
    model, found = env.model, {}
    for name in geoms:
        geom = model.geom(name).id
        friction = found[name] = float(rng.uniform(*friction_range))
        model.geom_friction[geom, 0] = friction
        model.geom_priority[geom] = model.geom_priority[model.geom_bodyid == 0].max(initial=0) + 1
        ground = model.geom_bodyid == 0
        pairs = ((model.pair_geom1 == geom) & ground[model.pair_geom2]) | (
            (model.pair_geom2 == geom) & ground[model.pair_geom1]
        )
        model.pair_friction[pairs, 0:2] = friction
    return {"friction": found}
