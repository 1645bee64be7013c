"""The agreement statistic of benchmarks/latent_std_gradient.py reads as its docstring says."""

import numpy as np
from conftest import load_script


def load_benchmark():
    return load_script("benchmarks/latent_std_gradient.py")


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
