"""The frozen flow's action map a = h(F(s, z)) rearranged for deployment: the same function in fewer operations.

:class:`~sgpo_sb3.common.flow.flow.CoupledFlow` keeps the halves x and y apart and applies each line of the
paper's update as written. With the parameters frozen, every linear piece of a step can be merged ahead of time
into one matrix product on the concatenated z = (x, y) (n, 2d):

- the velocity network's first layer reads one half: ``W_u y = z R_y`` with ``R_y = [0; W_u^T]`` (2d, h);
- the update ``x <- x + dt v`` with ``v = W_L g + b``: ``z <- z + g W_x + b_x``, ``W_x = [dt W_L^T, 0]``;
- both mixing lines are linear: ``(x, y) <- (p x + (1-p) y, (1-p) p x + (p + (1-p)^2) y) = z M``;
- the additive biases are pushed through the mixing into that product's constant, and the last mixing is
  merged with the projection ``h(a~) = (x + y) / 2 = a~ P`` (or, for the augmented action a~ itself, kept alone).

So a step is four matrix products around the two velocity bodies, and the elementwise operations of the
written form (2N scalings by dt, 6N for the mixing, the projection) disappear: what a runtime pays per node
is what dominates a single-observation call. The result equals ``project(generate(s, z))`` to float32
round-off (the merged constants are formed in float64), not bit for bit; exported files are checked against
``predict`` to 1e-5 (``tests/common/test_export.py``).
"""

from collections.abc import Iterable

import torch as th
from torch import nn

from sgpo_sb3.common.flow.flow import CoupledFlow, Mish


def _deployment_layer(module: nn.Module) -> nn.Module:
    """A velocity-body layer for deployment: a linear layer as :class:`FrozenLinear`, sgpo's written-out Mish as
    ATen's single ``mish`` (one operation in a traced graph; the ONNX export writes it in a form onnxruntime runs
    faster, ``sgpo_sb3.common.export``), others as they are."""
    if isinstance(module, nn.Linear):
        return FrozenLinear(module)
    return nn.Mish() if isinstance(module, Mish) else module


def frozen_layers(layers: Iterable[nn.Module]) -> nn.Sequential:
    """Copies of a network's layers for calls without gradients: linear layers as :class:`FrozenLinear`, sgpo's Mish
    as ATen's (``_deployment_layer``)."""
    return nn.Sequential(*[_deployment_layer(module) for module in layers])


class FrozenLinear(nn.Module):
    """A copy of a linear layer with its weight stored transposed, (in, out) contiguous: x W^T + b as
    ``addmm(b, x, W^T)``: at a rollout's or ``predict``'s few rows MKL multiplies by the (in, out) matrix faster
    than by ``nn.Linear``'s transposed view of the (out, in) weight."""

    weight_t: th.Tensor  # (in, out)
    bias: th.Tensor  # (out,)

    def __init__(self, linear: nn.Linear):
        super().__init__()
        with th.no_grad():
            # clone, not contiguous(): a (1, k) weight's transpose is contiguous already and would stay the parameter
            self.register_buffer("weight_t", linear.weight.t().clone(memory_format=th.contiguous_format))
            bias = (
                th.zeros(linear.out_features, dtype=linear.weight.dtype, device=linear.weight.device)
                if linear.bias is None
                else linear.bias
            )
            self.register_buffer("bias", bias.detach().clone())

    def forward(self, x: th.Tensor) -> th.Tensor:
        """(n, in) -> (n, out)."""
        return th.addmm(self.bias, x, self.weight_t)


class DeploymentFlow(nn.Module):
    """a = h(F(s, z)) of a frozen :class:`CoupledFlow` as merged matrix products: (n, c), (n, 2d) -> (n, d);
    with ``project=False`` the augmented action a~ = F(s, z): (n, c), (n, 2d) -> (n, 2d).

    :param flow: the frozen flow (its parameters are read once: later changes to them are not followed)
    :param project: end with the projection h (the executable action) or return a~ (what a rollout stores)
    """

    # buffers (h: the velocity network's first hidden size, h_L its last)
    state_weight: th.Tensor  # (c, h)
    read_x: th.Tensor  # (2d, h)
    read_y: th.Tensor  # (2d, h)
    write_x: th.Tensor  # (h_L, 2d)
    write_y: th.Tensor  # (h_L, 2d)
    first_bias: th.Tensor  # (2d,)
    mixing: th.Tensor  # (2d, 2d)
    step_constant: th.Tensor  # (2d,)
    final_matrix: th.Tensor  # (2d, d) or (2d, 2d)
    final_constant: th.Tensor  # (d,) or (2d,)

    def __init__(self, flow: CoupledFlow, project: bool = True):
        super().__init__()
        d, c, e, n_steps = flow.action_dim, flow.condition_dim, flow.time_embed_dim, flow.flow_steps
        p, dt = flow.mixing, 1.0 / n_steps
        self.flow_steps = n_steps
        dtype = flow.velocity_input.weight.dtype
        with th.no_grad():
            weight = flow.velocity_input.weight.double()
            weight_u, weight_s, weight_t = weight.split([d, c, e], dim=1)
            time_offsets = flow.time_embedding().double() @ weight_t.t() + flow.velocity_input.bias.double()  # (N, h)
            zeros_in = th.zeros_like(weight_u.t())
            last = flow.velocity_body[-1]
            assert isinstance(last, nn.Linear)  # create_mlp ends with the output layer
            velocity_weight, velocity_bias = dt * last.weight.double().t(), dt * last.bias.double()  # (h_L, d), (d,)
            zeros_out = th.zeros_like(velocity_weight)
            bias_x = th.cat([velocity_bias, th.zeros_like(velocity_bias)])
            bias_y = th.cat([th.zeros_like(velocity_bias), velocity_bias])
            eye = th.eye(d, dtype=th.float64)
            mixing = th.cat(
                [th.cat([p * eye, (1 - p) * p * eye], 1), th.cat([(1 - p) * eye, (p + (1 - p) ** 2) * eye], 1)], 0
            )  # (2d, 2d)
            projection = 0.5 * th.cat([eye, eye], 0) if project else th.eye(2 * d, dtype=th.float64)  # (2d, d) or (2d, 2d)
            step_constant = bias_y @ mixing + bias_x  # y's bias of this step, mixed, and x's bias of the next
            buffers = {
                "state_weight": weight_s.t(),  # (c, h)
                "time_offsets": time_offsets,
                "read_x": th.cat([weight_u.t(), zeros_in], 0),  # (2d, h)
                "read_y": th.cat([zeros_in, weight_u.t()], 0),
                "write_x": th.cat([velocity_weight, zeros_out], 1),  # (h_L, 2d)
                "write_y": th.cat([zeros_out, velocity_weight], 1),
                "first_bias": bias_x,
                "mixing": mixing,
                "step_constant": step_constant,
                "final_matrix": mixing @ projection,  # (2d, d)
                "final_constant": bias_y @ mixing @ projection,
            }
        for i, offset in enumerate(buffers.pop("time_offsets")):  # one buffer per step: no indexing in the graph
            self.register_buffer(f"time_offset_{i}", offset.to(dtype).contiguous())
        for name, value in buffers.items():
            self.register_buffer(name, value.to(dtype).contiguous())
        # the velocity body without its last layer (merged into write_x / write_y), its weights copied
        self.hidden = frozen_layers(list(flow.velocity_body)[:-1])

    def forward(self, condition: th.Tensor, z: th.Tensor) -> th.Tensor:
        """States (n, c) and latents (n, 2d) -> executable actions h(F(s, z)) (n, d), not clipped, or a~ (n, 2d)."""
        state_part = condition @ self.state_weight
        z = z + self.first_bias
        for i in range(self.flow_steps):
            offset = state_part + getattr(self, f"time_offset_{i}")
            z = th.addmm(z, self.hidden(th.addmm(offset, z, self.read_y)), self.write_x)  # x <- x + dt v(y, s, t_i)
            z = th.addmm(z, self.hidden(th.addmm(offset, z, self.read_x)), self.write_y)  # y <- y + dt v(x, s, t_i)
            if i < self.flow_steps - 1:
                z = th.addmm(self.step_constant, z, self.mixing)  # both mixing lines (and the biases)
        return th.addmm(self.final_constant, z, self.final_matrix)  # the last mixing (and h)


class RolloutStep(nn.Module):
    """What a GenPO rollout step computes without gradients, as one module: the stored augmented action
    a~ = F(s, z) of a frozen flow (:class:`DeploymentFlow`) and the value V(s) of a frozen copy of the value network
    (:func:`frozen_layers`): (n, c), (n, c_v), (n, 2d) -> (n, 2d), (n, 1).

    :param flow: the flow (read once)
    :param value_net: the value network, an ``nn.Sequential`` (copied)
    """

    def __init__(self, flow: CoupledFlow, value_net: nn.Sequential):
        super().__init__()
        self.flow = DeploymentFlow(flow, project=False)
        self.value_net = frozen_layers(value_net)

    def forward(self, pi_features: th.Tensor, vf_features: th.Tensor, z: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Flow features (n, c), value features (n, c_v), latents (n, 2d) -> a~ (n, 2d), V(s) (n, 1)."""
        return self.flow(pi_features, z), self.value_net(vf_features)
