"""Action validation shared by the tasks."""

import numpy as np
from gymnasium import spaces


def checked_action(action: np.ndarray, space: spaces.Box) -> np.ndarray:
    """The action as float64, clipped to ``space``; a ValueError for a wrong shape or NaN/inf."""
    action = np.array(action, dtype=np.float64)  # a copy: clipped in place below
    if action.shape != space.shape:
        raise ValueError(f"action must have shape {space.shape}, got {action.shape}")
    if not np.isfinite(action).all():
        raise ValueError("action contains NaN or inf")
    np.maximum(action, space.low, out=action)  # ufuncs: np.clip's Python wrapper costs more than the clipping
    return np.minimum(action, space.high, out=action)
