"""rl-zoo3 integration: configs, experiment manager, run folders, evaluation."""
