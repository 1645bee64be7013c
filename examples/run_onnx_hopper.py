"""Run an exported Hopper controller with onnxruntime and MuJoCo only: no torch, no Stable-Baselines3, no Gymnasium.

    sgpo export logs/steergenpo/Hopper-v5_1 --env Hopper-v5 -o hopper.onnx
    python examples/run_onnx_hopper.py hopper.onnx [--episodes 3] [--seed 0] [--model-xml PATH]

The loop is what a robot runtime does: read the state, build the observation, run the exported
file (normalisers, latent actor and flow are inside it), write the action. Hopper-v5's observation,
reward and termination are written out below (Gymnasium's definitions, frame skip 4). The model XML
is Gymnasium's ``hopper.xml``, located without importing Gymnasium.
"""

import argparse
import importlib.util
from pathlib import Path

import mujoco
import numpy as np
import onnxruntime

FRAME_SKIP = 4
MAX_STEPS = 1000
RESET_NOISE = 5e-3
HEALTHY_Z, HEALTHY_ANGLE, HEALTHY_STATE = 0.7, 0.2, 100.0
CTRL_COST_WEIGHT = 1e-3


def gymnasium_hopper_xml() -> Path:
    spec = importlib.util.find_spec("gymnasium")  # finds the package folder; does not import it
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("Gymnasium's hopper.xml not found: pass --model-xml")
    return Path(spec.submodule_search_locations[0]) / "envs" / "mujoco" / "assets" / "hopper.xml"


def observation(data: mujoco.MjData) -> np.ndarray:
    """Hopper-v5: qpos without the x position, and qvel clipped to +/-10: (11,) float32."""
    return np.concatenate([data.qpos[1:], np.clip(data.qvel, -10.0, 10.0)]).astype(np.float32)


def healthy(data: mujoco.MjData) -> bool:
    state = np.concatenate([data.qpos[2:], data.qvel])
    return bool(np.all(np.abs(state) < HEALTHY_STATE) and data.qpos[1] > HEALTHY_Z and abs(data.qpos[2]) < HEALTHY_ANGLE)


def episode(session: onnxruntime.InferenceSession, model: mujoco.MjModel, rng: np.random.Generator) -> tuple[float, int]:
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    data.qpos[:] += rng.uniform(-RESET_NOISE, RESET_NOISE, model.nq)
    data.qvel[:] += rng.uniform(-RESET_NOISE, RESET_NOISE, model.nv)
    mujoco.mj_forward(model, data)
    dt = model.opt.timestep * FRAME_SKIP
    total = 0.0
    for step in range(1, MAX_STEPS + 1):
        action = session.run(None, {"observation": observation(data)[None]})[0][0]
        x_before = data.qpos[0]
        data.ctrl[:] = action
        mujoco.mj_step(model, data, nstep=FRAME_SKIP)
        total += (data.qpos[0] - x_before) / dt + 1.0 - CTRL_COST_WEIGHT * float(np.sum(np.square(action)))
        if not healthy(data):
            return total, step
    return total, MAX_STEPS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("controller", type=Path, help="an exported Hopper-v5 controller (.onnx)")
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model-xml", type=Path, default=None)
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    try:
        session = onnxruntime.InferenceSession(str(args.controller))
    except Exception as error:  # onnxruntime raises its own exception types for missing or malformed files
        parser.error(f"{args.controller} is not an ONNX controller onnxruntime can load ({type(error).__name__}: {error})")
    if [i.name for i in session.get_inputs()] != ["observation"]:
        parser.error(f"{args.controller} is not an exported sgpo controller (its input is not 'observation')")
    model = mujoco.MjModel.from_xml_path(str(args.model_xml or gymnasium_hopper_xml()))
    rng = np.random.default_rng(args.seed)
    for index in range(args.episodes):
        total, steps = episode(session, model, rng)
        print(f"episode {index}: return {total:.2f} in {steps} steps")


if __name__ == "__main__":
    main()
