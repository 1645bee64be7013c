"""Action validation shared by the tasks."""

import numpy as np
from gymnasium import spaces


def checked_action(action: np.ndarray, space: spaces.Box) -> np.ndarray:
    """The action as float64, clipped to ``space``; a ValueError for a wrong shape or NaN/inf."""
    action = np.asarray(action, dtype=np.float64)
    if action.shape != space.shape:
        raise ValueError(f"action must have shape {space.shape}, got {action.shape}")
    if not np.all(np.isfinite(action)):
        raise ValueError("action contains NaN or inf")
    return np.clip(action, space.low, space.high)
