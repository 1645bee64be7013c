"""Per-term episode return of a velocity task under a controller, for several held commands.

What a standing policy earns term by term tells whether the reward makes walking worth it:

    python benchmarks/reward_terms.py --env sgpo_envs/Velocity-Flat-G1-v0 --commands 0 0.5 1.0
    python benchmarks/reward_terms.py --env sgpo_envs/Velocity-Flat-G1-v0 --run logs/ppo/sgpo_envs-Velocity-Flat-G1-v0_1

Without --run the controller is sgpo_envs.DefaultPosePolicy (joint feedback to the default pose: standing).
"""

import argparse
import collections
import json
from pathlib import Path

import gymnasium as gym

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
    parser.add_argument("-o", "--output", type=Path, default=None, help="also write the table as JSON (never overwrites)")
    args = parser.parse_args()
    env = gym.make(args.env, resample_commands=False)
    if args.run is None:
        policy = DefaultPosePolicy(env)
        controller, name = (lambda obs: policy.predict(obs)[0]), "DefaultPosePolicy (standing)"
    else:
        from sgpo_sb3.zoo.evaluation import controllers_of_run

        controller, name = next(iter(controllers_of_run(args.run, args.env).values())), str(args.run)
    rows = {}
    for speed in args.commands:
        obs, _ = env.reset(seed=args.seed, options={"command": (speed, 0.0, 0.0)})
        totals, steps, done = collections.Counter(), 0, False
        while not done:
            obs, _, terminated, truncated, info = env.step(controller(obs))
            totals.update(info["reward_terms"])
            steps, done = steps + 1, terminated or truncated
        rows[speed] = (totals, steps)
    terms = sorted({t for totals, _ in rows.values() for t in totals}, key=lambda t: -max(abs(rows[s][0][t]) for s in rows))
    print(f"{args.env}, {name}, seed {args.seed}: per-term episode return (weighted, dt-scaled) by command v_x")
    print(f"{'term':<26}" + "".join(f"{f'v_x = {s:g}':>12}" for s in rows))
    for term in terms:
        print(f"{term:<26}" + "".join(f"{rows[s][0][term]:>12.2f}" for s in rows))
    print(f"{'total':<26}" + "".join(f"{sum(rows[s][0].values()):>12.2f}" for s in rows))
    print(f"{'steps':<26}" + "".join(f"{rows[s][1]:>12d}" for s in rows))
    if args.output is not None:
        if args.output.exists():
            raise SystemExit(f"reward_terms: error: {args.output} exists; nothing is overwritten")
        record = {
            "env": args.env,
            "controller": name,
            "seed": args.seed,
            "command": "(v_x, 0, 0) held",
            "by_command": {
                f"{s:g}": {"terms": dict(rows[s][0]), "total": sum(rows[s][0].values()), "steps": rows[s][1]} for s in rows
            },
        }
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(json.dumps(record, indent=1) + "\n")
        print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
