"""GPU-batched MuJoCo throughput: SB3 PPO and GenPO training on an mjlab task next to mjlab's own RSL-RL PPO.

For each number of simulations, on one device, in one run: the raw simulator rate (mjlab's batched step with
torch actions on the device), MjlabVecEnv's rate (the same step through SB3's numpy interface), and the env-steps/s
of training (rollouts and updates, after a one-iteration warm-up) for SB3 PPO and GenPO with the zoo configs'
settings for the task (24-step rollouts, 4 mini-batches, the configs' networks, VecNormalize) and for RSL-RL's PPO
with mjlab's runner config for the task (the anchor: what mjlab users train with).

    python benchmarks/bench_gpu.py --device cuda                                  # G1 flat, 1,024 and 4,096 envs
    python benchmarks/bench_gpu.py --device cpu --num-envs 4 --iterations 1      # the same on MuJoCo Warp's CPU device
    python benchmarks/bench_gpu.py --task Mjlab-Velocity-Flat-Unitree-Go1 --json go1.json

Needs mjlab (bash scripts/setup.sh --mjlab). Warp compiles its kernels on first use (cached afterwards): the
simulator is warmed up before anything is timed.
"""

import argparse
import contextlib
import io
import json
import tempfile
import time
from dataclasses import asdict

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize
from timing import training_throughputs
from torch import nn

from sgpo_envs.mjlab_vec_env import MjlabVecEnv, resolve_device
from sgpo_sb3 import GenPO
from sgpo_sb3.zoo.configs import env_config
from sgpo_sb3.zoo.experiment import ZOO_KEYS
from sgpo_sb3.zoo.study_cell import cpu_model

MINI_BATCHES = 4  # the configs' (and mjlab's runner's) number of mini-batches per epoch


def synchronize(device: th.device) -> None:
    if device.type == "cuda":
        th.cuda.synchronize(device)


def simulator_rates(task_id: str, num_envs: int, device: th.device, steps: int) -> dict[str, float]:
    """Env-steps/s of mjlab's own batched step (actions on the device) and of MjlabVecEnv's numpy step."""
    env = MjlabVecEnv(task_id, num_envs=num_envs, device=device, seed=0)
    env.reset()
    actions = th.zeros((num_envs, env.action_space.shape[0]), device=device)
    for _ in range(3):  # warm-up: kernel compilation, CUDA graphs
        env.env.step(actions)
    synchronize(device)
    start = time.perf_counter()
    for _ in range(steps):
        env.env.step(actions)
    synchronize(device)
    raw = steps * num_envs / (time.perf_counter() - start)
    numpy_actions = np.zeros((num_envs, env.action_space.shape[0]), dtype=np.float32)
    env.reset()
    start = time.perf_counter()
    for _ in range(steps):
        env.step(numpy_actions)
    vec_env = steps * num_envs / (time.perf_counter() - start)
    env.close()
    return {"simulator": raw, "mjlab_vec_env": vec_env}


def sb3_model(algo: str, task_id: str, num_envs: int, device: th.device) -> PPO:
    """The zoo config's model for ``task_id`` at ``num_envs`` simulations (batch: 4 mini-batches of the rollout)."""
    config = env_config(algo, task_id)
    kwargs = {key: value for key, value in config.items() if key not in ZOO_KEYS}
    kwargs["batch_size"] = num_envs * kwargs["n_steps"] // MINI_BATCHES
    policy_kwargs = config.get("policy_kwargs", "dict()")
    kwargs["policy_kwargs"] = (
        eval(policy_kwargs, {"nn": nn}) if isinstance(policy_kwargs, str) else policy_kwargs
    )  # the project's own config
    env = MjlabVecEnv(task_id, num_envs=num_envs, device=device, seed=0)
    if config.get("normalize"):
        env = VecNormalize(env)
    algorithm = GenPO if algo == "genpo" else PPO
    return algorithm(config.get("policy", "MlpPolicy"), env, device=device, seed=0, **kwargs)


def rsl_rl_throughput(task_id: str, num_envs: int, device: th.device, iterations: int) -> float:
    """Env-steps/s of mjlab's RSL-RL PPO runner for the task (its own config), after a one-iteration warm-up."""
    from mjlab.envs import ManagerBasedRlEnv
    from mjlab.rl import MjlabOnPolicyRunner, RslRlVecEnvWrapper
    from mjlab.tasks.registry import load_env_cfg, load_rl_cfg, load_runner_cls

    cfg = load_env_cfg(task_id)
    cfg.scene.num_envs, cfg.seed = num_envs, 0
    agent_cfg = asdict(load_rl_cfg(task_id))
    agent_cfg["logger"] = "tensorboard"  # its default, wandb, wants an account
    with contextlib.redirect_stdout(io.StringIO()):  # mjlab prints its managers' tables
        env = RslRlVecEnvWrapper(ManagerBasedRlEnv(cfg, device=str(device)), clip_actions=agent_cfg["clip_actions"])
    with tempfile.TemporaryDirectory() as log_dir, contextlib.redirect_stdout(io.StringIO()):  # its per-iteration tables
        runner = (load_runner_cls(task_id) or MjlabOnPolicyRunner)(env, agent_cfg, log_dir, str(device))
        runner.learn(num_learning_iterations=1)
        synchronize(device)
        start = time.perf_counter()
        runner.learn(num_learning_iterations=iterations)
        synchronize(device)
        elapsed = time.perf_counter() - start
    env.close()
    return iterations * agent_cfg["num_steps_per_env"] * num_envs / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="Mjlab-Velocity-Flat-Unitree-G1")
    parser.add_argument("--device", default="auto", help="cuda, cuda:k, cpu, or auto (cuda when there is one)")
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1024, 4096])
    parser.add_argument("--iterations", type=int, default=5, help="timed training iterations per method (after one warm-up)")
    parser.add_argument("--sim-steps", type=int, default=50, help="timed simulator steps")
    parser.add_argument("--skip-rsl-rl", action="store_true")
    parser.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = parser.parse_args()
    device = resolve_device(args.device)
    card = th.cuda.get_device_name(device) if device.type == "cuda" else f"CPU ({cpu_model()}, {th.get_num_threads()} threads)"
    print(f"{args.task} on {device} [{card}], torch {th.__version__}; training: {args.iterations} iterations after a warm-up")
    rows = []
    for num_envs in args.num_envs:
        row = {"num_envs": num_envs, **simulator_rates(args.task, num_envs, device, args.sim_steps)}
        for algo in ("ppo", "genpo"):
            model = sb3_model(algo, args.task, num_envs, device)
            row[f"sb3_{algo}"] = training_throughputs({algo: model}, args.iterations * model.n_steps * num_envs)[
                algo
            ]  # one at a time: GPU memory
            model.get_env().close()
        if not args.skip_rsl_rl:
            row["rsl_rl_ppo"] = rsl_rl_throughput(args.task, num_envs, device, args.iterations)
        rows.append(row)
        columns = [key for key in row if key != "num_envs"]
        print(f"  {num_envs} envs: " + ", ".join(f"{key} {row[key]:,.0f}" for key in columns) + " env-steps/s")
        if "rsl_rl_ppo" in row:
            print(
                f"    ratios to RSL-RL PPO: SB3 PPO {row['sb3_ppo'] / row['rsl_rl_ppo']:.2f}, GenPO "
                f"{row['sb3_genpo'] / row['rsl_rl_ppo']:.2f}"
            )
    if args.json:
        with open(args.json, "w") as file:
            json.dump(
                {"task": args.task, "device": str(device), "card": card, "iterations": args.iterations, "rows": rows},
                file,
                indent=2,
            )
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
