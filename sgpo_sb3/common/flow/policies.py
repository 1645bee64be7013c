"""GenPOPolicy: an SB3 actor-critic policy whose actor is GenPO's invertible coupled flow."""

import weakref
from functools import partial
from typing import Any, Literal

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import Distribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
    create_mlp,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sgpo_sb3.common.flow.deployment import DeploymentFlow, RolloutStep
from sgpo_sb3.common.flow.flow import (
    DEFAULT_FLOW_STEPS,
    DEFAULT_HIDDEN,
    DEFAULT_MIXING,
    DEFAULT_TIME_EMBED_DIM,
    CoupledFlow,
    fast_activation,
    has_cxx_compiler,
)


def check_finite_observation(obs: PyTorchObs) -> None:
    """Raise a ValueError naming the problem if an observation holds NaN or inf."""
    tensors = obs.values() if isinstance(obs, dict) else [obs]
    for tensor in tensors:
        if tensor.is_floating_point() and not bool(th.isfinite(tensor).all()):
            raise ValueError(
                "GenPOPolicy received an observation with NaN or inf values; "
                "check the environment (or its VecNormalize statistics) before it reaches the policy"
            )


# compile_flow="auto" compiles the flow for learn() calls of at least this many env steps: several times the steps in
# which a cold compilation is won back at the paper's sizes (docs/benchmarks.md)
AUTO_COMPILE_TIMESTEPS = 1_000_000

# policy -> {"action" | "rollout": (parameter key, traced graph)}: outside the policy, so copying or pickling it copies
# no graph
_TRACED_GRAPHS: "weakref.WeakKeyDictionary[GenPOPolicy, dict[str, tuple[tuple, th.jit.ScriptModule]]]" = (
    weakref.WeakKeyDictionary()
)


class GenPOPolicy(ActorCriticPolicy):
    """Actor-critic policy with GenPO's flow actor and an exact, Jacobian-free log-likelihood.

    The policy is built with the environment's ``d``-dim Box action space. Rollouts work in the
    augmented space: ``forward`` returns ``a~ = F(s, z)`` of shape ``(n, 2d)`` (store it with
    :class:`~sgpo_sb3.AugmentedRolloutBuffer`), and the env receives ``clip(h(a~))`` through
    :meth:`unscale_action`. ``predict`` returns the executable ``(n, d)`` action: from ``z = 0``
    when ``deterministic=True`` (GenPO-zero), from ``z ~ N(0, sigma^2 I)`` otherwise (GenPO-random).

    :param observation_space: observation space
    :param action_space: the environment's Box action space (dimension ``d``)
    :param lr_schedule: learning rate schedule
    :param net_arch: ``dict(pi=[...], vf=[...])``: hidden sizes of the velocity network (pi) and
        of the value network (vf); a list sets both
    :param activation_fn: activation of the velocity, time and value networks (paper: Mish)
    :param ortho_init: orthogonal initialisation as in SB3, with a small (0.01) gain on the
        velocity output so the initial flow is close to the identity
    :param use_sde: must be False (gSDE does not apply to a flow policy)
    :param flow_steps: number of coupled update steps ``N``
    :param mixing: mixing coefficient ``p``
    :param time_embed_dim: size of the time embedding
    :param time_net_arch: hidden sizes of the time-embedding MLP
    :param latent_std: standard deviation ``sigma`` of the latent (paper: 1). The flow preserves volume
        up to a constant, so ``sigma`` fixes the policy's entropy for the whole run; the executable
        action starts with a standard deviation of about ``0.7 sigma`` per dimension
    :param compile_flow: run the flow's ``generate`` and ``invert`` through ``torch.compile`` in the update
        (CoupledFlow's option): the same updates to round-off, faster after a one-off compilation of a few minutes,
        so it pays on long runs only; a CPU needs a C++ compiler. ``"auto"`` compiles for a ``learn`` call of at
        least ``AUTO_COMPILE_TIMESTEPS`` steps on a CPU with a C++ compiler, and falls back to the written form
        with a warning if the compilation fails (:meth:`compile_for_run`)
    :param merged_inference: evaluate the flow without gradients (rollouts, ``predict``, ``decode``) as a traced
        :class:`~sgpo_sb3.common.flow.deployment.DeploymentFlow`, and a rollout's value with it from a copy of the
        value network (:class:`~sgpo_sb3.common.flow.deployment.RolloutStep`): the same maps to float32 round-off in a
        fraction of the operations. False runs the written form (``CoupledFlow.generate``) and the value network
        itself everywhere, bit for bit
    :param features_extractor_class: features extractor (flat observations by default)
    :param features_extractor_kwargs: its keyword arguments
    :param share_features_extractor: share the extractor between actor and critic
    :param normalize_images: divide image observations by 255
    :param optimizer_class: optimizer
    :param optimizer_kwargs: optimizer keyword arguments (Adam: eps=1e-5 by default)
    """

    action_space: spaces.Box  # checked in __init__
    flow: CoupledFlow
    value_net: nn.Sequential  # type: ignore[assignment]  # an MLP, where SB3's has a linear head on its extractor

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.Mish,
        ortho_init: bool = True,
        use_sde: bool = False,
        flow_steps: int = DEFAULT_FLOW_STEPS,
        mixing: float = DEFAULT_MIXING,
        time_embed_dim: int = DEFAULT_TIME_EMBED_DIM,
        time_net_arch: list[int] | None = None,
        latent_std: float = 1.0,
        compile_flow: bool | Literal["auto"] = "auto",
        merged_inference: bool = True,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        share_features_extractor: bool = True,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
    ):
        if use_sde:
            raise ValueError("GenPOPolicy does not support use_sde=True: exploration comes from the flow's latent z")
        if not isinstance(action_space, spaces.Box) or len(action_space.shape) != 1:
            raise ValueError(f"GenPOPolicy needs a 1-D Box action space, got {action_space}")
        if not (isinstance(compile_flow, bool) or compile_flow == "auto"):
            raise ValueError(f"compile_flow must be True, False or 'auto', got {compile_flow!r}")
        if net_arch is None:
            net_arch = dict(pi=list(DEFAULT_HIDDEN), vf=list(DEFAULT_HIDDEN))
        self.flow_steps = flow_steps
        self.mixing = mixing
        self.time_embed_dim = time_embed_dim
        self.time_net_arch = list(DEFAULT_HIDDEN) if time_net_arch is None else list(time_net_arch)
        self.latent_std = latent_std
        self.compile_flow = compile_flow
        self.merged_inference = merged_inference
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=net_arch,
            activation_fn=activation_fn,
            ortho_init=ortho_init,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            share_features_extractor=share_features_extractor,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
        )
        # Route rollouts and predict() through unscale_action, i.e. the projection h and clipping.
        self._squash_output = True

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        for gaussian_only in ("use_sde", "log_std_init", "squash_output", "full_std", "use_expln"):
            data.pop(gaussian_only)
        data.update(
            self._flow_kwargs(), share_features_extractor=self.share_features_extractor, merged_inference=self.merged_inference
        )
        return data

    def _flow_kwargs(self) -> dict[str, Any]:
        """The flow's own constructor arguments (CoupledFlow's keywords)."""
        return dict(
            flow_steps=self.flow_steps,
            mixing=self.mixing,
            time_embed_dim=self.time_embed_dim,
            time_net_arch=self.time_net_arch,
            latent_std=self.latent_std,
            compile_flow=self.compile_flow,
        )

    def _build(self, lr_schedule: Schedule) -> None:
        arch = self.net_arch if isinstance(self.net_arch, dict) else dict(pi=self.net_arch, vf=self.net_arch)
        action_dim = int(self.action_space.shape[0])
        self.flow = CoupledFlow(
            action_dim,
            self.features_dim,
            list(arch.get("pi", [])),
            activation_fn=self.activation_fn,
            **{**self._flow_kwargs(), "compile_flow": self.compile_flow is True},  # "auto" decides per run
        )
        self.value_net = nn.Sequential(
            *create_mlp(self.features_dim, 1, list(arch.get("vf", [])), fast_activation(self.activation_fn))
        )
        if self.ortho_init:
            module_gains = {self.flow: np.sqrt(2), self.value_net: np.sqrt(2)}
            if self.share_features_extractor:
                module_gains[self.features_extractor] = np.sqrt(2)
            else:
                module_gains[self.pi_features_extractor] = np.sqrt(2)
                module_gains[self.vf_features_extractor] = np.sqrt(2)
            for module, gain in module_gains.items():
                module.apply(partial(self.init_weights, gain=gain))
            self.init_weights(self.flow.velocity_body[-1], gain=0.01)
            self.init_weights(self.value_net[-1], gain=1.0)
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]

    # ----- paper-level API (batched torch in, torch out) -----

    @property
    def latent_dim(self) -> int:
        """Dimension ``2d`` of the latent z (and of the augmented action)."""
        return self.flow.latent_dim

    def _features(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        """State features for the flow and for the value network, in the parameters' dtype."""
        features = self.extract_features(obs)
        pi_features, vf_features = (features, features) if isinstance(features, th.Tensor) else features
        dtype = self.flow.velocity_input.weight.dtype
        pi_features, vf_features = pi_features.to(dtype), vf_features.to(dtype)
        check_finite_observation(pi_features)  # after the cast: a finite float64 beyond float32's range is inf here
        if not self.share_features_extractor:
            check_finite_observation(vf_features)
        return pi_features, vf_features

    def _check_latent(self, tensor: th.Tensor, name: str) -> None:
        if tensor.ndim != 2 or tensor.shape[-1] != self.latent_dim:
            raise ValueError(f"{name} must have shape (n, {self.latent_dim}), got {tuple(tensor.shape)}")

    def generate(self, obs: PyTorchObs, z: th.Tensor) -> th.Tensor:
        """Augmented action a~ = F(s, z): obs ``(n, *obs_shape)``, z (n, 2d) -> (n, 2d)."""
        self._check_latent(z, "z")
        return self.flow.generate(self._features(obs)[0], z)

    def invert(self, obs: PyTorchObs, augmented_action: th.Tensor) -> th.Tensor:
        """Latent z = F^-1(s, a~) in closed form: obs ``(n, *obs_shape)``, a~ (n, 2d) -> (n, 2d)."""
        self._check_latent(augmented_action, "augmented_action")
        return self.flow.invert(self._features(obs)[0], augmented_action)

    def clip_action(self, action: th.Tensor) -> th.Tensor:
        """Clip an executable action to the env's bounds: (n, d) -> (n, d)."""
        low = th.as_tensor(self.action_space.low, device=action.device, dtype=action.dtype)
        high = th.as_tensor(self.action_space.high, device=action.device, dtype=action.dtype)
        return th.clamp(action, low, high)

    def decode(self, obs: PyTorchObs, z: th.Tensor) -> th.Tensor:
        """Executable action D(s, z) = clip(h(F(s, z))) as the env receives it: (n, 2d) -> (n, d)."""
        self._check_latent(z, "z")
        return self.clip_action(self._action_map(self._features(obs)[0], z))

    def log_prob(self, obs: PyTorchObs, augmented_action: th.Tensor) -> th.Tensor:
        """Exact log pi(a~ | s) = log N(F^-1(s, a~); 0, sigma^2 I) - 2 d N log p: -> (n,)."""
        self._check_latent(augmented_action, "augmented_action")
        return self.flow.log_prob(self._features(obs)[0], augmented_action)

    def sample_latent(self, n: int, deterministic: bool = False) -> th.Tensor:
        """z = 0 (deterministic) or z ~ N(0, sigma^2 I): -> (n, 2d) on the policy's device and dtype."""
        shape = (n, self.latent_dim)
        dtype = self.flow.velocity_input.weight.dtype
        if deterministic:
            return th.zeros(shape, device=self.device, dtype=dtype)
        return self.flow.latent_std * th.randn(shape, device=self.device, dtype=dtype)

    # ----- SB3 interface -----

    def forward(self, obs: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Sample a~ = F(s, z): returns augmented action (n, 2d), values (n, 1), log-prob (n,)."""
        pi_features, vf_features = self._features(obs)
        z = self.sample_latent(pi_features.shape[0], deterministic)
        if self._merged():  # a rollout: no gradient flows through the stored action or the value
            augmented_action, values = self._traced("rollout")(pi_features, vf_features, z)
        else:
            augmented_action, values = self.flow.generate(pi_features, z), self.value_net(vf_features)
        return augmented_action, values, self.flow.log_prob_from_latent(z)

    def evaluate_actions(self, obs: PyTorchObs, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor, None]:
        """Values (n, 1), exact log-prob (n,) of stored augmented actions (n, 2d), and entropy None.

        The entropy of the augmented policy is a constant, so no closed form is returned: PPO then
        uses -mean(log pi(a~_old | s)), which equals H(old) + KL(old || new).
        """
        self._check_latent(actions, "augmented actions (use AugmentedRolloutBuffer)")
        pi_features, vf_features = self._features(obs)
        return self.value_net(vf_features), self.flow.log_prob(pi_features, actions), None

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        """Executable action h(F(s, z)) (n, d), before clipping; z = 0 when deterministic."""
        pi_features, _ = self._features(observation)
        return self._action_map(pi_features, self.sample_latent(pi_features.shape[0], deterministic))

    def _merged(self) -> bool:
        return self.merged_inference and not th.is_grad_enabled()

    def _action_map(self, pi_features: th.Tensor, z: th.Tensor) -> th.Tensor:
        """h(F(s, z)) on state features: (n, c), (n, 2d) -> (n, d); merged and traced without gradients."""
        if self._merged():
            return self._traced("action")(pi_features, z)
        return self.flow.project(self.flow.generate(pi_features, z))

    def _traced(self, graph: Literal["action", "rollout"]) -> th.jit.ScriptModule:
        """A traced graph of what runs without gradients: ``"action"``, h(F(s, z)) as a
        :class:`~sgpo_sb3.common.flow.deployment.DeploymentFlow` (``predict``, ``decode``); ``"rollout"``, a~ = F(s, z)
        and V(s) as a :class:`~sgpo_sb3.common.flow.deployment.RolloutStep` (``forward`` in a rollout). Rebuilt whenever
        a parameter it reads was replaced or changed in place (an optimiser step, ``load_state_dict``): their
        identities and version counters are its key, so a rollout after an update traces once and its calls then cost
        a fraction of the written form's (docs/benchmarks.md)."""
        modules = (self.flow,) if graph == "action" else (self.flow, self.value_net)
        key = tuple((id(parameter), parameter._version) for module in modules for parameter in module.parameters())
        traced = _TRACED_GRAPHS.setdefault(self, {})
        if graph not in traced or traced[graph][0] != key:
            zeros = partial(th.zeros, dtype=self.flow.velocity_input.weight.dtype, device=self.device)
            condition, z = zeros(2, self.flow.condition_dim), zeros(2, self.latent_dim)
            module: nn.Module
            example: tuple[th.Tensor, ...]
            if graph == "action":
                module, example = DeploymentFlow(self.flow, project=True), (condition, z)
            else:
                module, example = RolloutStep(self.flow, self.value_net), (condition, zeros(2, self.features_dim), z)
            with th.no_grad():
                traced[graph] = (key, th.jit.trace(module, example, check_trace=False))
        return traced[graph][1]

    def compile_for_run(self, timesteps: int) -> bool:
        """Whether a training run of ``timesteps`` env steps updates through the compiled flow; sets the flow's
        ``compile_flow`` accordingly and returns it. ``compile_flow`` True or False holds for every run; ``"auto"``
        compiles for runs of at least ``AUTO_COMPILE_TIMESTEPS`` steps on a CPU with a C++ compiler (long enough to
        win a cold compilation back: docs/benchmarks.md),
        warning and going on with the written form if the compilation fails, and not trying again after that."""
        if self.compile_flow == "auto":
            long_run = timesteps >= AUTO_COMPILE_TIMESTEPS and self.device.type == "cpu"
            self.flow.compile_flow = long_run and self.flow.compile_error is None and has_cxx_compiler()
            self.flow.eager_on_compile_error = True
        return self.flow.compile_flow

    def predict_values(self, obs: PyTorchObs) -> th.Tensor:
        """Value estimates: -> (n, 1)."""
        return self.value_net(self._features(obs)[1])

    def get_distribution(self, obs: PyTorchObs) -> Distribution:
        raise NotImplementedError(
            "GenPOPolicy's action distribution is a flow, not an SB3 Distribution: "
            "use forward/_predict to sample and log_prob/evaluate_actions for exact likelihoods"
        )

    def unscale_action(self, scaled_action: np.ndarray) -> np.ndarray:
        """Policy output -> env action: an augmented (n, 2d) action is projected with h, then clipped.

        An executable (n, d) action (what ``predict`` passes) is only clipped.
        """
        action = np.asarray(scaled_action)
        if action.shape[-1] == self.latent_dim:
            half = self.latent_dim // 2
            action = 0.5 * (action[..., :half] + action[..., half:])
        return np.clip(action, self.action_space.low, self.action_space.high)

    def scale_action(self, action: np.ndarray) -> np.ndarray:
        raise NotImplementedError("GenPOPolicy has no bijection between env actions and its outputs (h is many-to-one)")


class MultiInputGenPOPolicy(GenPOPolicy):
    """GenPOPolicy for Dict observations: SB3's CombinedExtractor (each key flattened, image keys through NatureCNN)
    gives the state features the flow and the value network read. Arguments as :class:`GenPOPolicy`."""

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Space, lr_schedule: Schedule, **kwargs: Any):
        if not isinstance(observation_space, spaces.Dict):
            raise ValueError(f"MultiInputPolicy needs a Dict observation space, got {observation_space}")
        kwargs.setdefault("features_extractor_class", CombinedExtractor)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)


class CnnGenPOPolicy(GenPOPolicy):
    """GenPOPolicy for image observations: SB3's NatureCNN gives the state features. Arguments as :class:`GenPOPolicy`."""

    def __init__(self, observation_space: spaces.Box, action_space: spaces.Space, lr_schedule: Schedule, **kwargs: Any):
        kwargs.setdefault("features_extractor_class", NatureCNN)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)
