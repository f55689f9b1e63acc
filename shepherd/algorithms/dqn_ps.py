"""DQN with parameter sharing (``dqn_ps``) for the target-selection level: one Q-network
(``QSelectionNet``) scores the M targets for every herder from its own observation; each buffer
entry holds one decision of all herders, so every herder's transition trains the same network.
The reward is the shared team reward (eq. reward_L2).

Paper preset (appendix, ``conf/algo/dqn_ps_paper.yaml``): one Q-network 512-256 for all herders,
one replay buffer, lr 1e-4, epsilon decay 5e-5 per step, target copy every 1e3 steps, minibatch
64, gamma 0.99, over the frozen 1H1T PPO driver, from scratch. The defaults below are the
``fast`` preset; what differs and what it bought is in ``docs/selection.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import torch
from torch import nn

from shepherd.algorithms.base import SelectionOptions, register_algorithm
from shepherd.algorithms.dqn import DQN, DQNConfig
from shepherd.models.selection import QSelectionNet, SelectionPolicy
from shepherd.policy_io import selection_arch


@dataclass
class DQNPSConfig(SelectionOptions, DQNConfig):
    name: str = "dqn_ps"
    num_envs: int = 256  # paper: 1
    rollout_steps: int = 8  # decisions per env per iteration
    total_frames: int = 4_000_000  # decisions x envs
    minibatch_size: int = 1024  # paper: 64
    updates_per_batch: int = 4  # gradient steps per collected batch
    warmup_frames: int = 20_000  # decisions in the buffer before the first update
    lr: float = 1e-4  # as the paper
    eps_init: float = 0.2  # the warm start already picks well: explore around it
    eps_end: float = 0.02
    eps_anneal_frames: int = 1_000_000
    hidden: list[int] = field(default_factory=lambda: [512, 256])
    features: str = "polar"  # obs / rho_0 plus angles around the goal (paper: raw)
    feature_scale: Optional[float] = None  # features=raw divide by this (m); None = rho_0; paper: 1 (unscaled)
    warm_start: str | None = "p2p"
    reward: dict = field(default_factory=lambda: {"k_t": 1.0, "k_u": 0.0, "k_dup": 0.0})


class _OneHotToIndex(nn.Module):
    def forward(self, one_hot: torch.Tensor) -> torch.Tensor:
        return one_hot.argmax(dim=-1)


@register_algorithm("dqn_ps", "selection", DQNPSConfig)
class DQNPS(DQN):
    """DQN with parameter sharing over the selection env; :meth:`update` as :class:`DQN`."""


    def _q_net(self) -> tuple[nn.Module, int, nn.Module]:
        n, m, cfg = self.scenario.n_herders, self.scenario.n_targets, self.cfg
        # the paper feeds raw positions (dqn_ps_paper: feature_scale 1); the polar features are built on obs / rho_0
        scale = cfg.feature_scale if cfg.features == "raw" and cfg.feature_scale is not None else self.scenario.start_radius
        return QSelectionNet(n, m, cfg.hidden, scale, cfg.features), m, _OneHotToIndex()

    def warm_start_net(self) -> nn.Module:
        """Behaviour cloning fits the Q-network's argmax to P2P's choices (logits = Q-values)."""
        return self.q_net

    def after_warm_start(self) -> None:
        """The target network starts as a copy of the warm-started online network."""
        self.loss.target_value_network_params.update_(self.loss.value_network_params.detach())

    def deployment_policy(self) -> SelectionPolicy:
        return SelectionPolicy("dqn", self.q_net)

    def policy_arch(self) -> dict:
        return selection_arch(self.q_net)
