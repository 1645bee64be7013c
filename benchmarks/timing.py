"""Timing helpers shared by the benchmark scripts."""

import time
from collections.abc import Callable

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm


def training_throughput(model: BaseAlgorithm, timesteps: int) -> float:
    """Env steps per second of model.learn (rollouts and updates), after a one-iteration warm-up."""
    model.learn(model.n_steps * model.n_envs)
    start = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    return timesteps / (time.perf_counter() - start)


def median_latency_ms(predict: Callable[[np.ndarray], object], obs: np.ndarray, calls: int = 2000) -> float:
    """Median latency of predict(obs) in ms, after 100 warm-up calls."""
    for _ in range(100):
        predict(obs)
    times = []
    for _ in range(calls):
        start = time.perf_counter()
        predict(obs)
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))
