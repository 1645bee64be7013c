"""Where in frequency a velocity-task controller's actions put their variance, on one of the paper's paths with the
shared planner (the episodes of ``sgpo paths``, same seeds and settings): the variance (per joint about its mean,
summed over joints) in frequency bands, the frequency of the spectrum's peak, and beside it the feet's stepping:
touchdowns per foot and second, and the mean length of a foot's air phase.

    python benchmarks/action_spectrum.py --env sgpo_envs/Velocity-Flat-G1-Legs-v1 --run RUN [--run ...] \
        [--path figure-eight] [--turn-speed 0.3] [--episodes 3] [--seed 1000]

``sgpo paths`` reports the share of the power above 5 Hz; this splits the variance further, so a fast oscillation
of the actions can be told from a gait whose own rhythm is fast. Run folders hold SB3 model zips: trusted input only.
"""

import argparse
import itertools
from pathlib import Path

import numpy as np
import torch as th

from sgpo_envs.planning import PlannerParams, reference_paths
from sgpo_sb3.zoo.evaluation import controllers_of_run
from sgpo_sb3.zoo.path_following import follow_path, variance_above, velocity_env
from sgpo_sb3.zoo.velocity import velocity_task

BANDS_HZ = (0.0, 2.0, 5.0, 10.0)  # edges; the last band runs to the control rate's Nyquist frequency


def band_variances(actions: np.ndarray, dt: float) -> list[float]:
    """The actions' variance in each band of BANDS_HZ: (T, d) -> one figure per band (they sum to the variance)."""
    above = [variance_above(actions, dt, edge) for edge in BANDS_HZ]
    return [low - high for low, high in itertools.pairwise(above)] + [above[-1]]


def peak_frequency(actions: np.ndarray, dt: float) -> float:
    """The frequency (Hz) where the actions' power spectrum, summed over joints, peaks (mean removed)."""
    spectrum = np.sum(np.abs(np.fft.rfft(actions - actions.mean(axis=0), axis=0)) ** 2, axis=1)
    return float(np.fft.rfftfreq(len(actions), dt)[1:][np.argmax(spectrum[1:])])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", required=True)
    parser.add_argument("--run", action="append", required=True, type=Path)
    parser.add_argument("--path", default="figure-eight", choices=sorted(reference_paths()))
    parser.add_argument("--turn-speed", type=float, default=0.0)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--seed", type=int, default=1000)
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    th.set_num_threads(1)
    path = reference_paths()[args.path]
    params = PlannerParams(turn_speed=args.turn_speed)
    env = velocity_env(args.env, path.time_limit_s)
    dt = float(velocity_task(env, args.env).dt)
    bands = [f"{low:g}-{high:g} Hz" for low, high in itertools.pairwise(BANDS_HZ)] + [f"> {BANDS_HZ[-1]:g} Hz"]
    print(f"{args.env}, {args.path}, turn speed {args.turn_speed}, {args.episodes} episodes (seeds {args.seed}..), dt {dt}")
    print(
        "| controller | run | variance | " + " | ".join(bands) + " | peak (Hz) | touchdowns per foot and s | air phase (s) |"
    )
    print("|---|---|---|" + "---|" * len(bands) + "---|---|---|")
    for run in args.run:
        for label, controller in controllers_of_run(run, args.env).items():
            rows, peaks, rates, air = [], [], [], []
            for episode in range(args.episodes):
                taken: list[np.ndarray] = []
                contacts: list[list[bool]] = []  # each foot's contact after the previous step

                def recording(obs, controller=controller, taken=taken, contacts=contacts):
                    contacts.append(list(env.unwrapped.last_contacts))  # type: ignore[attr-defined]
                    action = np.asarray(controller(obs))
                    taken.append(action)
                    return action

                follow_path(recording, env, path, args.seed + episode, params)
                actions, touching = np.array(taken), np.array(contacts)
                rows.append(band_variances(actions, dt))
                peaks.append(peak_frequency(actions, dt))
                touchdowns = int(np.sum(touching[1:] & ~touching[:-1]))
                rates.append(touchdowns / touching.shape[1] / (len(touching) * dt))
                air.append(float(np.sum(~touching[1:])) * dt / max(touchdowns, 1))  # air steps per completed air phase
            mean = np.mean(rows, axis=0)
            print(
                f"| {label} | {run.name} | {mean.sum():.3f} | "
                + " | ".join(f"{v:.3f}" for v in mean)
                + f" | {', '.join(f'{p:.2f}' for p in peaks)} | {', '.join(f'{r:.2f}' for r in rates)} | "
                f"{', '.join(f'{a:.3f}' for a in air)} |"
            )
    env.close()


if __name__ == "__main__":
    main()
