"""Can the Franka lift's clipped actions reach its cube and targets? For each point of a grid over the cube's reset
range (on the table) and the target range, the smallest max_j |q_j - q_default_j| / s that puts the gripper site there
with the hand pointing down (within 18 degrees), by SLSQP from several starts: the |a| a policy needs there. SB3 clips
actions to the Box [-1, 1], so a point that needs |a| > 1 is out of the policy's reach.

    python benchmarks/franka_reach.py [--env sgpo_envs/Lift-Cube-Franka-v1] [--json F]

Needs scipy (the ``report`` extra).
"""

import argparse
import itertools

import gymnasium as gym
import mujoco
import numpy as np
from result_files import add_json_flag, refuse_existing, write_figures
from scipy.optimize import minimize

import sgpo_envs  # noqa: F401  (registers the tasks)
from sgpo_envs.tasks.franka_lift import ARM_JOINTS, CUBE_RANGE, CUBE_REST, TARGET_RANGE

HAND_DOWN_COS = 0.95  # the hand's z axis within ~18 degrees of straight down


def needed_action(env, point: np.ndarray, starts: int = 6) -> float | None:
    """The smallest max |a| over the arm's joints with the gripper site at ``point`` (None: no start converged)."""
    model, data = env.model, mujoco.MjData(env.model)
    q0, scale, site = env.default_arm, env.action_scale, env.gripper_site
    data.qpos[:] = env.home.qpos

    def site_pose(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        data.qpos[:ARM_JOINTS] = q
        mujoco.mj_kinematics(model, data)
        return data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3)[:, 2].copy()

    # variables (q, t): minimise t subject to |q_j - q0_j| <= s t, the site at the point, the hand down
    constraints = [
        {"type": "eq", "fun": lambda x: site_pose(x[:ARM_JOINTS])[0] - point},
        {"type": "ineq", "fun": lambda x: -site_pose(x[:ARM_JOINTS])[1][2] - HAND_DOWN_COS},
        {"type": "ineq", "fun": lambda x: scale * x[ARM_JOINTS] - np.abs(x[:ARM_JOINTS] - q0)},
    ]
    bounds = [*map(tuple, model.jnt_range[:ARM_JOINTS]), (0.0, 50.0)]
    best = None
    for start in range(starts):
        q_start = q0 + (np.random.default_rng(start).normal(0.0, 0.3, ARM_JOINTS) if start else 0.0)
        x0 = np.concatenate([q_start, [3.0]])
        result = minimize(lambda x: x[ARM_JOINTS], x0, constraints=constraints, bounds=bounds, method="SLSQP")
        if result.success and (best is None or result.x[ARM_JOINTS] < best):
            best = float(result.x[ARM_JOINTS])
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="sgpo_envs/Lift-Cube-Franka-v1")
    add_json_flag(parser)
    flags = parser.parse_args()
    refuse_existing(parser, flags.json)
    env = gym.make(flags.env).unwrapped
    # the cube's reset range's corners, edge midpoints and centre; the target range's corners
    cube_offsets = itertools.product(*(np.linspace(low, high, 3) for low, high in CUBE_RANGE))
    cube_points = [[*(CUBE_REST[:2] + offset), CUBE_REST[2]] for offset in cube_offsets]
    target_points = [list(p) for p in itertools.product(*TARGET_RANGE)]
    rows = []
    for kind, points in (("cube", cube_points), ("target", target_points)):
        for point in points:
            need = needed_action(env, np.asarray(point, dtype=np.float64))
            rows.append({"kind": kind, "point": [round(float(v), 3) for v in point], "needed_abs_action": need})
            shown = "no solution" if need is None else f"{need:.2f}"
            print(f"{kind:6s} at ({point[0]:.2f}, {point[1]:+.2f}, {point[2]:.2f}): max |a| needed {shown}")
    reachable = sum(row["needed_abs_action"] is not None and row["needed_abs_action"] <= 1.0 for row in rows)
    print(f"{flags.env} (action scale {env.action_scale}): {reachable} of {len(rows)} points within |a| <= 1")
    write_figures(flags.json, {"env": flags.env, "action_scale": env.action_scale, "points": rows})


if __name__ == "__main__":
    main()
