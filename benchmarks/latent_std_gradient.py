"""What moves the stage-2 latent std: the gradient that PPO's loss puts on the Gaussian latent actor's log std, from
fresh rollouts of a steer run's checkpoints, beside the gradient on its mean network.

    python benchmarks/latent_std_gradient.py --env HalfCheetah-v5 \
        --run runs/heldout/HalfCheetah-v5/steergenpo/<cell>/steergenpo/HalfCheetah-v5_1 [--steps 30000 300000] \
        [--rollouts 4] [--seed 7000]

Each rollout is what SB3's PPO collects for one update (n_steps x n_envs latent actions z ~ N(mu(s), std^2), GAE
advantages from the run's own critic), split into the run's minibatches with their advantages normalised, as PPO
does. At the start of an update (probability ratio 1, so the clip is inactive) the surrogate loss -A r puts

    d/d log_std_i = -mean(A (eps_i^2 - 1)),    eps = (z - mu) / std

on each latent dimension i, and the entropy bonus adds -ent_coef to every log std. Adam scales each parameter's
step by its gradient's running spread, so what moves a parameter steadily is its gradient's mean across
minibatches relative to its spread there: the table's "sum / spread" (the mean over dimensions, with a 95%
interval over minibatches).

The mean mu(s) is a network, so its gradient is a vector over all its weights; what moves it steadily is the part
the minibatches share. "mean net agreement" is the mean cosine between the surrogate's gradients of two different
minibatches on the mean network's weights (0 where they share nothing; r^2 / (1 + r^2) where the shared part is r
times the rest), "log std agreement" the same on the log stds, and "mu rms" how far the mean has moved from the warm
start's mu = 0 (the root mean square of mu(s) over the rollout's states and latent dimensions). The run's
normalisers are used as saved (not updated). A steer run's zips are SB3 models (unpickled): trusted input only.
"""

import argparse
import json
from pathlib import Path

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

from sgpo_envs import LatentSteerVecEnv
from sgpo_sb3.common.normalization import NormalizerStatistics, statistics_npz
from sgpo_sb3.zoo.runs import checkpoint_vecnormalize, checkpoints
from sgpo_sb3.zoo.steering import saved_latent_wrapper
from sgpo_sb3.zoo.study_cell import cpu_model


def latent_env(env_id: str, wrapper: dict, statistics: Path, n_envs: int, seed: int):
    """The steer run's training env: the task, the latent wrapper around its frozen base, the run's VecNormalize
    statistics (frozen)."""
    venv = make_vec_env(env_id, n_envs=n_envs, seed=seed)
    steer = LatentSteerVecEnv(
        venv,
        wrapper["base"],
        latent_penalty=wrapper["latent_penalty"],
        latent_bound=wrapper["latent_bound"],
        base_normalization=wrapper.get("base_normalization"),
        device="cpu",
        base_sha256=wrapper.get("base_sha256"),
    )
    normalized = NormalizerStatistics.load(statistics).restore(steer)
    normalized.training = False
    return normalized


def agreement(gradients: np.ndarray) -> tuple[float, list[float]]:
    """The mean cosine between the rows of (minibatches, parameters) gradients, over pairs of different rows, and an
    approximate 95% interval (from each row's mean cosine to the others, as if those were independent)."""
    unit = gradients / np.linalg.norm(gradients, axis=1, keepdims=True)
    cosines = unit @ unit.T
    n = len(unit)
    per_row = (cosines.sum(1) - np.diag(cosines)) / (n - 1)
    mean = float(per_row.mean())
    half = 1.96 * float(per_row.std(ddof=1)) / np.sqrt(n)
    return mean, [mean - half, mean + half]


def surrogate_gradients(model: PPO, seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    """For one fresh rollout, the surrogate loss's gradient on the latent log stds, (minibatches, latent dim), and on
    the mean network's weights, (minibatches, weights), and the mean square of mu(s) over the rollout."""
    model.set_random_seed(seed)
    _, callback = model._setup_learn(model.n_steps * model.n_envs, callback=None, reset_num_timesteps=True)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
    policy = model.policy
    mean_weights = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    log_std_grads, mean_grads, mean_square = [], [], []
    for batch in model.rollout_buffer.get(model.batch_size):
        distribution = policy.get_distribution(batch.observations)
        advantages = batch.advantages
        advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        # at the start of an update the ratio is 1 and the clip inactive: the surrogate's gradient is -A grad log p
        surrogate = -(advantages * distribution.log_prob(batch.actions)).mean()
        log_std_grad, *weight_grads = th.autograd.grad(surrogate, [policy.log_std, *mean_weights])
        log_std_grads.append(log_std_grad.numpy())
        mean_grads.append(th.cat([grad.flatten() for grad in weight_grads]).numpy())
        mean_square.append(float((distribution.distribution.mean.detach() ** 2).mean()))
    return np.stack(log_std_grads), np.stack(mean_grads), float(np.mean(mean_square))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", required=True)
    parser.add_argument("--run", required=True, type=Path, help="a steer run folder (<log>/steergenpo/<ENV>_<id>)")
    parser.add_argument("--steps", type=int, nargs="+", default=None, help="checkpoints (default: first and last)")
    parser.add_argument("--rollouts", type=int, default=4, help="fresh rollouts per checkpoint")
    parser.add_argument("--seed", type=int, default=7000, help="env seed of the first rollout")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows to this JSON file")
    args = parser.parse_args()
    th.set_num_threads(1)
    wrapper = saved_latent_wrapper(args.run, args.env)
    saved = dict(checkpoints(args.run))
    if not saved:
        parser.error(f"{args.run} has no checkpoints")
    steps = args.steps or [min(saved), max(saved)]
    missing = [step for step in steps if step not in saved]
    if missing:
        parser.error(f"{args.run} has no checkpoint at {missing} (it has {sorted(saved)})")
    print(f"{args.env}, {args.run}: {args.rollouts} rollouts per checkpoint, env seeds from {args.seed}")
    rows = []
    print(
        "| steps | latent std | surrogate's gradient | entropy bonus's | sum | its spread over minibatches | "
        "sum / spread [95% interval] | log std agreement [95%] | mean net agreement [95%] | mu rms |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for step in steps:
        model = PPO.load(saved[step], device="cpu", tensorboard_log=None, verbose=0)
        env = latent_env(args.env, wrapper, statistics_npz(checkpoint_vecnormalize(args.run, step)), model.n_envs, args.seed)
        model.set_env(env)
        rollouts = [surrogate_gradients(model, args.seed + k) for k in range(args.rollouts)]
        log_std_grads, mean_grads, mean_squares = zip(*rollouts)
        surrogate, mean_net = np.concatenate(log_std_grads), np.concatenate(mean_grads)
        entropy = 0.0 - model.ent_coef  # the entropy bonus's gradient on every log std (0.0 - 0.0 prints as +0)
        total = surrogate + entropy
        spread = float(total.std(0, ddof=1).mean())
        # the mean log std's drift per Adam step, in units of the step size: mean gradient / its minibatch spread
        per_minibatch = total.mean(1) / spread
        ratio = float(per_minibatch.mean())
        half = 1.96 * float(per_minibatch.std(ddof=1)) / np.sqrt(len(per_minibatch))
        std = float(th.exp(model.policy.log_std.detach()).mean())
        # with advantages independent of eps, a minibatch's gradient has spread sqrt(E[A^2] E[(eps^2 - 1)^2] / n)
        independent = float(np.sqrt(2 / model.batch_size))
        mu_rms = float(np.sqrt(np.mean(mean_squares)))
        (log_std_agreement, log_std_ci), (mean_net_agreement, mean_net_ci) = agreement(surrogate), agreement(mean_net)
        rows.append(
            dict(
                steps=step,
                latent_std=std,
                surrogate=float(surrogate.mean()),
                entropy_bonus=entropy,
                sum=float(total.mean()),
                spread=spread,
                spread_if_independent=independent,
                sum_over_spread=ratio,
                sum_over_spread_ci95=[ratio - half, ratio + half],
                log_std_agreement=log_std_agreement,
                log_std_agreement_ci95=log_std_ci,
                mean_net_agreement=mean_net_agreement,
                mean_net_agreement_ci95=mean_net_ci,
                mu_rms=mu_rms,
                minibatches=len(per_minibatch),
            )
        )
        print(
            f"| {step} | {std:.3f} | {surrogate.mean():+.4f} | {entropy:+.4f} | {total.mean():+.4f} | {spread:.4f} | "
            f"{ratio:+.3f} [{ratio - half:+.3f}, {ratio + half:+.3f}] | {log_std_agreement:+.3f} [{log_std_ci[0]:+.3f}, "
            f"{log_std_ci[1]:+.3f}] | {mean_net_agreement:+.3f} [{mean_net_ci[0]:+.3f}, {mean_net_ci[1]:+.3f}] | "
            f"{mu_rms:.3f} |"
        )
        env.close()
    print(f"spread if the advantages were independent of the latent noise: sqrt(2 / batch size) = {independent:.4f}")
    if args.json is not None:
        meta = dict(env=args.env, run=str(args.run), rollouts=args.rollouts, seed=args.seed, cpu_model=cpu_model())
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(dict(meta, rows=rows), indent=1) + "\n")


if __name__ == "__main__":
    main()
