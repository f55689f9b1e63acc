"""DQN for the driving level: Q-network over the 5x5 velocity grid, epsilon-greedy exploration,
a replay buffer on ``LazyTensorStorage``, TorchRL's ``DQNLoss`` and a periodically copied
target network (``HardUpdate``).

Paper preset (Table A2, ``conf/algo/dqn_paper.yaml``): lr 5e-5, gamma 0.99, epsilon 1 -> 0.05 with decay 1e-3, target update
every 1e4 steps, minibatch 64, hidden 256-128, raw absolute positions as input.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import LazyTensorStorage, OneHot, ReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler
from torchrl.modules import EGreedyModule, QValueModule
from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate

from shepherd.algorithms.base import (GROUP, CollectorLearner, LearnerConfig, check_observed_features, expand_done,
                                     register_algorithm)
from shepherd.models.driving import DrivingFeatures, DrivingPolicy, QDrivingNet
from shepherd.policy_io import driving_arch


@dataclass
class DQNConfig(LearnerConfig):
    """Defaults: the ``fast`` preset for the batched env; what differs from the paper: docs/driving.md."""

    name: str = "dqn"
    num_envs: int = 256
    rollout_steps: int = 16
    total_frames: int = 20_000_000
    buffer_size: int = 1_000_000
    minibatch_size: int = 1024  # paper: 64
    updates_per_batch: int = 8
    warmup_frames: int = 50_000
    lr: float = 2.5e-4  # paper: 5e-5
    gamma: float = 0.99
    eps_init: float = 1.0
    eps_end: float = 0.05
    eps_anneal_frames: int = 2_000_000
    target_update_interval: int = 500  # gradient steps between target-network copies (hard updates; paper: 1e4)
    target_tau: Optional[float] = 0.005  # if set, Polyak-average the target net by this much every step instead
    loss_function: str = "smooth_l1"
    double_dqn: bool = True
    max_grad_norm: Optional[float] = 10.0
    hidden: list[int] = field(default_factory=lambda: [256, 128])
    features: str = "relative"  # [T, T - H] / rho_0 as PPO; paper: absolute [T, H]
    feature_scale: float = 25.0  # for features=absolute (paper: raw positions, 1.0)
    bins: int = 5
    reward_scale: float = 0.01  # the loss sees reward * scale: Q-values of order 10, not 1000 (paper: 1)
    reward: dict = field(default_factory=lambda: {"k_a": 0.5, "k_s": 1.0, "k_c": 0.1, "k_h": 5.0})


class _IndexToVelocity(nn.Module):
    """One-hot action over the grid -> the velocity it stands for (m/s)."""

    def __init__(self, grid: torch.Tensor):
        super().__init__()
        self.register_buffer("grid", grid)

    def forward(self, one_hot: torch.Tensor) -> torch.Tensor:
        return self.grid[one_hot.argmax(dim=-1)]


@register_algorithm("dqn", "driving", DQNConfig)
class DQN(CollectorLearner):
    """DQN with one Q-network; :meth:`update` adds a collected batch to the buffer and trains.

    Exploration and replay sampling draw from torch's global RNG, which the trainer seeds.
    """


    def __init__(self, cfg: DQNConfig, scenario, **kwargs):
        super().__init__(cfg, scenario, **kwargs)
        self._build(*self._q_net())

    def _q_net(self) -> tuple[nn.Module, int, nn.Module]:
        """``(Q-network, number of actions, one-hot -> env action)``."""
        cfg = self.cfg
        check_observed_features(cfg.features, "dqn")
        q_net = QDrivingNet(cfg.hidden, self.scenario.physics.v_h, DrivingFeatures(cfg.features, self._feature_scale(),
                                                                                    self.scenario.goal_radius),
                            cfg.bins)
        return q_net, cfg.bins * cfg.bins, _IndexToVelocity(q_net.grid)

    def _feature_scale(self) -> float:
        return self.cfg.feature_scale if self.cfg.features == "absolute" else self.scenario.start_radius

    def _build(self, q_net: nn.Module, n_actions: int, to_action: nn.Module) -> None:
        """Wire ``q_net`` (observation -> ``n_actions`` Q-values per herder) into TorchRL's DQN parts;
        ``to_action`` maps the greedy one-hot to what the env takes as ``("herders", "action")``."""
        cfg = self.cfg
        self.q_net = q_net.to(self.device)
        self.action_spec = OneHot(n_actions, device=self.device)  # per agent; group dims come from the data
        obs = (GROUP, "observation")
        keys = {"action": (GROUP, "action_index"), "action_value": (GROUP, "action_value"),
                "chosen": (GROUP, "chosen_action_value")}
        self.value_module = TensorDictSequential(
            TensorDictModule(self.q_net, in_keys=[obs], out_keys=[keys["action_value"]]),
            QValueModule(action_space="one_hot", spec=self.action_spec, action_value_key=keys["action_value"],
                         out_keys=[keys["action"], keys["action_value"], keys["chosen"]]),
        )
        self.egreedy = EGreedyModule(self.action_spec, eps_init=cfg.eps_init, eps_end=cfg.eps_end,
                                     annealing_num_steps=max(1, cfg.eps_anneal_frames // cfg.num_envs),
                                     action_key=keys["action"])
        to_env = TensorDictModule(to_action.to(self.device), in_keys=[keys["action"]], out_keys=[(GROUP, "action")])
        self.explore_policy = TensorDictSequential(self.value_module, self.egreedy, to_env)
        self.loss = DQNLoss(self.value_module, loss_function=cfg.loss_function, delay_value=True,
                            double_dqn=cfg.double_dqn, action_space=self.action_spec)
        self.loss.set_keys(action=keys["action"], action_value=keys["action_value"], value=keys["chosen"],
                           reward=(GROUP, "reward"), done=(GROUP, "done"), terminated=(GROUP, "terminated"))
        self.loss.make_value_estimator(gamma=cfg.gamma)
        if cfg.target_tau:
            self.target_updater = SoftUpdate(self.loss, tau=cfg.target_tau)
        else:
            self.target_updater = HardUpdate(self.loss, value_network_update_interval=cfg.target_update_interval)
        self.optimizer = torch.optim.Adam(self.loss.parameters(), lr=cfg.lr)
        self.buffer = ReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size, device=self.device),
                                   sampler=RandomSampler(), batch_size=cfg.minibatch_size)
        self.store_keys = [obs, keys["action"], ("next", obs), ("next", GROUP, "reward"),
                           ("next", GROUP, "done"), ("next", GROUP, "terminated")]
        self.frames_seen = 0

    @property
    def policy(self) -> TensorDictSequential:
        """Epsilon-greedy policy the collector runs."""
        return self.explore_policy

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        cfg = self.cfg
        expand_done(batch)
        stored = batch.select(*self.store_keys).reshape(-1)
        if cfg.reward_scale != 1.0:
            # with Huber loss, Q-values in the thousands (paper gains) learn slowly: saturated gradients
            stored.set(("next", GROUP, "reward"), stored.get(("next", GROUP, "reward")) * cfg.reward_scale)
        self.buffer.extend(stored)
        self.frames_seen += batch.numel()
        self.egreedy.step(batch.shape[-1])  # one annealing step per env step of the batch
        stats = {"epsilon": float(self.egreedy.eps)}
        if self.frames_seen < cfg.warmup_frames:
            return stats
        total = 0.0
        for _ in range(cfg.updates_per_batch):
            sample = self.buffer.sample().to(self.device)
            loss = self.loss(sample)["loss"]
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.max_grad_norm:
                torch.nn.utils.clip_grad_norm_(self.loss.parameters(), cfg.max_grad_norm)
            self.optimizer.step()
            self.target_updater.step()
            total += float(loss.detach())
        stats["loss"] = total / cfg.updates_per_batch
        return stats

    def state_dict(self) -> dict:
        """Networks, optimizer, epsilon, the target copy's step counter and the replay buffer: the
        filled rows of the storage in storage order (a nested dict of tensors, so ``weights_only``
        loads it) and the writer's cursor. A full buffer of 1M selection transitions is about 0.3 GB."""
        n = len(self.buffer)
        return {"loss": self.loss.state_dict(), "optimizer": self.optimizer.state_dict(),
                "eps": self.egreedy.eps.clone(), "frames_seen": self.frames_seen,
                "target_counter": getattr(self.target_updater, "counter", 0),
                "replay": {"n": n, "rows": self.buffer.storage[:n].to_dict() if n else None,
                           "writer": dict(self.buffer._writer.state_dict())}}

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.egreedy.eps.copy_(state["eps"])
        if hasattr(self.target_updater, "counter"):  # HardUpdate copies every value_network_update_interval steps
            self.target_updater.counter = int(state.get("target_counter", 0))
        replay = state.get("replay")
        if replay is None:  # a checkpoint without a saved buffer: refill it before updating again
            self.frames_seen = 0
            return
        self.frames_seen = int(state["frames_seen"])
        if replay["n"]:
            # extending an empty storage writes the rows at 0..n-1: the saved storage order
            self.buffer.extend(TensorDict(replay["rows"], batch_size=[replay["n"]]).to(self.device))
        self.buffer._writer.load_state_dict(replay["writer"])  # where the next transition goes

    def deployment_policy(self) -> DrivingPolicy:
        """Greedy policy for evaluation and export."""
        return DrivingPolicy("dqn", self.q_net)

    def policy_arch(self) -> dict:
        return driving_arch(self.cfg.hidden, self.cfg.features, self.scenario.physics.v_h, self._feature_scale(),
                            self.cfg.bins)
