"""Target-selection networks (N herders, M targets).

Every herder reads its own observation ``[H_j, H_others, T_1..T_M]`` (goal-centred, m, the env's
``("herders", "observation")``), divided by ``rho_0`` so that the inputs are of order one, and
outputs one score per target. Parameters are shared by all herders (the paper's DQN "parameter
sharing"; TorchRL's ``MultiAgentMLP(share_params=True)`` for MAPPO), and execution is
decentralised: herder j's choice depends on its observation only.
"""

from __future__ import annotations

from collections.abc import Sequence

import math

import torch
from torch import Tensor, nn

from shepherd.models.mlp import mlp
from shepherd.physics.angles import atan2, wrap_angle

SELECTION_FEATURES = ("raw", "polar")


class SelectionFeatures(nn.Module):
    """A fixed map from herder j's observation to the network's input (no parameters).

    - ``raw``: the observation divided by ``scale`` (the paper's normalised positions).
    - ``polar``: the raw inputs plus, for herder j, its radius and, for every target, its radius,
      its angle from herder j around the goal, the smallest such angle from the other herders
      (in units of pi) and its distance to herder j. Angles around the goal are what sector-based
      cooperation (P2P) is made of; an MLP on raw Cartesian inputs learns them only approximately.
    """

    def __init__(self, n_herders: int, n_targets: int, scale: float, mode: str = "raw"):
        super().__init__()
        if mode not in SELECTION_FEATURES:
            raise ValueError(f"features={mode!r} is unknown: allowed one of {SELECTION_FEATURES}")
        self.n, self.m, self.scale, self.mode = n_herders, n_targets, float(scale), mode
        base = 2 * (n_herders + n_targets)
        self.dim = base if mode == "raw" else base + 1 + 4 * n_targets

    def forward(self, obs: Tensor) -> Tensor:
        raw = obs / self.scale
        if self.mode == "raw":
            return raw
        n, m = self.n, self.m
        pts = obs.unflatten(-1, (n + m, 2))
        h, t = pts[..., 0, :], pts[..., n:, :]
        th = atan2(pts[..., 1], pts[..., 0])  # every point's angle around the goal in one call: [..., N + M]
        r_t = t.norm(dim=-1)
        # each target's angle from every herder, own first: [..., M, N] (in units of pi)
        gaps = wrap_angle(th[..., n:].unsqueeze(-1) - th[..., :n].unsqueeze(-2)).abs() / math.pi
        own_gap = gaps[..., 0]
        other_gap = gaps[..., 1:].amin(dim=-1) if n > 1 else torch.ones_like(own_gap)
        dist = (t - h.unsqueeze(-2)).norm(dim=-1) / self.scale
        per_target = torch.stack([r_t / self.scale, own_gap, other_gap, dist], dim=-1).flatten(-2)
        return torch.cat([raw, h.norm(dim=-1, keepdim=True) / self.scale, per_target], dim=-1)


class SelectionActor(nn.Module):
    """MAPPO actor: ``obs [..., N, 2(N+M)] -> logits [..., N, M]`` (softmax over targets)."""

    def __init__(self, n_herders: int, n_targets: int, hidden: Sequence[int], scale: float, features: str = "raw"):
        super().__init__()
        self.n_herders, self.n_targets, self.hidden, self.scale = n_herders, n_targets, list(hidden), float(scale)
        self.features = SelectionFeatures(n_herders, n_targets, scale, features)
        from torchrl.modules import MultiAgentMLP  # here: importing TorchRL costs seconds that evaluate.py need not

        self.net = MultiAgentMLP(self.features.dim, n_targets, n_herders, centralized=False,
                                 share_params=True, depth=len(hidden), num_cells=list(hidden),
                                 activation_class=nn.ReLU)

    def forward(self, obs: Tensor) -> Tensor:
        return self.net(self.features(obs))


CRITIC_INPUTS = ("observations", "global")


class CentralCritic(nn.Module):
    """MAPPO critic ``obs [..., N, 2(N+M)] -> V [..., N, 1]``, divided by ``scale`` (m).

    - ``inputs="observations"``: all herders' observations together (TorchRL's centralised
      ``MultiAgentMLP``: 2N(N+M) inputs, 28 at N=2, M=5).
    - ``inputs="global"``: the paper's global state ``[H_1..H_N, T_1..T_M]`` (2(N+M) inputs, 14 at
      N=2, M=5), which is herder 1's observation row (its own position first, then the others in
      index order); one value for the team, given to every herder.

    ``commit=True`` (the selector commits, tasks/commitment.py): each herder's action mask ``[..., N, M]``
    is read too (M more inputs per herder), so the value knows who is committed to which target.
    """

    def __init__(self, n_herders: int, n_targets: int, hidden: Sequence[int], scale: float,
                 inputs: str = "observations", commit: bool = False):
        super().__init__()
        if inputs not in CRITIC_INPUTS:
            raise ValueError(f"critic_input={inputs!r} is unknown: allowed one of {CRITIC_INPUTS}")
        self.scale, self.inputs, self.n_herders, self.commit = float(scale), inputs, n_herders, bool(commit)
        extra = n_targets if commit else 0
        if inputs == "global":
            self.net = mlp(2 * (n_herders + n_targets) + n_herders * extra, 1, hidden)
        else:
            from torchrl.modules import MultiAgentMLP

            self.net = MultiAgentMLP(2 * (n_herders + n_targets) + extra, 1, n_herders, centralized=True,
                                     share_params=True, depth=len(hidden), num_cells=list(hidden),
                                     activation_class=nn.ReLU)

    def forward(self, obs: Tensor, mask: Tensor | None = None) -> Tensor:
        if self.inputs == "global":
            x = obs[..., 0, :] / self.scale
            if self.commit:
                x = torch.cat([x, mask.flatten(-2).to(x.dtype)], dim=-1)
            value = self.net(x)  # [..., 1]
            return value.unsqueeze(-2).expand(*value.shape[:-1], self.n_herders, 1)
        x = obs / self.scale
        if self.commit:
            x = torch.cat([x, mask.to(x.dtype)], dim=-1)
        return self.net(x)


class QSelectionNet(nn.Module):
    """DQN with parameter sharing: one MLP applied to every herder's observation, ``-> Q [..., N, M]``."""

    def __init__(self, n_herders: int, n_targets: int, hidden: Sequence[int], scale: float, features: str = "raw"):
        super().__init__()
        self.n_herders, self.n_targets, self.hidden, self.scale = n_herders, n_targets, list(hidden), float(scale)
        self.features = SelectionFeatures(n_herders, n_targets, scale, features)
        self.net = mlp(self.features.dim, n_targets, hidden)

    def forward(self, obs: Tensor) -> Tensor:
        return self.net(self.features(obs))


class SelectionPolicy(nn.Module):
    """Deterministic deployment form: ``obs [..., N, D] -> target index [..., N]`` (argmax of the
    MAPPO logits or of the Q-values)."""

    def __init__(self, kind: str, net: nn.Module):
        super().__init__()
        if kind not in ("mappo", "dqn"):
            raise ValueError(f"selection policy kind={kind!r} is unknown: allowed 'mappo' or 'dqn'")
        self.kind, self.net = kind, net
        # trained with commitment (tasks/commitment.py): the hierarchy that deploys it commits too
        self.commit = False

    @property
    def n_herders(self) -> int:
        return self.net.n_herders

    @property
    def n_targets(self) -> int:
        return self.net.n_targets

    def forward(self, obs: Tensor) -> Tensor:
        """``obs [..., N', D] -> [..., N']`` for any number of herders N': the networks are
        decentralised with shared weights (a herder's scores depend on its own row only), so rows
        are folded into the batch when N' differs from the N trained for (topological sensing)."""
        n = obs.shape[-2]
        if n == self.n_herders:
            return self.net(obs).argmax(dim=-1)
        rows = obs.reshape(-1, 1, obs.shape[-1]).expand(-1, self.n_herders, -1)
        return self.net(rows)[:, 0].argmax(dim=-1).reshape(obs.shape[:-1])


# logit of a choice a herder may not make (an unsensed or padded target, or any but its commitment):
# exp() of it underflows to exactly 0 (probability 0, never the argmax), yet it stays far from overflow
# when logsumexp, entropies or losses add to it (the dtype's most negative number would overflow to -inf)
MASKED_LOGIT = -1e9


class MaskedLogits(nn.Module):
    """``(obs [..., N, D], mask [..., N, M] bool) -> logits [..., N, M]`` with the choices a herder
    may not make now at a logit of -1e9: under commitment (tasks/commitment.py) a committed herder's
    only choice gets probability 1, log-probability 0 and no gradient."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, obs: Tensor, mask: Tensor) -> Tensor:
        return self.net(obs).masked_fill(~mask, MASKED_LOGIT)


def make_selection_net(kind: str, n_herders: int, n_targets: int, hidden: Sequence[int], scale: float,
                       features: str = "raw") -> nn.Module:
    """The network a selection policy of ``kind`` ("mappo" or "dqn") deploys."""
    if kind == "mappo":
        return SelectionActor(n_herders, n_targets, hidden, scale, features)
    if kind == "dqn":
        return QSelectionNet(n_herders, n_targets, hidden, scale, features)
    raise ValueError(f"selection policy kind={kind!r} is unknown: allowed 'mappo' or 'dqn'")


__all__ = ["CRITIC_INPUTS", "SelectionFeatures", "SelectionActor", "CentralCritic", "QSelectionNet", "SelectionPolicy", "make_selection_net"]
