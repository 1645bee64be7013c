"""Where one GenPO iteration spends its time: simulator, rollout forward, inverse, compression sample,
backward, optimizer; next to SB3 PPO's on the same env and networks, the models taking turns an iteration at a time.

Everything printed is measured in this run. The rollout is SB3's own ``collect_rollouts`` with the env's
``step`` and the policy's ``forward`` timed; the update repeats ``GenPO.train``'s minibatch loop with each
stage timed (same losses, same optimizer).

    python benchmarks/profile_genpo.py                     # Ant-v5, 8 envs, [400, 200, 100], one thread
    python benchmarks/profile_genpo.py --env sgpo_envs/Velocity-Flat-H1-v0 --net 512 256 128 --compress-batch-size 64
    python benchmarks/profile_genpo.py --compile-flow       # also GenPO with compile_flow=True (its warm-up compiles)
"""

import argparse
import time
from collections import defaultdict
from contextlib import contextmanager

import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.env_util import make_vec_env

import sgpo_envs  # noqa: F401  (registers the sgpo_envs/ tasks for --env)
from sgpo_sb3 import GenPO
from sgpo_sb3.genpo.genpo import compression_loss, first_rows

SECONDS: dict[str, float] = defaultdict(float)


@contextmanager
def timed(stage: str):
    start = time.perf_counter()
    yield
    SECONDS[stage] += time.perf_counter() - start


def timed_method(owner, name: str, stage: str) -> None:
    """Wrap ``owner.name`` so that its calls add to ``stage``."""
    original = getattr(owner, name)

    def wrapper(*args, **kwargs):
        with timed(stage):
            return original(*args, **kwargs)

    setattr(owner, name, wrapper)


def time_rollout_stages(model, prefix: str) -> None:
    """Time the model's simulator steps and policy forwards under ``prefix`` from now on."""
    timed_method(model.env, "step_wait", f"{prefix} simulator (env.step)")
    timed_method(model.policy, "forward", f"{prefix} rollout forward")


def rollout(model, prefix: str) -> None:
    """One collect_rollouts, timed as a whole (its stages through ``time_rollout_stages``)."""
    model.policy.set_training_mode(False)
    callback = CallbackList([])
    callback.init_callback(model)
    with timed(f"{prefix} rollout total"):
        model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=model.n_steps)


def genpo_update(model: GenPO, prefix: str) -> None:
    """GenPO.train's minibatch loop (one epoch per pass, n_epochs passes) with each stage timed."""
    policy = model.policy
    policy.set_training_mode(True)
    for _ in range(model.n_epochs):
        for data in model.rollout_buffer.get(model.batch_size):
            with timed(f"{prefix} inverse + value (evaluate_actions)"):
                values, log_prob, _ = policy.evaluate_actions(data.observations, data.actions)
                ratio = th.exp(log_prob - data.old_log_prob)
                policy_loss = -th.min(data.advantages * ratio, data.advantages * th.clamp(ratio, 0.8, 1.2)).mean()
                loss = policy_loss + model.vf_coef * ((data.returns - values.flatten()) ** 2).mean()
            with timed(f"{prefix} compression sample (generate)"):
                n_fresh = min(len(data.advantages), model.compress_batch_size or len(data.advantages))
                fresh = policy.generate(first_rows(data.observations, n_fresh), policy.sample_latent(n_fresh))
                loss = loss + model.compress_coef * compression_loss(fresh, model.compress_norm)
            with timed(f"{prefix} backward"):
                policy.optimizer.zero_grad()
                loss.backward()
            with timed(f"{prefix} optimizer (clip + Adam)"):
                th.nn.utils.clip_grad_norm_(policy.parameters(), model.max_grad_norm)
                policy.optimizer.step()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="Ant-v5")
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--net", type=int, nargs="+", default=[400, 200, 100])
    parser.add_argument("--compress-batch-size", type=int, default=None)
    parser.add_argument(
        "--compile-flow", action="store_true", help="also GenPO with compile_flow=True, profiled in turn with the others"
    )
    parser.add_argument("--iterations", type=int, default=3, help="profiled iterations per model (figures are their mean)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    shared = dict(n_steps=256, batch_size=512, n_epochs=5, learning_rate=1e-3, seed=args.seed, device="cpu")

    def env():  # one per model: their steps are timed apart
        return make_vec_env(args.env, n_envs=args.n_envs, seed=args.seed)

    def genpo(compile_flow: bool) -> GenPO:
        policy_kwargs = dict(net_arch=dict(pi=args.net, vf=args.net), compile_flow=compile_flow)
        return GenPO("MlpPolicy", env(), policy_kwargs=policy_kwargs, compress_batch_size=args.compress_batch_size, **shared)

    models = {"genpo": genpo(False), **({"compiled": genpo(True)} if args.compile_flow else {})}
    models["ppo"] = PPO(
        "MlpPolicy", env(), policy_kwargs=dict(net_arch=dict(pi=args.net, vf=args.net), activation_fn=th.nn.ELU), **shared
    )
    for prefix, model in models.items():
        model.learn(model.n_steps * model.n_envs)  # warm-up iteration (the compiled flow compiles here)
        time_rollout_stages(model, prefix)
    for _ in range(args.iterations):  # the models take turns, so a slow spell of the machine falls on all of them
        for prefix, model in models.items():
            rollout(model, prefix)
            if prefix == "ppo":
                with timed("ppo update (PPO.train)"):
                    model.train()
            else:
                genpo_update(model, prefix)

    steps = shared["n_steps"] * args.n_envs
    print(
        f"# {args.env}, {args.n_envs} envs, networks {args.net}, rollout {steps} steps, {shared['n_epochs']} epochs of "
        f"minibatch {shared['batch_size']}, "
        f"compression sample {args.compress_batch_size or shared['batch_size']}, torch threads {args.threads}; "
        f"mean of {args.iterations} iterations each, taking turns"
    )
    totals = {
        prefix: sum(
            seconds
            for stage, seconds in SECONDS.items()
            if stage.startswith(prefix + " ") and "simulator" not in stage and "forward" not in stage
        )
        for prefix in models
    }
    for stage, seconds in SECONDS.items():
        total = totals[stage.split(" ")[0]]
        print(f"{stage:<44} {1e3 * seconds / args.iterations:9.1f} ms   {100 * seconds / total:5.1f}% of its iteration")
    for prefix, total in totals.items():
        seconds = total / args.iterations
        print(
            f"iteration: {prefix:<8} {seconds:.2f} s ({steps / seconds:.0f} env-steps/s)   ratio to PPO "
            f"{totals['ppo'] / total:.2f}"
        )


if __name__ == "__main__":
    main()
