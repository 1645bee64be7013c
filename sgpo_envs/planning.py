"""Path following on the velocity tasks: reference paths and the one high-level planner every policy shares.

The paper's Fig. 3 has "a shared high-level planner [that] converts root-pose error into body-frame
velocity commands (v_x, v_y, w_z)"; it gives no planner details. This one is pure pursuit on the base
pose, with the look-ahead point held at sharp corners (so corners are turned, not cut) until the base
reaches the corner or crosses the line through it square to the incoming leg (a base that misses the
corner by a few centimetres would otherwise circle it), and the commands saturated to the task's ranges::

    alpha = atan2(e_y, e_x)                  heading error to the look-ahead point p, e = R(-yaw) (p - xy)
    kappa = 2 sin(alpha) / |e|               pure-pursuit curvature of the arc through p
    v_x   = min(v_nominal, max(v_approach, v_nominal |e| / lookahead)) * max(0, cos(alpha))
                                             (0 when |alpha| > turn_in_place: turn first)
    w_z   = v_x * kappa, or w_turn * sign(alpha) when turning in place; |w_z| <= w_max with v_x scaled alike
    v_y   = lateral_gain * d_lateral         (body-frame offset of the nearest path point; 0 where the task has no v_y)

Paths are polylines in the world frame that start at the robot's start (0, 0) heading +x.
"""

import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

CORNER_ANGLE = math.radians(30.0)  # a vertex turning more than this is a corner: the look-ahead stops at it


# a path file's bounds, checked before anything is built from it (a planner step walks the points)
MAX_PATH_POINTS = 10_000
MAX_PATH_COORDINATE = 1_000.0  # m
MAX_PATH_TIME_S = 3_600.0
MAX_PATH_FILE_BYTES = 2_000_000


@dataclass(frozen=True)
class ReferencePath:
    """A reference path: waypoints (n, 2) in metres and the time allowed to follow it.

    :param name: the path's name
    :param points: waypoints, world frame, at least two, finite; the robot starts at (0, 0) heading +x
    :param time_limit_s: the episode's time limit on this path
    """

    name: str
    points: np.ndarray
    time_limit_s: float

    def __post_init__(self):
        points = np.asarray(self.points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 2 or not 2 <= len(points) <= MAX_PATH_POINTS:
            raise ValueError(
                f"path {self.name!r}: points must be 2 to {MAX_PATH_POINTS} (x, y) pairs, got shape {points.shape}"
            )
        if not np.all(np.isfinite(points)):
            raise ValueError(f"path {self.name!r}: points contain NaN or inf")
        if np.abs(points).max() > MAX_PATH_COORDINATE:
            raise ValueError(f"path {self.name!r}: points must lie within +-{MAX_PATH_COORDINATE:g} m of the start")
        keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9])
        points = points[keep]
        if len(points) < 2:
            raise ValueError(f"path {self.name!r}: all points coincide")
        if not (math.isfinite(self.time_limit_s) and 0 < self.time_limit_s <= MAX_PATH_TIME_S):
            raise ValueError(
                f"path {self.name!r}: time_limit_s must be in (0, {MAX_PATH_TIME_S:g}] s, got {self.time_limit_s}"
            )
        object.__setattr__(self, "points", points)

    @property
    def cumulative(self) -> np.ndarray:
        """Arc length at each waypoint (n,)."""
        return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.points, axis=0), axis=1))])

    @property
    def length(self) -> float:
        return float(self.cumulative[-1])

    def corners(self) -> np.ndarray:
        """Arc lengths of the vertices where the path turns by more than CORNER_ANGLE."""
        directions = np.diff(self.points, axis=0)
        headings = np.arctan2(directions[:, 1], directions[:, 0])
        turns = np.abs(np.angle(np.exp(1j * np.diff(headings))))
        return self.cumulative[1:-1][turns > CORNER_ANGLE]

    def point_at(self, s: float) -> np.ndarray:
        """The point at arc length s (clamped to the path)."""
        cumulative = self.cumulative
        s = float(np.clip(s, 0.0, cumulative[-1]))
        index = int(np.clip(np.searchsorted(cumulative, s, side="right") - 1, 0, len(self.points) - 2))
        fraction = (s - cumulative[index]) / (cumulative[index + 1] - cumulative[index])
        return self.points[index] + fraction * (self.points[index + 1] - self.points[index])

    def project(self, xy: np.ndarray, s_from: float = 0.0, s_to: float = math.inf) -> tuple[float, float, float]:
        """Nearest point on the path between arc lengths s_from and s_to: (s, distance, tangent heading).

        The window keeps the projection on the current part of a path that crosses itself (figure-eight).
        """
        cumulative = self.cumulative
        starts, ends = self.points[:-1], self.points[1:]
        segment = ends - starts
        lengths = np.linalg.norm(segment, axis=1)
        t = np.clip(np.einsum("ij,ij->i", np.asarray(xy) - starts, segment) / lengths**2, 0.0, 1.0)
        s = cumulative[:-1] + t * lengths
        s_clamped = np.clip(s, s_from, s_to)  # a segment partly outside the window contributes its in-window part
        t = (s_clamped - cumulative[:-1]) / lengths
        inside = (cumulative[1:] >= s_from) & (cumulative[:-1] <= s_to)
        nearest = starts + np.clip(t, 0.0, 1.0)[:, None] * segment
        distances = np.where(inside, np.linalg.norm(nearest - np.asarray(xy), axis=1), np.inf)
        best = int(np.argmin(distances))
        return float(s_clamped[best]), float(distances[best]), float(math.atan2(segment[best, 1], segment[best, 0]))

    def to_json(self) -> dict:
        return {"name": self.name, "points": self.points.tolist(), "time_limit_s": self.time_limit_s}


def _polyline(vertices: list[tuple[float, float]], spacing: float = 0.05) -> np.ndarray:
    """Straight segments between vertices, resampled every ``spacing`` metres (vertices kept)."""
    points = [np.array(vertices[0], dtype=np.float64)]
    for first, second in itertools.pairwise(vertices):
        start, end = np.array(first, dtype=np.float64), np.array(second, dtype=np.float64)
        count = max(math.ceil(np.linalg.norm(end - start) / spacing), 1)
        points.extend(start + (end - start) * (i / count) for i in range(1, count + 1))
    return np.array(points)


def _curve(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A sampled curve, shifted to start at the origin and rotated so that it starts heading +x."""
    points = np.stack([x, y], axis=1)
    points -= points[0]
    angle = math.atan2(points[1, 1], points[1, 0])
    rotation = np.array([[math.cos(-angle), -math.sin(-angle)], [math.sin(-angle), math.cos(-angle)]])
    return points @ rotation.T


def reference_paths(size: float = 2.0, speed: float = 0.5) -> dict[str, ReferencePath]:
    """The paper's five paths, ``size`` metres across, each allowed 1.5x its length at ``speed`` plus 10 s for the turns.

    triangle (equilateral, side ``size``), square (side ``size``), figure-eight (Gerono lemniscate, lobes
    ``size`` wide), S-curve (two half-circles of radius ``size``/2), zigzag (four legs of ``size``/2 ahead and
    ``size``/2 to the side). Closed paths end where they start.
    """
    third = 2.0 * math.pi / 3.0
    triangle = [(0.0, 0.0), (size, 0.0), (size + size * math.cos(2 * third), size * math.sin(2 * third)), (0.0, 0.0)]
    square = [(0.0, 0.0), (size, 0.0), (size, size), (0.0, size), (0.0, 0.0)]
    t = np.linspace(0.0, 2.0 * math.pi, 400)
    eight = _curve(size * np.sin(t), size * np.sin(t) * np.cos(t))
    radius = size / 2.0
    half = np.linspace(0.0, math.pi, 200)
    s_curve = np.concatenate(
        [
            np.stack([radius * np.sin(half), radius - radius * np.cos(half)], axis=1),
            np.stack([-radius * np.sin(half[1:]), 3 * radius - radius * np.cos(half[1:])], axis=1),
        ]
    )
    s_curve = _curve(s_curve[:, 0], s_curve[:, 1])
    leg = size / 2.0
    zigzag = [(0.0, 0.0), (leg, leg), (2 * leg, -leg / 2), (3 * leg, leg), (4 * leg, 0.0)]
    shapes = {
        "triangle": _polyline(triangle),
        "figure-eight": eight,
        "square": _polyline(square),
        "s-curve": s_curve,
        "zigzag": _polyline(zigzag),
    }
    paths = {}
    for name, points in shapes.items():
        length = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
        paths[name] = ReferencePath(name, points, time_limit_s=round(1.5 * length / speed + 10.0, 1))
    return paths


def check_random_path_bounds(legs: tuple[int, int], leg_length: tuple[float, float], max_turn: float) -> None:
    """``random_path``'s bounds, a ValueError naming them unless 1 <= fewest <= most legs, 0 < shortest <= longest
    leg and max_turn in [0, pi]."""
    if not (1 <= legs[0] <= legs[1]) or not (0 < leg_length[0] <= leg_length[1]) or not 0 <= max_turn <= math.pi:
        raise ValueError(
            f"random paths need 1 <= legs, 0 < leg_length and max_turn in [0, pi]; got {legs}, {leg_length}, {max_turn}"
        )


def random_path(
    rng: np.random.Generator,
    legs: tuple[int, int] = (2, 4),
    leg_length: tuple[float, float] = (0.5, 2.0),
    max_turn: float = math.radians(150.0),
    time_limit_s: float = 20.0,
) -> ReferencePath:
    """A random polyline from (0, 0) heading +x, what stage 2 trains on under the planner (``PathCommands``)::

        n ~ U{legs},  length_i ~ U(leg_length),  turn_i ~ U(-max_turn, max_turn)  (turn_0 = 0: the first leg is +x)
        vertex_i = vertex_(i-1) + length_i (cos theta_i, sin theta_i),  theta_i = theta_(i-1) + turn_i

    Turns above CORNER_ANGLE are corners the planner turns at; the smaller ones it walks through.
    """
    check_random_path_bounds(legs, leg_length, max_turn)
    count = int(rng.integers(legs[0], legs[1] + 1))
    lengths = rng.uniform(*leg_length, size=count)
    headings = np.cumsum(np.concatenate([[0.0], rng.uniform(-max_turn, max_turn, size=count - 1)]))
    steps = np.stack([lengths * np.cos(headings), lengths * np.sin(headings)], axis=1)
    vertices = np.concatenate([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
    return ReferencePath("random", _polyline([tuple(v) for v in vertices]), time_limit_s)


def load_path_file(path: Path) -> ReferencePath:
    """A user's path: JSON ``{"name": ..., "points": [[x, y], ...], "time_limit_s": ...}`` (clear errors)."""
    path = Path(path)
    if path.is_file() and path.stat().st_size > MAX_PATH_FILE_BYTES:
        raise ValueError(f"path file {path}: larger than {MAX_PATH_FILE_BYTES:,} bytes")
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise ValueError(f"path file {path}: not readable JSON ({error})") from None
    if not isinstance(data, dict) or not {"points", "time_limit_s"} <= set(data):
        raise ValueError(f'path file {path}: expected {{"name": ..., "points": [[x, y], ...], "time_limit_s": ...}}')
    try:
        points = np.asarray(data["points"], dtype=np.float64)
        time_limit = float(data["time_limit_s"])
    except (TypeError, ValueError) as error:
        raise ValueError(f"path file {path}: points must be numbers ({error})") from None
    return ReferencePath(str(data.get("name", path.stem)), points, time_limit)


@dataclass(frozen=True)
class PlannerParams:
    """The shared planner's parameters (the same for every policy).

    :param lookahead: pure-pursuit look-ahead distance along the path (m)
    :param speed: nominal forward speed (m/s), saturated to the task's v_x range
    :param turn_in_place: heading error (rad) above which v_x = 0 and the base turns first
    :param turn_rate: yaw rate (rad/s) while turning in place
    :param lateral_gain: v_y per metre of lateral offset (used only where the task commands v_y)
    :param goal_tolerance: distance to the end point (m) at which the path counts as completed
    :param corner_tolerance: distance to a corner (m) at which the look-ahead moves on past it
    :param corner_capture: distance to a corner (m) within which crossing the line through the corner, square to
        the incoming leg, also counts as reaching it
    :param align_tolerance: heading error to the next leg (rad) below which the base stops turning at a corner
    :param projection_window: how far ahead (m) the progress along the path may jump in one step
    :param approach_speed: the lowest forward speed (m/s) on the way to a corner or the end point: legged controllers
        stand still under much smaller commands, and a base that stops a few centimetres short of a corner never
        reaches it
    :param turn_speed: forward speed (m/s) while turning at a corner or on a large heading error: 0 turns in place,
        more turns while walking (for controllers that track walking turns better than turning in place)
    :param reachable_turns: on a large heading error, walk while turning only where the look-ahead point lies outside
        that turn's circle (radius turn_speed / turn_rate), else turn in place: a base that overshoots the end point by
        more than the goal tolerance otherwise circles it for ever. False keeps the planner of the results measured
        before this parameter existed.
    """

    lookahead: float = 0.4
    speed: float = 0.5
    turn_in_place: float = math.radians(45.0)
    turn_rate: float = 0.8
    lateral_gain: float = 1.0
    goal_tolerance: float = 0.1
    corner_tolerance: float = 0.03
    corner_capture: float = 0.5
    align_tolerance: float = math.radians(5.0)
    projection_window: float = 0.5
    approach_speed: float = 0.2
    turn_speed: float = 0.0
    reachable_turns: bool = False

    def __post_init__(self):
        if not isinstance(self.reachable_turns, bool):
            raise ValueError(f"planner parameter reachable_turns must be True or False, got {self.reachable_turns!r}")
        for name, value in vars(self).items():
            if name == "reachable_turns":
                continue
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ValueError(f"planner parameter {name} must be a finite number, got {value!r}")
            if value < 0 or (
                value == 0 and name in ("lookahead", "speed", "turn_rate", "goal_tolerance", "projection_window")
            ):
                raise ValueError(
                    f"planner parameter {name} must be {'positive' if name != 'lateral_gain' else '>= 0'}, got {value!r}"
                )
        if self.approach_speed > self.speed:
            raise ValueError(f"planner parameter approach_speed ({self.approach_speed}) must not exceed speed ({self.speed})")


@dataclass(frozen=True)
class PathFrame:
    """The frame a path is written in: the base's pose when it started (a path starts at (0, 0) heading +x).

    :param origin: the base's world (x, y) at the start (m)
    :param yaw: its world yaw at the start (rad)
    """

    origin: np.ndarray
    yaw: float

    @classmethod
    def at_start(cls, info: dict) -> "PathFrame":
        """The frame at the pose a velocity task's ``info`` gives (``base_position``, ``base_yaw``)."""
        return cls(np.array(info["base_position"][:2], dtype=np.float64), float(info["base_yaw"]))

    def pose(self, info: dict) -> tuple[np.ndarray, float]:
        """The base's (x, y) and yaw in this frame, from a velocity task's ``info``."""
        cos_yaw, sin_yaw = math.cos(self.yaw), math.sin(self.yaw)
        offset = np.asarray(info["base_position"][:2], dtype=np.float64) - self.origin
        xy = np.array([cos_yaw * offset[0] + sin_yaw * offset[1], -sin_yaw * offset[0] + cos_yaw * offset[1]])
        return xy, float(info["base_yaw"]) - self.yaw


class PathPlanner:
    """Pure pursuit from the base pose to body-frame velocity commands (v_x, v_y, w_z), one per control step.

    :param path: the reference path
    :param command_low: the task's lowest (v_x, v_y, w_z)
    :param command_high: the task's highest (v_x, v_y, w_z)
    :param params: planner parameters
    """

    def __init__(
        self, path: ReferencePath, command_low: np.ndarray, command_high: np.ndarray, params: PlannerParams = PlannerParams()
    ):
        self.path, self.params = path, params
        self.low, self.high = np.asarray(command_low, dtype=np.float64), np.asarray(command_high, dtype=np.float64)
        if (
            self.low.shape != (3,)
            or self.high.shape != (3,)
            or not (np.all(np.isfinite(self.low)) and np.all(np.isfinite(self.high)))
        ):
            raise ValueError(f"command ranges must be finite (v_x, v_y, w_z) triples, got {self.low} .. {self.high}")
        if self.high[0] <= 0 or self.low[2] >= 0 or self.high[2] <= 0:
            raise ValueError(
                f"path following needs forward speed and yaw rate both ways; the task's ranges are {self.low} .. {self.high}"
            )
        self._corners = path.corners()
        self.progress = 0.0  # arc length reached along the path
        self.cross_track = 0.0
        self.heading_error = 0.0
        self.done = False
        self._corner_passed = -math.inf  # arc length of the last corner reached
        self._aligning = True  # turning in place onto the next leg (at the start and after each corner)

    def _reached_corner(self, corner_s: float, xy: np.ndarray) -> bool:
        """Whether the base at ``xy`` has reached the corner at arc length ``corner_s``: within ``corner_tolerance``
        of it, or within ``corner_capture`` and past the line through it square to the incoming leg."""
        corner = self.path.point_at(corner_s)
        offset = xy - corner
        distance = float(np.linalg.norm(offset))
        incoming = corner - self.path.point_at(corner_s - 0.02)
        return distance <= self.params.corner_tolerance or (
            distance <= self.params.corner_capture and float(offset @ incoming) >= 0.0
        )

    def update(self, xy: np.ndarray, yaw: float) -> np.ndarray:
        """Advance the progress along the path from the base pose; returns the command (v_x, v_y, w_z) in the task's ranges."""
        xy = np.asarray(xy, dtype=np.float64)
        if xy.shape != (2,) or not np.all(np.isfinite(xy)) or not math.isfinite(yaw):
            raise ValueError(
                f"the base pose must be a finite (x, y) and yaw, got {xy.tolist()}, {yaw!r} (has the simulation diverged?)"
            )
        p = self.params
        s, distance, tangent = self.path.project(xy, self.progress - 0.05, self.progress + p.projection_window)
        self.progress, self.cross_track = max(self.progress, s), distance
        self.heading_error = float(np.angle(np.exp(1j * (yaw - tangent))))
        end = self.path.point_at(self.path.length)
        if self.path.length - self.progress < p.goal_tolerance + p.lookahead and np.linalg.norm(end - xy) < p.goal_tolerance:
            self.done = True
        target_s = self.progress + p.lookahead
        ahead = self._corners[self._corners > self._corner_passed + 1e-6]
        if len(ahead) and target_s > ahead[0]:
            if not self._reached_corner(ahead[0], xy):
                target_s = ahead[0]  # hold the look-ahead at the corner until the base is there
            else:  # at the corner: turn onto the next leg before driving it
                self._corner_passed, self._aligning = ahead[0], True
                self.progress = max(self.progress, ahead[0])
                target_s = self.progress + p.lookahead
        next_tangent = self.path.project(self.path.point_at(self.progress + 0.02), self.progress, self.progress + 0.05)[2]
        if self._aligning and abs(np.angle(np.exp(1j * (next_tangent - yaw)))) < p.align_tolerance:
            self._aligning = False
        target = self.path.point_at(target_s)
        cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
        delta = target - xy
        e_x, e_y = cos_yaw * delta[0] + sin_yaw * delta[1], -sin_yaw * delta[0] + cos_yaw * delta[1]
        reach = math.hypot(e_x, e_y)
        alpha = math.atan2(e_y, e_x)
        if self.done or reach < 1e-6:
            v_x, w_z = 0.0, 0.0
        elif self._aligning:
            v_x, w_z = p.turn_speed, math.copysign(p.turn_rate, float(np.angle(np.exp(1j * (next_tangent - yaw)))))
        elif abs(alpha) > p.turn_in_place:
            # a point at distance d and bearing alpha lies on the turn's circle (radius R) where d = 2 R |sin alpha|
            inside = p.reachable_turns and reach < 2.0 * p.turn_speed / p.turn_rate * abs(math.sin(alpha))
            v_x, w_z = 0.0 if inside else p.turn_speed, math.copysign(p.turn_rate, alpha)
        else:
            arrive = max(p.approach_speed, reach / max(p.lookahead, 1e-6) * p.speed)  # slowing towards a corner or the end
            v_x = min(p.speed, arrive) * max(0.0, math.cos(alpha))
            w_z = v_x * 2.0 * math.sin(alpha) / reach
            limit = self.high[2] if w_z > 0 else -self.low[2]
            if abs(w_z) > limit:  # keep the arc: slow down rather than leave it
                v_x, w_z = v_x * limit / abs(w_z), math.copysign(limit, w_z)
        nearest = self.path.point_at(self.progress)
        lateral = -sin_yaw * (nearest[0] - xy[0]) + cos_yaw * (nearest[1] - xy[1])
        v_y = 0.0 if self.done else p.lateral_gain * lateral
        return np.clip(np.array([v_x, v_y, w_z]), self.low, self.high)


def follow_with_unicycle(
    path: ReferencePath, command_low, command_high, dt: float = 0.02, params: PlannerParams = PlannerParams()
):
    """An ideal kinematic base (no physics) driven by the planner: (trajectory (T, 3) of x, y, yaw, planner).

    The reference the planner is checked against: a unicycle (with lateral velocity where the task has it)
    integrating each command for one control step.
    """
    planner = PathPlanner(path, command_low, command_high, params)
    x, y, yaw = 0.0, 0.0, 0.0
    trajectory, commands = [(x, y, yaw)], []
    for _ in range(int(path.time_limit_s / dt)):
        command = planner.update(np.array([x, y]), yaw)
        commands.append(command)
        if planner.done:
            break
        v_x, v_y, w_z = command
        x += (v_x * math.cos(yaw) - v_y * math.sin(yaw)) * dt
        y += (v_x * math.sin(yaw) + v_y * math.cos(yaw)) * dt
        yaw += w_z * dt
        trajectory.append((x, y, yaw))
    return np.array(trajectory), np.array(commands), planner
