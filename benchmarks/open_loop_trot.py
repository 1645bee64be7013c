"""How fast an open-loop trot moves a quadruped at a given action scale: a bound on what the scale lets a policy do.

Each diagonal pair swings its hip pitch joints by a full-range cosine (|a| = 1) and flexes its knees in swing, at
the task's trot phases (``gait_offsets``); the base's forward speed is averaged over 4 s after a 1 s start, for a
sweep of step rates, hip directions and knee amplitudes, on the flat task with its commands ignored. The fastest
trot that does not fall is printed per scale:

    python benchmarks/open_loop_trot.py --env sgpo_envs/Velocity-Flat-Spot-v3 --scales 0.2 0.3 --json trot.json
"""

import argparse
import itertools
from dataclasses import replace

import gymnasium as gym
import numpy as np
from result_files import add_json_flag, refuse_existing, write_figures

import sgpo_envs  # noqa: F401  (registers the tasks)

STEP_RATES_HZ = (1.25, 1.5, 2.0, 3.0)
HIP_SIGNS = (1.0, -1.0)
KNEE_AMPLITUDES = (0.5, 1.0)
SETTLE_STEPS, MEASURED_STEPS = 50, 200


def trot_speed(env_id: str, scale: float, rate_hz: float, hip_sign: float, knee_amplitude: float, seed: int) -> dict:
    """Mean forward base speed (m/s) of one open-loop trot, and whether the robot fell."""
    env = gym.make(env_id)
    task = env.unwrapped
    task.robot = replace(task.robot, action_scale=scale)
    env.reset(seed=seed)
    offsets = 2.0 * np.pi * np.asarray(task.robot.gait_offsets)
    speeds = []
    for step in range(SETTLE_STEPS + MEASURED_STEPS):
        phase = 2.0 * np.pi * rate_hz * step * task.dt + offsets
        action = np.zeros(env.action_space.shape)
        action[1::3] = hip_sign * np.cos(phase)  # hip pitch: fore-aft
        action[2::3] = -knee_amplitude * np.clip(2.0 * np.sin(phase), 0.0, 1.0)  # knee: flexed in swing
        _, _, terminated, _, _ = env.step(action.astype(np.float32))
        if terminated:
            env.close()
            return {"speed": float("nan"), "fell": True}
        if step >= SETTLE_STEPS:
            speeds.append(float(task.data.qvel[0]))
    env.close()
    return {"speed": float(np.mean(speeds)), "fell": False}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="sgpo_envs/Velocity-Flat-Spot-v3")
    parser.add_argument("--scales", type=float, nargs="+", default=[0.2, 0.3])
    parser.add_argument("--seed", type=int, default=0)
    add_json_flag(parser)
    args = parser.parse_args()
    refuse_existing(parser, args.json)
    if any(not np.isfinite(s) or s <= 0 for s in args.scales):
        parser.error(f"--scales must be finite and > 0, got {args.scales}")
    results = {"env": args.env, "seed": args.seed, "by_scale": {}}
    for scale in args.scales:
        trots = []
        for rate, sign, knee in itertools.product(STEP_RATES_HZ, HIP_SIGNS, KNEE_AMPLITUDES):
            trot = trot_speed(args.env, scale, rate, sign, knee, args.seed)
            trots.append({"rate_hz": rate, "hip_sign": sign, "knee_amplitude": knee, **trot})
        standing = [t for t in trots if not t["fell"]]
        best = max(standing, key=lambda t: abs(t["speed"])) if standing else None
        results["by_scale"][str(scale)] = {"fastest": best, "trots": trots}
        if best is None:
            shown = "every trot fell"
        else:
            how = f"{best['rate_hz']} Hz, hip sign {best['hip_sign']:+.0f}, knee {best['knee_amplitude']}"
            shown = f"{abs(best['speed']):.2f} m/s ({how})"
        print(f"{args.env} at action scale {scale}: fastest open-loop trot without a fall {shown}")
    write_figures(args.json, results)


if __name__ == "__main__":
    main()
