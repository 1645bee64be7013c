"""Numerics of the coupled flow: invertibility, exact likelihood, factorised velocity."""

import copy
import gc
import shutil
import weakref

import numpy as np
import pytest
import torch as th
from conftest import SMALL_POLICY, make_genpo, roughen

from sgpo_sb3 import CoupledFlow, GenPO
from sgpo_sb3.common.flow import flow as flow_module
from sgpo_sb3.common.flow import policies as policies_module
from sgpo_sb3.common.flow.flow import Mish
from sgpo_sb3.common.flow.policies import AUTO_COMPILE_TIMESTEPS


def reference_generate(flow: CoupledFlow, condition: th.Tensor, z: th.Tensor) -> th.Tensor:
    """The forward map exactly as the paper writes it, with v(u, s, t_i) on the concatenated input."""
    p, dt = flow.mixing, 1.0 / flow.flow_steps
    x, y = z.chunk(2, dim=-1)
    for i in range(flow.flow_steps):
        x = x + dt * flow.velocity(y, condition, i)
        y = y + dt * flow.velocity(x, condition, i)
        x = p * x + (1 - p) * y
        y = p * y + (1 - p) * x
    return th.cat([x, y], dim=-1)


def policies(dtype):
    """Random (near-identity and roughened) and briefly trained policies, d in {1, 6}."""
    fresh = make_genpo("Pendulum-v1", seed=3).policy
    rough = make_genpo("HalfCheetah-v5", seed=4).policy
    # scale 1: actions of std ~1.2, max ~6. Much rougher flows (actions in the hundreds) lose
    # float32 invertibility to round-off growth; float64 stays exact (see test below).
    roughen(rough, scale=1.0)
    return [p.to(dtype) for p in (fresh, rough)]


@pytest.mark.parametrize("dtype,tol", [(th.float32, 1e-5), (th.float64, 1e-11)])
def test_inverse_of_forward_is_identity(dtype, tol, trained_pendulum, trained_cheetah):
    generator = th.Generator().manual_seed(0)
    for policy in [*policies(dtype), copy.deepcopy(trained_pendulum.policy), copy.deepcopy(trained_cheetah.policy)]:
        policy = policy.to(dtype)  # copies: the session fixtures stay float32
        obs_dim = policy.observation_space.shape[0]
        obs = th.randn(4000, obs_dim, generator=generator, dtype=dtype)
        z = th.randn(4000, policy.latent_dim, generator=generator, dtype=dtype)
        with th.no_grad():
            recovered = policy.invert(obs, policy.generate(obs, z))
        assert (recovered - z).abs().max().item() < tol


def rough_cheetah_batch(seed: int, scale: float, n: int):
    """A float64 HalfCheetah flow roughened by ``scale``, with n random observations and latents."""
    policy = make_genpo("HalfCheetah-v5", seed=seed).policy.double()
    roughen(policy, scale=scale)
    obs = th.randn(n, policy.observation_space.shape[0], dtype=th.float64)
    return policy, obs, th.randn(n, policy.latent_dim, dtype=th.float64)


def test_float64_inverse_of_very_rough_flow():
    policy, obs, z = rough_cheetah_batch(seed=4, scale=3.0, n=2000)
    with th.no_grad():
        assert (policy.invert(obs, policy.generate(obs, z)) - z).abs().max().item() < 1e-8


def test_factorised_velocity_equals_paper_form():
    policy, obs, z = rough_cheetah_batch(seed=5, scale=1.0, n=256)
    with th.no_grad():
        fast = policy.flow.generate(obs, z)
        paper = reference_generate(policy.flow, obs, z)
    assert th.allclose(fast, paper, atol=1e-12, rtol=1e-12)


@pytest.mark.parametrize(
    "env_id,latent_std", [("Pendulum-v1", 1.0), ("MountainCarContinuous-v0", 1.0), ("Reacher-v5", 1.0), ("Reacher-v5", 0.3)]
)
def test_closed_form_log_prob_matches_autograd_jacobian(env_id, latent_std):
    """log N(F^-1(a~); 0, sigma^2) - 2dN log p == log N(F^-1(a~); 0, sigma^2) + log|det dF^-1/da~| (autograd, float64)."""
    policy = make_genpo(env_id, seed=6, policy_kwargs=dict(SMALL_POLICY, latent_std=latent_std)).policy.double()
    roughen(policy, scale=2.0)
    flow = policy.flow
    latent_log_density = th.distributions.Normal(th.tensor(0.0, dtype=th.float64), latent_std)
    generator = th.Generator().manual_seed(1)
    for _ in range(20):
        condition = th.randn(1, flow.condition_dim, generator=generator, dtype=th.float64)
        augmented = 2.0 * th.randn(1, flow.latent_dim, generator=generator, dtype=th.float64)
        jacobian = th.autograd.functional.jacobian(lambda a, c=condition: flow.invert(c, a[None])[0], augmented[0])
        log_det_inverse = th.linalg.slogdet(jacobian).logabsdet
        latent_log_prob = latent_log_density.log_prob(flow.invert(condition, augmented)).sum(-1)
        autograd_log_prob = latent_log_prob + log_det_inverse
        closed_form = flow.log_prob(condition, augmented)
        assert abs(closed_form.item() - autograd_log_prob.item()) < 1e-9
        assert abs(log_det_inverse.item() + flow.log_det_jacobian) < 1e-9


@pytest.mark.parametrize("roughness,latent_std", [(0.0, 1.0), (1.0, 1.0), (1.5, 1.0), (1.0, 0.4)])
def test_density_integrates_to_one_for_d1(roughness, latent_std):
    """For d = 1, integrate exp(log pi(a~ | s)) over a 2-D grid that covers the samples."""
    policy = make_genpo("Pendulum-v1", seed=7, policy_kwargs=dict(SMALL_POLICY, latent_std=latent_std)).policy.double()
    if roughness:
        roughen(policy, scale=roughness)
    n = 301
    for state in th.randn(3, 3, generator=th.Generator().manual_seed(2), dtype=th.float64):
        with th.no_grad():
            samples = policy.flow.generate(state.expand(20000, 3), policy.sample_latent(20000))
        low, high = samples.min(0).values - 1.0, samples.max(0).values + 1.0
        gx, gy = (th.linspace(low[k].item(), high[k].item(), n, dtype=th.float64) for k in range(2))
        xx, yy = th.meshgrid(gx, gy, indexing="ij")
        points = th.stack([xx.flatten(), yy.flatten()], dim=-1)
        with th.no_grad():
            density = policy.flow.log_prob(state.expand(points.shape[0], 3), points).exp()
        cell = (gx[1] - gx[0]).item() * (gy[1] - gy[0]).item()
        assert abs(density.sum().item() * cell - 1.0) < 1e-4


def test_first_ppo_ratio_is_one(trained_cheetah):
    """Collect a rollout; at the first minibatch exp(new - old log-prob) is 1 up to round-off: the rollout's
    log-prob (from the latent) equals evaluate_actions' (through the inverse)."""
    model = trained_cheetah
    model.policy.set_training_mode(False)
    from stable_baselines3.common.callbacks import CallbackList

    callback = CallbackList([])
    callback.init_callback(model)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=model.n_steps)
    data = next(model.rollout_buffer.get(model.batch_size))
    with th.no_grad():
        values, log_prob, entropy = model.policy.evaluate_actions(data.observations, data.actions)
    assert entropy is None and log_prob.shape == (model.batch_size,) and data.actions.shape[-1] == model.policy.latent_dim
    assert th.allclose(values.flatten(), data.old_values, atol=1e-5)
    ratio = th.exp(log_prob - data.old_log_prob)
    assert (ratio - 1).abs().max().item() < 1e-4


class AtenMish(th.nn.Mish):
    """ATen's fused mish kernel (a subclass, so the networks keep it instead of the written-out Mish)."""


def test_written_out_mish_equals_aten_mish_to_round_off():
    x = th.linspace(-40.0, 40.0, 20001, dtype=th.float64)
    for dtype, tol in ((th.float32, 2e-6), (th.float64, 1e-13)):
        fast, aten = x.to(dtype).requires_grad_(), x.to(dtype).requires_grad_()
        Mish()(fast).sum().backward()
        th.nn.functional.mish(aten).sum().backward()
        assert (Mish()(fast) - th.nn.functional.mish(aten)).abs().max().item() < tol * 40
        assert (fast.grad - aten.grad).abs().max().item() < tol * 40
    policy = make_genpo("Pendulum-v1").policy
    assert all(not isinstance(m, th.nn.Mish) for m in policy.modules()) and any(isinstance(m, Mish) for m in policy.modules())


def test_a_few_genpo_updates_are_the_same_with_aten_mish():
    """The written-out Mish (the default) against ATen's kernel: the same updates to round-off (a fixed learning
    rate: the KL-adaptive schedule's discrete steps would turn a round-off difference into another rate)."""
    runs = []
    for activation_fn in (th.nn.Mish, AtenMish):
        kwargs = dict(policy_kwargs={**SMALL_POLICY, "activation_fn": activation_fn}, learning_rate=3e-4, desired_kl=None)
        model = make_genpo("Pendulum-v1", seed=7, **kwargs)
        model.learn(3 * model.n_steps)
        runs.append(th.nn.utils.parameters_to_vector(model.policy.parameters()).detach())
    assert any(isinstance(m, AtenMish) for m in model.policy.modules())
    assert (runs[0] - runs[1]).abs().max().item() < 1e-6


def test_a_few_genpo_updates_are_the_same_with_the_written_form_in_rollouts():
    """Rollouts, predict and decode run the flow merged and traced (merged_inference, the default; a rollout's values
    from the value network's copy in the same graph); with it off they run CoupledFlow.generate and the value network.
    The same updates to round-off (fixed learning rate, as above), and the same rollouts: actions and values."""
    runs = []
    for merged_inference in (True, False):
        kwargs = dict(
            policy_kwargs={**SMALL_POLICY, "merged_inference": merged_inference}, learning_rate=3e-4, desired_kl=None
        )
        model = make_genpo("Pendulum-v1", seed=7, **kwargs)
        model.learn(3 * model.n_steps)
        buffer = model.rollout_buffer
        runs.append(
            (th.nn.utils.parameters_to_vector(model.policy.parameters()).detach(), buffer.actions.copy(), buffer.values.copy())
        )
    assert model.policy.merged_inference is False
    assert (runs[0][0] - runs[1][0]).abs().max().item() < 1e-5
    np.testing.assert_allclose(runs[0][1], runs[1][1], rtol=0, atol=1e-4)
    assert np.abs(runs[1][2]).max() > 0.1  # values the update moved away from the initial ~0
    np.testing.assert_allclose(runs[0][2], runs[1][2], rtol=0, atol=1e-4)


def test_mish_exp_form_is_mish_to_round_off():
    from sgpo_sb3.common.flow.flow import mish_exp_form

    x = th.cat(
        [
            th.linspace(-100.0, 100.0, 200001, dtype=th.float64),
            th.tensor([-1e30, 19.999, 20.0, 20.001, 44.5, 89.0, 1e30], dtype=th.float64),
        ]
    )
    exact = th.nn.functional.mish(x)
    for dtype, tol in ((th.float32, 1e-6), (th.float64, 1e-14)):
        form = mish_exp_form(x.to(dtype)).double()
        assert bool(th.isfinite(form).all()) and float(((form - exact).abs() / exact.abs().clamp(min=1.0)).max()) < tol


def test_compile_flow_auto_compiles_long_runs_on_a_cpu_with_a_compiler(monkeypatch, tmp_path):
    """The default compile_flow="auto" decides per learn() call: the update is compiled for runs of at least
    AUTO_COMPILE_TIMESTEPS steps when a C++ compiler is there; True and False hold for every run; "auto" is what a
    saved model keeps."""
    model = make_genpo("Pendulum-v1")
    policy = model.policy
    assert policy.compile_flow == "auto" and not policy.flow.compile_flow
    monkeypatch.setattr(policies_module, "has_cxx_compiler", lambda: True)
    assert policy.compile_for_run(AUTO_COMPILE_TIMESTEPS) and policy.flow.compile_flow and policy.flow.eager_on_compile_error
    assert not policy.compile_for_run(AUTO_COMPILE_TIMESTEPS - 1) and not policy.flow.compile_flow
    monkeypatch.setattr(policies_module, "has_cxx_compiler", lambda: False)
    assert not policy.compile_for_run(10 * AUTO_COMPILE_TIMESTEPS)
    for setting in (True, False):
        fixed = make_genpo("Pendulum-v1", policy_kwargs={**SMALL_POLICY, "compile_flow": setting}).policy
        assert fixed.compile_for_run(1) is setting and fixed.compile_for_run(10 * AUTO_COMPILE_TIMESTEPS) is setting
        assert not fixed.flow.eager_on_compile_error
    model.save(tmp_path / "genpo.zip")
    assert GenPO.load(tmp_path / "genpo.zip").policy.compile_flow == "auto"
    for bad in ("yes", 1):
        with pytest.raises(ValueError, match="compile_flow must be True, False or 'auto'"):
            make_genpo("Pendulum-v1", policy_kwargs={**SMALL_POLICY, "compile_flow": bad})


def test_auto_does_not_compile_again_after_a_failed_compilation(monkeypatch):
    """A flow whose compilation failed under "auto" stays in the written form for the later runs of its policy."""
    policy = make_genpo("Pendulum-v1").policy
    monkeypatch.setattr(policies_module, "has_cxx_compiler", lambda: True)
    assert policy.compile_for_run(AUTO_COMPILE_TIMESTEPS)
    policy.flow.compile_error = "RuntimeError: the backend failed"
    assert not policy.compile_for_run(AUTO_COMPILE_TIMESTEPS) and not policy.flow.compile_flow


def test_a_failed_compilation_raises_or_under_auto_warns_and_runs_the_written_form(monkeypatch):
    """compile_flow=True surfaces a torch.compile failure; under "auto" (eager_on_compile_error) the map warns once,
    turns compile_flow off and returns the written form's result."""

    def failing_compile(function, **kwargs):
        def compiled(*args):
            raise RuntimeError("the backend failed")

        return compiled

    flow = CoupledFlow(2, 3, [8])
    condition, z = th.randn(4, 3), th.randn(4, 4)
    expected = flow.generate(condition, z)
    monkeypatch.setattr(th, "compile", failing_compile)
    monkeypatch.setattr(flow_module, "has_cxx_compiler", lambda: True)
    flow.compile_flow = True
    with pytest.raises(RuntimeError, match="the backend failed"):
        flow.generate(condition, z)
    flow.eager_on_compile_error = True
    with pytest.warns(UserWarning, match="torch.compile of the flow failed .*the backend failed"):
        result = flow.generate(condition, z)
    assert th.equal(result, expected) and not flow.compile_flow
    assert th.equal(flow.invert(condition, result), flow.invert(condition, expected))  # no second attempt


@pytest.mark.slow
@pytest.mark.skipif(
    not any(shutil.which(name) for name in flow_module.CXX_COMPILERS), reason="torch.compile on a CPU needs a C++ compiler"
)
def test_a_few_genpo_updates_are_the_same_with_the_compiled_flow():
    """compile_flow runs the flow's maps through torch.compile in the update (Mish in its exp form): the same
    updates to round-off (fixed learning rate, as above)."""
    runs = []
    for compile_flow in (False, True):
        kwargs = dict(policy_kwargs={**SMALL_POLICY, "compile_flow": compile_flow}, learning_rate=3e-4, desired_kl=None)
        model = make_genpo("Pendulum-v1", seed=7, **kwargs)
        model.learn(3 * model.n_steps)
        runs.append(th.nn.utils.parameters_to_vector(model.policy.parameters()).detach())
    assert model.policy.flow.compile_flow and model.policy.flow in flow_module._COMPILED_MAPS
    assert (runs[0] - runs[1]).abs().max().item() < 1e-5
    flow = weakref.ref(model.policy.flow)
    del model
    gc.collect()
    assert flow() is None  # the compiled maps do not keep the flow alive


@pytest.mark.parametrize("activation", [th.nn.Mish, th.nn.ELU, th.nn.Tanh])
@pytest.mark.parametrize("flow_steps, mixing", [(1, 1.0), (3, 0.9), (5, 0.5)])
def test_deployment_flow_is_the_flows_action_map_to_round_off(activation, flow_steps, mixing):
    """DeploymentFlow merges F's linear pieces (first layer halves, dt, both mixing lines, biases, h) into matrix
    products: on a strongly non-linear flow it returns h(F(s, z)) to float32 round-off."""
    from sgpo_sb3.common.flow.deployment import DeploymentFlow

    th.manual_seed(0)
    flow = CoupledFlow(3, 5, [32, 16], activation_fn=activation, flow_steps=flow_steps, mixing=mixing, time_net_arch=[8])
    generator = th.Generator().manual_seed(1)
    with th.no_grad():
        for parameter in flow.parameters():
            parameter.add_(2.0 * th.randn(parameter.shape, generator=generator) / np.sqrt(parameter.shape[-1]))
    condition, z = th.randn(256, 5, generator=generator), th.randn(256, 6, generator=generator)
    with th.no_grad():
        expected = flow.generate(condition, z)
        merged, merged_action = DeploymentFlow(flow, project=False)(condition, z), DeploymentFlow(flow)(condition, z)
        reference = flow.double().generate(condition.double(), z.double())
    for form, written, exact in (
        (merged, expected, reference),
        (merged_action, flow.project(expected), flow.project(reference)),
    ):
        scale = float(exact.abs().max())
        assert scale > 1.0 and form.shape == written.shape  # far from the identity
        # as close to the float64 map as the flow's own float32 form is (a few ulps of the largest action)
        assert float((form.double() - exact).abs().max()) <= 4 * float((written.double() - exact).abs().max()) + 1e-6 * scale


def test_deployment_flow_and_rollout_step_read_their_networks_once():
    """DeploymentFlow and RolloutStep hold copies of every weight they multiply by (linear layers as FrozenLinear,
    stored (in, out); the value network's (1, k) last layer too, whose transpose is contiguous already) and no
    parameter: a later change to the flow or the value network leaves them as built, as the merged constants are."""
    from sgpo_sb3.common.flow.deployment import DeploymentFlow, FrozenLinear, RolloutStep

    th.manual_seed(0)
    flow = CoupledFlow(3, 5, [32, 16, 8], time_net_arch=[8])
    value_net = th.nn.Sequential(th.nn.Linear(5, 8), th.nn.Mish(), th.nn.Linear(8, 1))
    deployment, rollout_step = DeploymentFlow(flow), RolloutStep(flow, value_net)
    assert list(deployment.parameters()) == [] and list(rollout_step.parameters()) == []
    frozen = [layer for layer in deployment.hidden if isinstance(layer, FrozenLinear)]
    assert [tuple(layer.weight_t.shape) for layer in frozen] == [(32, 16), (16, 8)] and all(
        layer.weight_t.is_contiguous() for layer in frozen
    )
    condition, z = th.randn(64, 5), th.randn(64, 6)
    with th.no_grad():
        np.testing.assert_allclose(
            rollout_step(condition, condition, z)[1].numpy(), value_net(condition).numpy(), rtol=0, atol=1e-6
        )
        before = deployment(condition, z), *rollout_step(condition, condition, z)
        for parameter in [*flow.parameters(), *value_net.parameters()]:
            parameter.add_(1.0)
        after = deployment(condition, z), *rollout_step(condition, condition, z)
    assert all(th.equal(b, a) for b, a in zip(before, after))
