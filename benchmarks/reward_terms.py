"""Per-term episode return of a velocity task under a controller, for several held commands, and its gait: each
foot's touchdowns per second (beside the task's gait clock) and the base's mean speed along world x.

What a standing policy earns term by term tells whether the reward makes walking worth it; a foot that leaves the
clock's rate at speed tells that the clock caps the stride:

    python benchmarks/reward_terms.py --env sgpo_envs/Velocity-Flat-G1-v0 --commands 0 0.5 1.0
    python benchmarks/reward_terms.py --env sgpo_envs/Velocity-Flat-G1-v0 --run logs/ppo/sgpo_envs-Velocity-Flat-G1-v0_1

Without --run the controller is sgpo_envs.DefaultPosePolicy (joint feedback to the default pose: standing).
"""

import argparse
import collections
from pathlib import Path

import gymnasium as gym
from result_files import refuse_existing, write_figures

import sgpo_envs  # noqa: F401
from sgpo_envs import DefaultPosePolicy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="sgpo_envs/Velocity-Flat-G1-v0")
    parser.add_argument(
        "--commands", type=float, nargs="+", default=[0.0, 0.5, 1.0], help="forward speeds v_x (v_y = w_z = 0)"
    )
    parser.add_argument("--run", type=Path, default=None, help="a ppo or genpo run folder (default: DefaultPosePolicy)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "-o", "--json", dest="json", type=Path, default=None, help="also write the table as JSON (never overwrites)"
    )
    args = parser.parse_args()
    refuse_existing(parser, args.json)
    env = gym.make(args.env, resample_commands=False)
    task = env.unwrapped
    if args.run is None:
        policy = DefaultPosePolicy(env)
        controller, name = (lambda obs: policy.predict(obs)[0]), "DefaultPosePolicy (standing)"
    else:
        from sgpo_sb3.zoo.evaluation import controllers_of_run

        controller, name = next(iter(controllers_of_run(args.run, args.env).values())), str(args.run)
    rows = {}
    for speed in args.commands:
        obs, info = env.reset(seed=args.seed, options={"command": (speed, 0.0, 0.0)})
        start, contacts = info["base_position"], list(task.last_contacts)
        totals, touchdowns, steps, done = collections.Counter(), [0] * len(contacts), 0, False
        while not done:
            obs, _, terminated, truncated, info = env.step(controller(obs))
            totals.update(info["reward_terms"])
            touchdowns = [n + (now and not before) for n, now, before in zip(touchdowns, task.last_contacts, contacts)]
            contacts = list(task.last_contacts)
            steps, done = steps + 1, terminated or truncated
        seconds = steps * task.dt
        rows[speed] = (totals, steps, [n / seconds for n in touchdowns], float(info["base_position"][0] - start[0]) / seconds)
    terms = sorted({t for totals, *_ in rows.values() for t in totals}, key=lambda t: -max(abs(rows[s][0][t]) for s in rows))
    print(f"{args.env}, {name}, seed {args.seed}: per-term episode return (weighted, dt-scaled) by command v_x")
    print(f"{'term':<26}" + "".join(f"{f'v_x = {s:g}':>12}" for s in rows))
    for term in terms:
        print(f"{term:<26}" + "".join(f"{rows[s][0][term]:>12.2f}" for s in rows))
    print(f"{'total':<26}" + "".join(f"{sum(rows[s][0].values()):>12.2f}" for s in rows))
    print(f"{'steps':<26}" + "".join(f"{rows[s][1]:>12d}" for s in rows))
    print(f"{'x speed (m/s)':<26}" + "".join(f"{rows[s][3]:>12.2f}" for s in rows))
    for foot, site in enumerate(task.robot.feet_sites):
        print(f"{f'{site} touchdowns / s':<26}" + "".join(f"{rows[s][2][foot]:>12.2f}" for s in rows))
    print(f"gait clock: {task.robot.gait_frequency:g} Hz")
    if args.json is not None:
        record = {
            "env": args.env,
            "controller": name,
            "seed": args.seed,
            "command": "(v_x, 0, 0) held",
            "gait_frequency_hz": task.robot.gait_frequency,
            "by_command": {
                f"{s:g}": {
                    "terms": dict(rows[s][0]),
                    "total": sum(rows[s][0].values()),
                    "steps": rows[s][1],
                    "x_speed": rows[s][3],  # the base's world-x displacement over the episode's duration (m/s)
                    "touchdowns_per_s": dict(zip(task.robot.feet_sites, rows[s][2])),
                }
                for s in rows
            },
        }
        write_figures(args.json, record)


if __name__ == "__main__":
    main()
