"""Stage-1 throughput: GenPO vs SB3 PPO (Gaussian), predict latency, and exact vs Jacobian likelihood.

Everything printed is measured in this run, on this machine; ratios compare figures from the same run.

    python benchmarks/bench_genpo.py                       # Ant-v5, 8 envs, [400, 200, 100]; with a C++ compiler also
                                                           # GenPO with compile_flow=True (what "auto" runs for long runs)
    python benchmarks/bench_genpo.py --env HalfCheetah-v5 --timesteps 8192
    python benchmarks/bench_genpo.py --compress-batch-size 64   # also GenPO with a 64-state compression sample
    python benchmarks/bench_genpo.py --no-compile-flow          # without the compiled flow (no compilation)
    TORCHINDUCTOR_CACHE_DIR=$(mktemp -d) python benchmarks/bench_genpo.py   # the compiled flow from a cold compile cache
"""

import argparse
import time

import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from timing import deployment_latencies, format_deployment, median_latencies_ms, training_throughputs
from torch import nn

from sgpo_envs import LatentSteerVecEnv
from sgpo_sb3 import GenPO, SteerGenPO
from sgpo_sb3.common.flow.deployment import DeploymentFlow, RolloutStep
from sgpo_sb3.common.flow.flow import has_cxx_compiler, standard_normal_log_prob
from sgpo_sb3.common.flow.policies import AUTO_COMPILE_TIMESTEPS
from sgpo_sb3.zoo.study_cell import cpu_model


def jacobian_log_prob(flow, condition: th.Tensor, augmented: th.Tensor) -> th.Tensor:
    """log pi(a~|s) as the reference code computes it: log N(F^-1(a~)) + log|det dF^-1/da~| via jacrev."""

    def inverse_single(a: th.Tensor, c: th.Tensor) -> th.Tensor:
        return flow.invert(c[None], a[None])[0]

    jacobians = th.func.vmap(th.func.jacrev(inverse_single))(augmented, condition)
    return standard_normal_log_prob(flow.invert(condition, augmented)) + th.linalg.slogdet(jacobians).logabsdet


def rollout_step_latencies(policy, n: int) -> dict[str, float]:
    """Latency (ms) of a rollout step's flow and value on n states (a~ = F(s, z), V(s)): the traced ``RolloutStep``
    the policy runs (linear layers as ``FrozenLinear``, weight stored (in, out), the value network's copy in the
    same graph), and the traced ``DeploymentFlow`` with the flow's own ``nn.Linear`` layers in their place (the
    (out, in) weight through a transposed view) followed by the value network itself."""
    flow = policy.flow
    generator = th.Generator().manual_seed(0)
    condition, z = th.randn(n, flow.condition_dim, generator=generator), th.randn(n, flow.latent_dim, generator=generator)
    with th.no_grad():
        rollout_step = th.jit.trace(RolloutStep(flow, policy.value_net), (condition, condition, z), check_trace=False)
        linear_layers = DeploymentFlow(flow, project=False)
        originals = list(flow.velocity_body)[:-1]
        linear_layers.hidden = nn.Sequential(
            *[
                original if isinstance(original, nn.Linear) else layer
                for layer, original in zip(linear_layers.hidden, originals)
            ]
        )
        linear_flow = th.jit.trace(linear_layers, (condition, z), check_trace=False)
        return median_latencies_ms(
            {
                "rollout_step": lambda: rollout_step(condition, condition, z),
                "linear": lambda: (linear_flow(condition, z), policy.value_net(condition)),
            }
        )


def time_forward_backward(fn, repeats: int) -> float:
    fn()  # warm-up
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="Ant-v5")
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--timesteps", type=int, default=16384, help="timed env steps per algorithm")
    parser.add_argument("--net", type=int, nargs="+", default=[400, 200, 100])
    parser.add_argument("--batch", type=int, default=512, help="batch for the likelihood comparison")
    parser.add_argument("--threads", type=int, default=th.get_num_threads())
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--compress-batch-size", type=int, default=None, help="also time GenPO with this compression sample size"
    )
    parser.add_argument(
        "--compile-flow",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="also time GenPO with compile_flow=True, its compilation the warm-up "
        "(default: where a C++ compiler is on the PATH)",
    )
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    if args.compile_flow is None:
        args.compile_flow = has_cxx_compiler()
        if not args.compile_flow:
            print("# no C++ compiler on the PATH: the compiled flow (torch.compile) is not timed")

    shared = dict(n_steps=256, batch_size=512, n_epochs=5, learning_rate=1e-3, seed=args.seed, device="cpu")

    def env():
        return make_vec_env(args.env, n_envs=args.n_envs, seed=args.seed)

    ppo = PPO(
        "MlpPolicy", env(), policy_kwargs=dict(net_arch=dict(pi=args.net, vf=args.net), activation_fn=th.nn.ELU), **shared
    )
    genpo = GenPO("MlpPolicy", env(), policy_kwargs=dict(net_arch=dict(pi=args.net, vf=args.net)), **shared)
    models = {"ppo": ppo, "genpo": genpo}
    if args.compress_batch_size:
        models["subsample"] = GenPO(
            "MlpPolicy",
            env(),
            policy_kwargs=dict(net_arch=dict(pi=args.net, vf=args.net)),
            compress_batch_size=args.compress_batch_size,
            **shared,
        )

    if args.compile_flow:
        models["compiled"] = GenPO(
            "MlpPolicy", env(), policy_kwargs=dict(net_arch=dict(pi=args.net, vf=args.net), compile_flow=True), **shared
        )

    print(f"# {args.env}, {args.n_envs} envs (DummyVecEnv), torch threads {args.threads}, {cpu_model()}")
    print(
        f"# networks {args.net}; rollout {shared['n_steps']} x {args.n_envs}, {shared['n_epochs']} epochs, minibatch "
        f"{shared['batch_size']}; "
        f"{args.timesteps} timed steps each"
    )
    warmups: dict[str, float] = {}
    throughputs = training_throughputs(models, args.timesteps, warmups)
    ppo_sps, genpo_sps = throughputs["ppo"], throughputs["genpo"]
    print(
        f"training env-steps/s   PPO (Gaussian) {ppo_sps:8.0f}   GenPO {genpo_sps:8.0f}   ratio GenPO/PPO "
        f"{genpo_sps / ppo_sps:.2f}"
    )
    if args.compress_batch_size:
        subsample_sps = throughputs["subsample"]
        print(
            f"training env-steps/s   GenPO, compression sample {args.compress_batch_size} of {shared['batch_size']}: "
            f"{subsample_sps:8.0f}"
            f"   speed-up {subsample_sps / genpo_sps:.2f}x   ratio to PPO {subsample_sps / ppo_sps:.2f}"
        )

    if args.compile_flow:
        compiled_sps = throughputs["compiled"]
        print(
            "training env-steps/s   GenPO, compile_flow=True (what the default 'auto' runs for learn() calls of >= "
            f"{AUTO_COMPILE_TIMESTEPS:,} steps): "
            f"{compiled_sps:8.0f}   speed-up {compiled_sps / genpo_sps:.2f}x   ratio to PPO {compiled_sps / ppo_sps:.2f}"
        )
        compilation_s = warmups["compiled"] - warmups["genpo"]
        saving_s = 1.0 / genpo_sps - 1.0 / compiled_sps  # per env step
        break_even = f"won back after {compilation_s / saving_s:,.0f} env steps" if saving_s > 0 else "not won back"
        print(
            f"  first iteration, with the compilation: {warmups['compiled']:.0f} s (GenPO's {warmups['genpo']:.0f} s): "
            f"{break_even}"
        )

    obs = ppo.get_env().reset()[0]
    latencies = median_latencies_ms(
        {"ppo": lambda: ppo.predict(obs, deterministic=True), "genpo": lambda: genpo.predict(obs, deterministic=True)}
    )
    ppo_ms, genpo_ms = latencies["ppo"], latencies["genpo"]
    print(f"predict latency (1 obs) PPO {ppo_ms:.3f} ms   GenPO {genpo_ms:.3f} ms   ratio {genpo_ms / ppo_ms:.1f}x")
    step = rollout_step_latencies(genpo.policy, args.n_envs)
    print(
        f"rollout step, flow + value ({args.n_envs} states)   RolloutStep {step['rollout_step']:.3f} ms   "
        f"nn.Linear layers and the value network itself {step['linear']:.3f} ms ({step['linear'] / step['rollout_step']:.2f}x)"
    )
    # the deployed SteerGenPO: a latent actor of the same size over this GenPO (untrained: latency does not depend on weights)
    latent = PPO(
        "MlpPolicy",
        LatentSteerVecEnv(make_vec_env(args.env, n_envs=1, seed=args.seed), genpo),
        policy_kwargs=dict(net_arch=args.net),
        device="cpu",
    )
    print(format_deployment(deployment_latencies(SteerGenPO(genpo, latent, device="cpu"), ppo, obs, args.threads)))

    flow = genpo.policy.flow
    generator = th.Generator().manual_seed(args.seed)
    condition = th.randn(args.batch, flow.condition_dim, generator=generator)
    augmented = th.randn(args.batch, flow.latent_dim, generator=generator)

    def closed_form():
        flow.zero_grad()
        flow.log_prob(condition, augmented).mean().backward()

    def with_jacobian():
        flow.zero_grad()
        jacobian_log_prob(flow, condition, augmented).mean().backward()

    with th.no_grad():
        gap = (flow.log_prob(condition, augmented) - jacobian_log_prob(flow, condition, augmented)).abs().max().item()
    exact_s = time_forward_backward(closed_form, 20)
    jac_s = time_forward_backward(with_jacobian, 3)
    print(
        f"log-likelihood fwd+bwd, batch {args.batch}: closed form {1e3 * exact_s:.1f} ms   "
        f"jacrev of inverse {1e3 * jac_s:.1f} ms   speed-up {jac_s / exact_s:.1f}x   (max |difference| {gap:.1e})"
    )


if __name__ == "__main__":
    main()
