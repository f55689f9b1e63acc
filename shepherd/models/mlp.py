"""Plain multilayer perceptrons."""

from __future__ import annotations

from collections.abc import Sequence

from torch import nn

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}


def mlp(in_dim: int, out_dim: int, hidden: Sequence[int], activation: str = "relu") -> nn.Sequential:
    """``in_dim -> hidden... -> out_dim`` with ``activation`` between layers and a linear output."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation={activation!r} is unknown: allowed one of {sorted(ACTIVATIONS)}")
    layers: list[nn.Module] = []
    dims = [in_dim, *hidden]
    for a, b in zip(dims[:-1], dims[1:]):
        layers += [nn.Linear(a, b), ACTIVATIONS[activation]()]
    layers.append(nn.Linear(dims[-1], out_dim))
    return nn.Sequential(*layers)


def hidden_sizes(net: nn.Module) -> list[int]:
    """The hidden widths of an :func:`mlp` (or any module whose Linear layers run in order): every
    Linear layer's output width but the last's."""
    return [m.out_features for m in net.modules() if isinstance(m, nn.Linear)][:-1]
