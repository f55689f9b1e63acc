"""MAPPO for the target-selection level: a shared decentralised actor (softmax over the M
targets, argmax at deployment), a centralised critic that reads every herder's observation (the
global state), TorchRL's ``GAE`` over the shared team reward and ``ClipPPOLoss`` with the
``herders`` group keys.

Paper preset (appendix): lr 5e-4, gamma 0.98, GAE 0.95, clip 0.2, no entropy bonus, 10 epochs,
horizon 32, 32 actors, no minibatching, actor 256-128 ReLU. The ``fast`` preset
(``conf/algo/mappo.yaml``) warm-starts the actor from P2P's choices and is described, with what
each difference bought, in ``docs/selection.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from tensordict.nn import TensorDictModule
from torch.distributions import Categorical
from torchrl.modules import ProbabilisticActor

from shepherd.algorithms.ppo import GROUP, ClipPPOLearner
from shepherd.models.selection import CentralCritic, SelectionActor, SelectionPolicy
from shepherd.physics.simulator import ScenarioParams


@dataclass
class MAPPOConfig:
    name: str = "mappo"
    preset: str = "fast"
    num_envs: int = 256
    rollout_steps: int = 32  # decisions per env per iteration
    total_frames: int = 4_000_000  # decisions x envs
    epochs: int = 4
    minibatch_size: int = 4096
    lr: float = 1e-4
    gamma: float = 0.98
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    critic_coeff: float = 0.5
    entropy_coeff: float = 0.0
    normalize_advantage: bool = True
    max_grad_norm: float | None = 1.0
    hidden: list[int] = field(default_factory=lambda: [256, 128])
    features: str = "polar"  # "raw": obs / rho_0 (paper); "polar": plus angles around the goal (models/selection.py)
    critic_hidden: list[int] = field(default_factory=lambda: [256, 128])
    critic_warmup_iterations: int = 20  # critic-only updates first, so that a warm-started actor meets sane advantages
    n_w: int = 5  # physics steps per decision during training
    driver: str = "driving_herd"  # shipped driver name or a policy .pt path
    warm_start: str | None = "p2p"  # behaviour-clone P2P's choices before PPO; None = from scratch
    warm_start_episodes: int = 256
    warm_start_steps: int = 3000
    reward: dict = field(default_factory=lambda: {"k_t": 0.01, "k_u": 0.0})


class MAPPO(ClipPPOLearner):
    """One MAPPO learner over :class:`SelectionEnv`; :meth:`update` consumes a batch ``[B, T]``."""

    name = "mappo"
    level = "selection"

    def __init__(self, cfg: MAPPOConfig, scenario: ScenarioParams, device: torch.device | str = "cpu",
                 generator: torch.Generator | None = None):
        self.cfg = cfg
        self.device = torch.device(device)
        self.generator = generator
        n, m, scale = scenario.n_herders, scenario.n_targets, scenario.start_radius
        self.actor_net = SelectionActor(n, m, cfg.hidden, scale, cfg.features).to(self.device)
        self.critic_net = CentralCritic(n, m, cfg.critic_hidden, scale).to(self.device)
        obs, logits = (GROUP, "observation"), (GROUP, "logits")
        self.actor = ProbabilisticActor(
            TensorDictModule(self.actor_net, in_keys=[obs], out_keys=[logits]),
            in_keys={"logits": logits}, out_keys=[(GROUP, "action")], distribution_class=Categorical,
            return_log_prob=True, log_prob_key=(GROUP, "action_log_prob"))
        self.critic = TensorDictModule(self.critic_net, in_keys=[obs], out_keys=[(GROUP, "state_value")])
        self._wire(cfg)

    def warm_start_net(self):
        """The network a behaviour-cloning warm start fits (logits over targets)."""
        return self.actor_net

    def deployment_policy(self) -> SelectionPolicy:
        """Argmax of the actor's logits, for evaluation and export."""
        return SelectionPolicy("mappo", self.actor_net)

    def arch(self) -> dict:
        a = self.actor_net
        return {"n_herders": a.n_herders, "n_targets": a.n_targets, "hidden": list(a.hidden), "scale": a.scale,
                "features": a.features.mode}
