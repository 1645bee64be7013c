"""Checks that an env's spaces are the ones the frozen GenPO was trained for (stage 2 refuses any other)."""

import numpy as np
from gymnasium import spaces


def check_same_space(expected: spaces.Space, actual: spaces.Space, what: str) -> None:
    """Raise a ValueError if two spaces differ: Box in shape or bounds, Dict (of Boxes) in keys or any key's Box."""
    if isinstance(expected, spaces.Dict) or isinstance(actual, spaces.Dict):
        check_dict_of_boxes(actual, what)
        if (
            not isinstance(expected, spaces.Dict)
            or not isinstance(actual, spaces.Dict)
            or set(expected.spaces) != set(actual.spaces)
        ):
            raise ValueError(
                f"the frozen GenPO model was trained for another {what} space: model has {expected}, env has {actual}"
            )
        for key, space in expected.spaces.items():
            check_same_space(space, actual.spaces[key], f"{what}[{key!r}]")
        return
    same = (
        isinstance(expected, spaces.Box)
        and isinstance(actual, spaces.Box)
        and expected.shape == actual.shape
        and np.allclose(expected.low, actual.low)
        and np.allclose(expected.high, actual.high)
    )
    if not same:
        raise ValueError(
            f"the frozen GenPO model was trained for another {what} space: model has {expected}, env has {actual}"
        )


def check_dict_of_boxes(space: spaces.Space, what: str) -> None:
    """A Dict observation space for stage 2 must be one level of Box entries."""
    if not isinstance(space, spaces.Dict):
        return
    for key, entry in space.spaces.items():
        if isinstance(entry, spaces.Dict):
            raise ValueError(
                f"nested Dict {what} spaces are not supported (key {key!r} holds a Dict); flatten it to one level of Box "
                "entries"
            )
        if not isinstance(entry, spaces.Box):
            raise ValueError(f"{what} key {key!r} is {entry}; the latent steering needs Box entries")
