"""Left-right mirror symmetry of the legged tasks, as signed permutations of observations and actions.

Mirroring the world in the robot's sagittal plane (y -> -y) maps a state of a left-right symmetric robot to another
state of the same task: each left joint trades places with its right partner, a vector v becomes (v_x, -v_y, v_z),
an angular velocity w (a pseudo-vector) becomes (-w_x, w_y, -w_z), a command (v_x, v_y, w_z) becomes
(v_x, -v_y, -w_z) and the feet trade gait phases. Each of these is a signed permutation ``x -> sign * x[index]``;
training with mirrored samples (``sgpo_sb3.MirrorAugmentation``) teaches a policy to turn right as well as it turns
left. A joint's sign is read from the model: its rotation axis, reflected as a pseudo-vector, is its partner's axis
(sign +1) or minus it (sign -1); a model that is not symmetric in this sense is refused by name.
"""

from dataclasses import dataclass

import mujoco
import numpy as np

AXIS_TOLERANCE = 1e-3  # |reflected axis -/+ partner axis| or |reflected anchor - partner anchor| above this (m)
VECTOR_SIGNS = (1.0, -1.0, 1.0)  # a vector in the base frame: (x, -y, z)
PSEUDOVECTOR_SIGNS = (-1.0, 1.0, -1.0)  # an angular velocity: (-x, y, -z)
COMMAND_SIGNS = (1.0, -1.0, -1.0)  # (v_x, v_y, w_z) -> (v_x, -v_y, -w_z)


@dataclass(frozen=True)
class SignedPermutation:
    """``x -> sign * x[..., index]``: one mirror map over a vector of ``len(index)`` entries.

    :param index: (n,) the entry each output entry reads
    :param sign: (n,) +1 or -1 per output entry
    """

    index: np.ndarray
    sign: np.ndarray

    def __post_init__(self):
        index, sign = np.asarray(self.index, dtype=np.int64), np.asarray(self.sign, dtype=np.float64)
        if index.ndim != 1 or index.shape != sign.shape or sorted(index.tolist()) != list(range(len(index))):
            raise ValueError(f"must be a permutation of 0..n-1 with n signs, got {index.tolist()} and {sign.tolist()}")
        if not np.all(np.abs(sign) == 1.0):
            raise ValueError(f"signs must be +1 or -1, got {sign.tolist()}")
        object.__setattr__(self, "index", index)
        object.__setattr__(self, "sign", sign)

    @classmethod
    def signs(cls, signs) -> "SignedPermutation":
        """Entries kept in place with these signs."""
        return cls(np.arange(len(signs)), np.asarray(signs, dtype=np.float64))

    @classmethod
    def concatenate(cls, parts: list["SignedPermutation"]) -> "SignedPermutation":
        """The map of the concatenated vector, each part acting on its own slice."""
        indices, signs, start = [], [], 0
        for part in parts:
            indices.append(part.index + start)
            signs.append(part.sign)
            start += len(part.index)
        return cls(np.concatenate(indices), np.concatenate(signs))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """(..., n) -> (..., n)."""
        return x[..., self.index] * self.sign


# a name's side: "left"/"right" anywhere (humanoids), or a leg prefix as the quadrupeds' joints and feet spell it
_SIDES = (("left", "right"),)
_LEG_PREFIXES = {"fl": "fr", "hl": "hr", "rl": "rr"}


def mirror_partner(name: str) -> str:
    """The name of the mirror image of a joint, site or body: left and right traded (``left_*`` / ``right_*``, or the
    leg prefixes ``fl``/``fr``, ``hl``/``hr``, ``rl``/``rr`` in either case); the name itself if it has no side."""
    for left, right in _SIDES:
        if left in name:
            return name.replace(left, right)
        if right in name:
            return name.replace(right, left)
    head, sep, tail = name.partition("_")
    for left, right in _LEG_PREFIXES.items():
        for a, b in ((left, right), (right, left)):
            if head.lower() == a:
                return (b.upper() if head.isupper() else b) + sep + tail
    return name


def pair_index(names: list[str], what: str) -> np.ndarray:
    """For each name, the position of its mirror partner among ``names`` (a ValueError naming a missing one)."""
    position = {name: i for i, name in enumerate(names)}
    missing = [name for name in names if mirror_partner(name) not in position]
    if missing:
        raise ValueError(f"no mirror partner among the {what} for {missing}")
    return np.array([position[mirror_partner(name)] for name in names])


def joint_mirror(model: mujoco.MjModel, data: mujoco.MjData, joint_ids: np.ndarray) -> SignedPermutation:
    """The mirror map of the hinge joints ``joint_ids`` (their positions, velocities or targets), with ``data`` at a
    pose where the model's left and right sides are mirror images (its default keyframe)."""
    names = [model.joint(j).name for j in joint_ids]
    partner = pair_index(names, "policy joints")
    reflect = np.array(PSEUDOVECTOR_SIGNS)
    signs = []
    for j, k in zip(joint_ids, joint_ids[partner]):
        if np.linalg.norm(np.array(VECTOR_SIGNS) * data.xanchor[j] - data.xanchor[k]) > AXIS_TOLERANCE:
            raise ValueError(
                f"joints {model.joint(j).name!r} and {model.joint(k).name!r} are not mirror images: anchors {data.xanchor[j]} "
                f"and {data.xanchor[k]}"
            )
        reflected, axis = reflect * data.xaxis[j], data.xaxis[k]
        if np.linalg.norm(reflected - axis) < AXIS_TOLERANCE:
            signs.append(1.0)
        elif np.linalg.norm(reflected + axis) < AXIS_TOLERANCE:
            signs.append(-1.0)
        else:
            raise ValueError(
                f"joints {model.joint(j).name!r} and {model.joint(k).name!r} are not mirror images: axes {data.xaxis[j]} "
                f"and {data.xaxis[k]}"
            )
    return SignedPermutation(partner, np.array(signs))


def feet_mirror(feet_sites: tuple[str, ...]) -> np.ndarray:
    """For each foot, the position of its mirror partner among the feet."""
    return pair_index(list(feet_sites), "feet")
