"""Target-selection networks (N herders, M targets).

Every herder reads its own observation ``[H_j, H_others, T_1..T_M]`` (goal-centred, m, the env's
``("herders", "observation")``), divided by ``rho_0`` so that the inputs are of order one, and
outputs one score per target. Parameters are shared by all herders (the paper's DQN "parameter
sharing"; TorchRL's ``MultiAgentMLP(share_params=True)`` for MAPPO), and execution is
decentralised: herder j's choice depends on its observation only.
"""

from __future__ import annotations

from collections.abc import Sequence

from torch import Tensor, nn
from torchrl.modules import MultiAgentMLP

from shepherd.models.mlp import mlp


class SelectionActor(nn.Module):
    """MAPPO actor: ``obs [..., N, 2(N+M)] -> logits [..., N, M]`` (softmax over targets)."""

    def __init__(self, n_herders: int, n_targets: int, hidden: Sequence[int], scale: float):
        super().__init__()
        self.n_herders, self.n_targets, self.hidden, self.scale = n_herders, n_targets, list(hidden), float(scale)
        self.net = MultiAgentMLP(2 * (n_herders + n_targets), n_targets, n_herders, centralized=False,
                                 share_params=True, depth=len(hidden), num_cells=list(hidden),
                                 activation_class=nn.ReLU)

    def forward(self, obs: Tensor) -> Tensor:
        return self.net(obs / self.scale)


class CentralCritic(nn.Module):
    """MAPPO critic: all herders' observations together (the global state) ``-> V [..., N, 1]``."""

    def __init__(self, n_herders: int, n_targets: int, hidden: Sequence[int], scale: float):
        super().__init__()
        self.scale = float(scale)
        self.net = MultiAgentMLP(2 * (n_herders + n_targets), 1, n_herders, centralized=True, share_params=True,
                                 depth=len(hidden), num_cells=list(hidden), activation_class=nn.ReLU)

    def forward(self, obs: Tensor) -> Tensor:
        return self.net(obs / self.scale)


class QSelectionNet(nn.Module):
    """DQN with parameter sharing: one MLP applied to every herder's observation, ``-> Q [..., N, M]``."""

    def __init__(self, n_herders: int, n_targets: int, hidden: Sequence[int], scale: float):
        super().__init__()
        self.n_herders, self.n_targets, self.hidden, self.scale = n_herders, n_targets, list(hidden), float(scale)
        self.net = mlp(2 * (n_herders + n_targets), n_targets, hidden)

    def forward(self, obs: Tensor) -> Tensor:
        return self.net(obs / self.scale)


class SelectionPolicy(nn.Module):
    """Deterministic deployment form: ``obs [..., N, D] -> target index [..., N]`` (argmax of the
    MAPPO logits or of the Q-values)."""

    def __init__(self, kind: str, net: nn.Module):
        super().__init__()
        if kind not in ("mappo", "dqn"):
            raise ValueError(f"selection policy kind={kind!r} is unknown: allowed 'mappo' or 'dqn'")
        self.kind, self.net = kind, net

    @property
    def n_herders(self) -> int:
        return self.net.n_herders

    @property
    def n_targets(self) -> int:
        return self.net.n_targets

    def forward(self, obs: Tensor) -> Tensor:
        return self.net(obs).argmax(dim=-1)


def make_selection_net(kind: str, n_herders: int, n_targets: int, hidden: Sequence[int], scale: float) -> nn.Module:
    """The network a selection policy of ``kind`` ("mappo" or "dqn") deploys."""
    if kind == "mappo":
        return SelectionActor(n_herders, n_targets, hidden, scale)
    if kind == "dqn":
        return QSelectionNet(n_herders, n_targets, hidden, scale)
    raise ValueError(f"selection policy kind={kind!r} is unknown: allowed 'mappo' or 'dqn'")


__all__ = ["SelectionActor", "CentralCritic", "QSelectionNet", "SelectionPolicy", "make_selection_net"]
