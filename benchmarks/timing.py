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


def deployment_latencies(controller, gaussian: BaseAlgorithm, obs: np.ndarray, threads: int) -> dict[str, float]:
    """Single-observation latency (ms) of SB3's Gaussian ``predict``, ``SteerGenPO.predict`` and the exported
    SteerGenPO under onnxruntime and as TorchScript, on the same observation; and the export's max |difference|."""
    import tempfile
    from pathlib import Path

    import onnxruntime
    import torch as th

    figures = {
        "gaussian_predict_ms": median_latency_ms(lambda o: gaussian.predict(o, deterministic=True), obs),
        "steer_predict_ms": median_latency_ms(lambda o: controller.predict(o, deterministic=True), obs),
    }
    batch = obs[None].astype(np.float32)
    with tempfile.TemporaryDirectory() as folder:
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = threads
        session = onnxruntime.InferenceSession(str(controller.export(Path(folder) / "steergenpo.onnx")), options)
        figures["onnx_max_difference"] = float(np.max(np.abs(session.run(None, {"observation": batch})[0][0] - controller.predict(obs)[0])))
        figures["onnx_ms"] = median_latency_ms(lambda o: session.run(None, {"observation": o}), batch)
        scripted = th.jit.load(str(controller.export(Path(folder) / "steergenpo.pt", format="torchscript")))
        tensor = th.as_tensor(batch)
        with th.inference_mode():
            figures["torchscript_ms"] = median_latency_ms(scripted, tensor)
    return figures


def format_deployment(figures: dict[str, float]) -> str:
    gaussian = figures["gaussian_predict_ms"]
    return "\n".join(
        [
            f"predict latency (1 obs)   SB3 Gaussian MLP {gaussian:.3f} ms   SteerGenPO.predict {figures['steer_predict_ms']:.3f} ms "
            f"({figures['steer_predict_ms'] / gaussian:.2f}x)",
            f"exported SteerGenPO (1 obs)   onnxruntime {figures['onnx_ms']:.3f} ms ({figures['onnx_ms'] / gaussian:.2f}x of Gaussian predict)   "
            f"TorchScript {figures['torchscript_ms']:.3f} ms ({figures['torchscript_ms'] / gaussian:.2f}x)   "
            f"max |onnx - predict| {figures['onnx_max_difference']:.1e}",
        ]
    )
