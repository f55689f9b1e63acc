"""Plain multilayer perceptrons."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torch.nn import functional as F

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}


class MLP(nn.Sequential):
    """The layers of :func:`mlp`, run in order. Linear, ReLU and Tanh layers are applied as their
    functions (``F.linear``, ``torch.relu``, ``torch.tanh``): the same ops, so the same bits, as
    calling each layer, without a module call per layer, which at a small batch (the evaluator's
    tail, one herder's decision) costs more than the layer's arithmetic."""

    def forward(self, x: Tensor) -> Tensor:
        for layer in self:
            kind = type(layer)
            if kind is nn.Linear:
                x = F.linear(x, layer.weight, layer.bias)
            elif kind is nn.ReLU:
                x = torch.relu(x)
            elif kind is nn.Tanh:
                x = torch.tanh(x)
            else:
                x = layer(x)
        return x


def mlp(in_dim: int, out_dim: int, hidden: Sequence[int], activation: str = "relu") -> MLP:
    """``in_dim -> hidden... -> out_dim`` with ``activation`` between layers and a linear output."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation={activation!r} is unknown: allowed one of {sorted(ACTIVATIONS)}")
    layers: list[nn.Module] = []
    dims = [in_dim, *hidden]
    for a, b in zip(dims[:-1], dims[1:]):
        layers += [nn.Linear(a, b), ACTIVATIONS[activation]()]
    layers.append(nn.Linear(dims[-1], out_dim))
    return MLP(*layers)


def hidden_sizes(net: nn.Module) -> list[int]:
    """The hidden widths of an :func:`mlp` (or any module whose Linear layers run in order): every
    Linear layer's output width but the last's."""
    return [m.out_features for m in net.modules() if isinstance(m, nn.Linear)][:-1]
