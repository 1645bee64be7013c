"""GenPO's invertible coupled flow, written so each line can be checked against the paper.

Notation (paper, "The Latent Selection Problem in GenPO"): executable action dimension ``d``,
latent ``z = (x, y) ~ N(0, sigma^2 I_2d)`` (paper: ``sigma = 1``), ``N`` coupled update steps with step size ``dt = 1 / N``,
mixing coefficient ``p``, one velocity network ``v(u, s, t)`` shared by both halves.

Forward map ``F(s, z)``, for ``i = 0 .. N-1``::

    x <- x + dt * v(y, s, t_i)
    y <- y + dt * v(x, s, t_i)
    x <- p * x + (1 - p) * y
    y <- p * y + (1 - p) * x

gives the augmented action ``a~ = (x, y)``; the executable action is ``h(a~) = (x + y) / 2``.
Each additive update is a shear (determinant 1) and each mixing line scales volume by ``p^d``,
so ``log|det dF/dz| = 2 d N log p`` for every state and parameter, and

    log pi(a~ | s) = log N(F^-1(s, a~); 0, sigma^2 I) - 2 d N log p.

The flow preserves volume up to that constant, so the latent scale ``sigma`` sets the policy's
entropy once and for all: training can only move noise between ``x + y`` and ``x - y``.
"""

import math
import shutil
import warnings
import weakref
from collections.abc import Callable

import torch as th
from stable_baselines3.common.torch_layers import create_mlp
from torch import nn
from torch.nn import functional as F


def standard_normal_log_prob(z: th.Tensor) -> th.Tensor:
    """log N(z; 0, I) summed over the last dimension: (n, k) -> (n,)."""
    return -0.5 * (z * z).sum(dim=-1) - 0.5 * z.shape[-1] * math.log(2.0 * math.pi)


def gaussian_log_prob(z: th.Tensor, std: float) -> th.Tensor:
    """log N(z; 0, std^2 I) summed over the last dimension: (n, k) -> (n,)."""
    return standard_normal_log_prob(z / std) - z.shape[-1] * math.log(std)


def sinusoidal_time_features(times: th.Tensor, dim: int) -> th.Tensor:
    """Sinusoidal features of flow times in [0, 1): (N,) -> (N, dim), frequencies 1 .. 1000."""
    half = dim // 2
    frequencies = th.exp(th.linspace(0.0, math.log(1000.0), half, dtype=th.float64))
    angles = times.to(th.float64)[:, None] * frequencies[None, :]
    features = th.cat([th.sin(angles), th.cos(angles)], dim=-1)
    if dim % 2:
        features = th.cat([features, th.zeros_like(features[:, :1])], dim=-1)
    return features.float()


def mish_exp_form(x: th.Tensor) -> th.Tensor:
    """Mish as x n / (n + 2) with n = e (e + 2), e = exp(min(x, 20)): tanh(log w) = (w^2 - 1) / (w^2 + 1) for
    w = 1 + e^x. The same function; beyond 20 the ratio is 1 in float32 (and e^2 would overflow past 44)."""
    e = th.exp(th.clamp(x, max=20.0))
    n = e * (e + 2.0)
    return x * (n / (n + 2.0))


class MishExpForm(nn.Module):
    """:func:`mish_exp_form` as a module: what the ONNX export writes for Mish (onnxruntime has no Mish kernel; it
    expands ONNX's Mish to Softplus, Tanh and Mul, and its Softplus is slow)."""

    def forward(self, x: th.Tensor) -> th.Tensor:
        return mish_exp_form(x)


class Mish(nn.Module):
    """Mish, x tanh(softplus(x)), written out: the same function as ``nn.Mish`` to float32 round-off, and on CPU
    cheaper forward and backward than ATen's fused mish kernel (the figure: ``benchmarks/profile_genpo.py``).

    Under ``torch.compile`` it is :func:`mish_exp_form`, which inductor fuses into one kernel each way without the
    slow vectorised log1p and tanh; in eager mode it stays the three-operation form (six operations would be six
    passes over memory)."""

    def forward(self, x: th.Tensor) -> th.Tensor:
        if th.compiler.is_compiling():
            return mish_exp_form(x)
        return x * th.tanh(F.softplus(x))


def fast_activation(activation_fn: type[nn.Module]) -> type[nn.Module]:
    """The activation class the networks are built with: ``nn.Mish`` -> :class:`Mish`, any other as given."""
    return Mish if activation_fn is nn.Mish else activation_fn


# flow -> {"generate" | "invert": the map under torch.compile}: outside the module, so state_dict, copies and pickles
# never see it
_COMPILED_MAPS: "weakref.WeakKeyDictionary[CoupledFlow, dict[str, Callable]]" = weakref.WeakKeyDictionary()
CXX_COMPILERS = ("g++", "c++", "clang++")


def has_cxx_compiler() -> bool:
    """Whether a C++ compiler is on the PATH: what torch.compile (inductor) needs on a CPU."""
    return any(shutil.which(name) for name in CXX_COMPILERS)


DEFAULT_FLOW_STEPS = 5  # N
DEFAULT_MIXING = 0.95  # p
DEFAULT_TIME_EMBED_DIM = 32
DEFAULT_HIDDEN = (256, 256)  # the time-embedding MLP, and GenPOPolicy's pi / vf networks


class CoupledFlow(nn.Module):
    """The state-conditioned invertible map ``F(s, .)`` of GenPO and its closed-form inverse.

    :param action_dim: executable action dimension ``d`` (the latent has ``2d``)
    :param condition_dim: dimension of the state features ``s``
    :param net_arch: hidden sizes of the velocity network (at least one layer)
    :param activation_fn: activation of the velocity and time-embedding networks
    :param flow_steps: number of coupled update steps ``N``
    :param mixing: mixing coefficient ``p`` in (0, 1]
    :param time_embed_dim: size of the time embedding ``e(t)``
    :param time_net_arch: hidden sizes of the MLP applied to the sinusoidal time features
    :param latent_std: standard deviation ``sigma`` of the latent ``z ~ N(0, sigma^2 I)`` (paper: 1)
    :param compile_flow: run ``generate`` and ``invert`` through ``torch.compile`` (dynamic batch size) when
        gradients are on, i.e. in the update: each map's elementwise work fuses into a few kernels. The same maps to
        float32 round-off; the first update pays the compilation (docs/benchmarks.md; a CPU needs a C++ compiler).
        The attribute may change between runs (``GenPOPolicy.compile_for_run``); so may ``eager_on_compile_error``,
        which turns a failed compilation into a warning and the written form instead of an error (the error is kept
        in ``compile_error``, so a later run does not try again)
    """

    def __init__(
        self,
        action_dim: int,
        condition_dim: int,
        net_arch: list[int],
        *,
        activation_fn: type[nn.Module] = nn.Mish,
        flow_steps: int = DEFAULT_FLOW_STEPS,
        mixing: float = DEFAULT_MIXING,
        time_embed_dim: int = DEFAULT_TIME_EMBED_DIM,
        time_net_arch: list[int] | None = None,
        latent_std: float = 1.0,
        compile_flow: bool = False,
    ) -> None:
        super().__init__()
        if len(net_arch) == 0:
            raise ValueError("CoupledFlow needs at least one hidden layer in the velocity network (net_arch['pi'])")
        if not 0.0 < mixing <= 1.0:
            raise ValueError(f"mixing coefficient p must lie in (0, 1], got {mixing}")
        if flow_steps < 1:
            raise ValueError(f"flow_steps must be >= 1, got {flow_steps}")
        if not (math.isfinite(latent_std) and latent_std > 0.0):
            raise ValueError(f"latent_std must be a positive finite number, got {latent_std}")
        self.action_dim = action_dim
        self.condition_dim = condition_dim
        self.flow_steps = flow_steps
        self.mixing = float(mixing)
        self.time_embed_dim = time_embed_dim
        self.latent_std = float(latent_std)
        self.compile_flow = bool(compile_flow)
        self.eager_on_compile_error = False
        self.compile_error: str | None = None
        time_net_arch = list(DEFAULT_HIDDEN) if time_net_arch is None else list(time_net_arch)
        activation_fn = fast_activation(activation_fn)

        # The N step times are fixed (t_i = i / N): their sinusoidal features are a constant.
        times = th.arange(flow_steps, dtype=th.float64) / flow_steps
        self.register_buffer("time_features", sinusoidal_time_features(times, time_embed_dim), persistent=False)
        self.time_net = nn.Sequential(*create_mlp(time_embed_dim, time_embed_dim, time_net_arch, activation_fn))
        # v(u, s, t) = body(W [u; s; e(t)] + b): one first layer over the concatenated input.
        self.velocity_input = nn.Linear(action_dim + condition_dim + time_embed_dim, net_arch[0])
        self.velocity_body = nn.Sequential(activation_fn(), *create_mlp(net_arch[0], action_dim, net_arch[1:], activation_fn))

    @property
    def latent_dim(self) -> int:
        """Dimension ``2d`` of the latent ``z`` and of the augmented action ``a~``."""
        return 2 * self.action_dim

    @property
    def log_det_jacobian(self) -> float:
        """``log|det dF/dz| = 2 d N log p``, the same for every state and parameter value."""
        return 2 * self.action_dim * self.flow_steps * math.log(self.mixing)

    def time_embedding(self) -> th.Tensor:
        """e(t_i) for the N step times: (N, time_embed_dim)."""
        return self.time_net(self.time_features)

    def velocity(self, u: th.Tensor, condition: th.Tensor, step: int) -> th.Tensor:
        """The velocity network as the paper writes it, v(u, s, t_step): (n, d), (n, c) -> (n, d).

        Reference form; ``generate`` and ``invert`` evaluate the same function through
        ``_step_inputs`` without re-multiplying the state and time parts at every step.
        """
        time = self.time_embedding()[step].expand(u.shape[0], -1)
        return self.velocity_body(self.velocity_input(th.cat([u, condition, time], dim=-1)))

    def _through_compiled(self, method: str, condition: th.Tensor, tensor: th.Tensor) -> th.Tensor | None:
        """``generate`` or ``invert`` under torch.compile when ``compile_flow`` and gradients are on (the update).
        None, for the written form, otherwise: while torch.compile traces that form itself, and once a compilation
        failed under ``eager_on_compile_error`` (warned, and ``compile_flow`` turned off)."""
        if not (self.compile_flow and th.is_grad_enabled()) or th.compiler.is_compiling():
            return None
        compiled = _COMPILED_MAPS.setdefault(self, {})
        if method not in compiled:
            if self.velocity_input.weight.device.type == "cpu" and not has_cxx_compiler():
                raise RuntimeError(
                    f"compile_flow=True needs a C++ compiler on the PATH for torch.compile on a CPU (one of {CXX_COMPILERS}); "
                    "none was found"
                )
            # the class's function, not the bound method: a bound method would keep the flow alive through the
            # weak dictionary's value; the caller passes the flow
            compiled[method] = th.compile(getattr(CoupledFlow, method), dynamic=True)
        try:
            return compiled[method](self, condition, tensor)
        except Exception as error:  # torch.compile fails in many types (its backend's, the C++ build's, OSError)
            if not self.eager_on_compile_error:
                raise
            self.compile_error = f"{type(error).__name__}: {error}"
            warnings.warn(
                f"torch.compile of the flow failed ({self.compile_error}); the update runs the flow's written form",
                stacklevel=3,
            )
            self.compile_flow = False
            return None

    def _step_inputs(self, condition: th.Tensor) -> tuple[th.Tensor, list[th.Tensor]]:
        """Split the first velocity layer: W [u; s; e_i] + b = W_u u + (W_s s + W_e e_i + b).

        The bracket depends only on the state and the step, so it is computed once per call for all
        2N velocity evaluations. Returns W_u^T (d, h) and the N step offsets, each (n, h).
        """
        weight_u, weight_s, weight_t = self.velocity_input.weight.split(
            [self.action_dim, self.condition_dim, self.time_embed_dim], dim=1
        )
        state_part = F.linear(condition, weight_s)  # (n, h)
        time_part = F.linear(self.time_embedding(), weight_t, self.velocity_input.bias)  # (N, h)
        # unbind, not indexing: the backward of N selects would build N zero-filled (N, n, h) tensors
        return weight_u.t(), list((state_part.unsqueeze(0) + time_part.unsqueeze(1)).unbind(0))

    def generate(self, condition: th.Tensor, z: th.Tensor) -> th.Tensor:
        """Forward map a~ = F(s, z): (n, c), (n, 2d) -> (n, 2d).

        ``th.addmm(offset, u, W_u^T)`` is the first velocity layer W_u u + offset, ``th.add(x, v, alpha=dt)`` is
        x + dt v: one operation each instead of two.
        """
        if (compiled := self._through_compiled("generate", condition, z)) is not None:
            return compiled
        weight_u, offsets = self._step_inputs(condition)
        p, dt = self.mixing, 1.0 / self.flow_steps
        x, y = z.split(self.action_dim, dim=-1)
        for i in range(self.flow_steps):
            x = th.add(x, self.velocity_body(th.addmm(offsets[i], y, weight_u)), alpha=dt)
            y = th.add(y, self.velocity_body(th.addmm(offsets[i], x, weight_u)), alpha=dt)
            x = p * x + (1.0 - p) * y
            y = p * y + (1.0 - p) * x
        return th.cat([x, y], dim=-1)

    def invert(self, condition: th.Tensor, augmented_action: th.Tensor) -> th.Tensor:
        """Closed-form inverse z = F^-1(s, a~): (n, c), (n, 2d) -> (n, 2d)."""
        if (compiled := self._through_compiled("invert", condition, augmented_action)) is not None:
            return compiled
        weight_u, offsets = self._step_inputs(condition)
        p, dt = self.mixing, 1.0 / self.flow_steps
        x, y = augmented_action.split(self.action_dim, dim=-1)
        for i in reversed(range(self.flow_steps)):
            y = (y - (1.0 - p) * x) / p
            x = (x - (1.0 - p) * y) / p
            y = th.sub(y, self.velocity_body(th.addmm(offsets[i], x, weight_u)), alpha=dt)
            x = th.sub(x, self.velocity_body(th.addmm(offsets[i], y, weight_u)), alpha=dt)
        return th.cat([x, y], dim=-1)

    def log_prob_from_latent(self, z: th.Tensor) -> th.Tensor:
        """log pi(F(s, z) | s) = log N(z; 0, sigma^2 I) - 2 d N log p: (n, 2d) -> (n,)."""
        return gaussian_log_prob(z, self.latent_std) - self.log_det_jacobian

    def log_prob(self, condition: th.Tensor, augmented_action: th.Tensor) -> th.Tensor:
        """Exact log pi(a~ | s) through the closed-form inverse: (n, c), (n, 2d) -> (n,)."""
        return self.log_prob_from_latent(self.invert(condition, augmented_action))

    @staticmethod
    def project(augmented_action: th.Tensor) -> th.Tensor:
        """Executable action h(a~) = (x + y) / 2: (n, 2d) -> (n, d), not clipped."""
        x, y = augmented_action.chunk(2, dim=-1)
        return 0.5 * (x + y)
