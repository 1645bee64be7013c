"""The agreement statistic of benchmarks/latent_std_gradient.py reads as its docstring says."""

import importlib.util
from pathlib import Path

import numpy as np


def load_benchmark():
    path = Path(__file__).parents[1] / "benchmarks" / "latent_std_gradient.py"
    spec = importlib.util.spec_from_file_location("latent_std_gradient", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_agreement_is_zero_for_independent_gradients_and_r2_over_1_plus_r2_for_a_shared_part():
    agreement = load_benchmark().agreement
    rng = np.random.default_rng(0)
    minibatches, weights = 32, 20_000
    noise = rng.normal(size=(minibatches, weights))
    mean, (low, high) = agreement(noise)
    assert low < 0.0 < high and abs(mean) < 0.002
    shared = rng.normal(size=weights)
    for r in (0.3, 1.0, 2.0):
        mean, (low, high) = agreement(noise + r * shared)
        assert abs(mean - r**2 / (1 + r**2)) < 0.02
        assert low < mean < high
