"""MAPPO for the target-selection level: a shared decentralised actor (softmax over the M
targets, argmax at deployment), a centralised critic that reads every herder's observation (the
global state), TorchRL's ``GAE`` over the shared team reward and ``ClipPPOLoss`` with the
``herders`` group keys.

Paper preset (appendix, ``conf/algo/mappo_paper.yaml``): lr 5e-4, gamma 0.98, GAE 0.95, clip 0.2, no entropy bonus, 10 epochs,
horizon 32, 32 actors, no minibatching, actor 256-128 ReLU. The ``fast`` preset
(the defaults below) warm-starts the actor from P2P's choices and is described, with what
each difference bought, in ``docs/selection.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import torch
from tensordict.nn import TensorDictModule
from torch.distributions import Categorical
from torchrl.modules import ProbabilisticActor

from shepherd.algorithms.base import GROUP, ClipPPOConfig, SelectionOptions, register_algorithm
from shepherd.algorithms.ppo import ClipPPOLearner
from shepherd.models.selection import CentralCritic, MaskedLogits, SelectionActor, SelectionPolicy
from shepherd.models.set_selection import (MASKED_LOGIT, Sensing, SetCritic, SetSelectionActor, SetSelectionPolicy,
                                           VelocityInput, load_position_only)
from shepherd.policy_io import PolicyFileError, load_hierarchy, resolve_policy, selection_arch
from shepherd.tasks.rewards import duplicate_choices


@dataclass
class MAPPOConfig(SelectionOptions, ClipPPOConfig):
    """Defaults: the ``fast`` preset for the batched selection env."""

    name: str = "mappo"
    num_envs: int = 256  # paper: 32 actors
    rollout_steps: int = 32  # decisions per env per iteration (paper: horizon 32)
    total_frames: int = 4_000_000  # decisions x envs
    minibatch_size: int = 4096  # paper: no minibatching
    lr: float = 1e-4  # paper: 5e-4 (fine-tuning a warm start)
    max_grad_norm: Optional[float] = 1.0
    critic_warmup_iterations: int = 20  # paper: none
    hidden: list[int] = field(default_factory=lambda: [256, 128])
    features: str = "polar"  # "raw": obs / rho_0 (paper); "polar": plus angles around the goal (models/selection.py)
    critic_hidden: list[int] = field(default_factory=lambda: [256, 128])
    # "observations": every herder's observation (28 inputs at N=2, M=5); "global": the paper's
    # global state [H_1..H_N, T_1..T_M] (14); arch=mlp only
    critic_input: str = "observations"
    warm_start: Optional[str] = "p2p"  # paper: from scratch (null)
    # fine-tune: the actor starts from the selector of this hierarchy (.pt or shipped name, e.g.
    # selection_mappo_scratch) and the critic from scratch; its arch must match this config's
    init_actor: Optional[str] = None
    # "mlp": the fixed-size networks above (SelectionActor, CentralCritic); "set": the size-agnostic
    # attention actor and pooling critic of models/set_selection.py, which ignore
    # hidden/features/critic_hidden and read the set_* and sensing keys below instead
    arch: str = "mlp"
    set_dim: int = 64  # token width
    set_heads: int = 4  # attention heads (divides set_dim)
    set_layers: int = 2  # rounds of target -> (self, herders, targets) attention
    set_target_keys: str = "all"  # "all": targets attend to every sensed target; "mean": to their mean (cheaper)
    set_hidden: list[int] = field(default_factory=lambda: [64])  # per-target score MLP
    set_critic_hidden: list[int] = field(default_factory=lambda: [64])  # critic head after pooling
    # "herder": a value per herder row; "team": one from herder 1's row for all (N x cheaper; exact
    # with a shared reward, k_dup = 0; models/set_selection.py, SetCritic)
    set_critic_pool: str = "herder"
    # the actor's and critic's target tokens also read each target's velocity (the env's target_vel,
    # m/s; models/set_selection.py, velocity_features); a position-only init_actor is loaded with
    # those inputs' weights at zero, so training starts from what it did; arch=set only
    set_velocities: bool = False
    # more herd sizes for MAPPO itself, each [N, M, rho_0 (m), rho_G (m)] (arch=set only): the
    # iterations cycle through the level's size and these, each size its own envs (num_envs of
    # them, twice the level's horizon, as warm_start_sizes), its own goal radius in the actor's and
    # critic's features and its reward per target at the level's scale (k_t x M_level / M, so one
    # critic's returns keep one scale); validation stays at the level's size
    train_sizes: list = field(default_factory=list)
    # the frozen driver at the train_sizes entries (shipped name or .pt), as the deployed preset's
    # controller.scaling_driver runs at the large-herd levels; null = algo.driver at every size
    scaling_driver: Optional[str] = None
    sensed_targets: int = 0  # each herder senses its k nearest targets; 0 = all
    sensed_herders: int = 0  # ... and its k nearest other herders; 0 = all
    sensing_radius: float = 0.0  # ... and only those within this radius (m); 0 = no limit


@register_algorithm("mappo", "selection", MAPPOConfig)
class MAPPO(ClipPPOLearner):
    """One MAPPO learner over :class:`SelectionEnv`; :meth:`update` consumes a batch ``[B, T]``."""


    def __init__(self, cfg: MAPPOConfig, scenario, **kwargs):
        super().__init__(cfg, scenario, **kwargs)
        n, m, scale = scenario.n_herders, scenario.n_targets, scenario.start_radius
        if cfg.arch == "set":
            sensing = Sensing(cfg.sensed_targets, cfg.sensed_herders, float(cfg.sensing_radius))
            self.actor_net = SetSelectionActor(n, m, cfg.set_hidden, scale, cfg.set_dim, cfg.set_heads,
                                               cfg.set_layers, sensing, cfg.set_target_keys,
                                               scenario.goal_radius, cfg.set_velocities).to(self.device)
            self.critic_net = SetCritic(cfg.set_critic_hidden, scale, cfg.set_dim, cfg.set_heads,
                                        scenario.goal_radius, cfg.set_critic_pool,
                                        cfg.set_velocities).to(self.device)
        else:
            self.actor_net = SelectionActor(n, m, cfg.hidden, scale, cfg.features).to(self.device)
            self.critic_net = CentralCritic(n, m, cfg.critic_hidden, scale, cfg.critic_input,
                                            commit=cfg.commit).to(self.device)
        if cfg.init_actor:
            self._load_actor(cfg.init_actor)
        obs, logits = (GROUP, "observation"), (GROUP, "logits")
        velocities = cfg.arch == "set" and cfg.set_velocities
        # with commitment the env's action mask pins a committed herder's choice (tasks/commitment.py)
        if cfg.commit:
            logit_module = TensorDictModule(MaskedLogits(self.actor_net), in_keys=[obs, (GROUP, "action_mask")],
                                            out_keys=[logits])
        elif velocities:  # the env's raw target velocities [B, M, 2], the same for every herder row
            logit_module = TensorDictModule(VelocityInput(self.actor_net), in_keys=[obs, "target_vel"],
                                            out_keys=[logits])
        else:
            logit_module = TensorDictModule(self.actor_net, in_keys=[obs], out_keys=[logits])
        self.actor = ProbabilisticActor(
            logit_module,
            in_keys={"logits": logits}, out_keys=[(GROUP, "action")], distribution_class=Categorical,
            return_log_prob=True, log_prob_key=(GROUP, "action_log_prob"))
        critic_in = [obs, (GROUP, "action_mask")] if cfg.commit and cfg.arch != "set" else [obs]
        critic_net = VelocityInput(self.critic_net) if velocities else self.critic_net
        self.critic = TensorDictModule(critic_net, in_keys=[obs, "target_vel"] if velocities else critic_in,
                                       out_keys=[(GROUP, "state_value")])
        self._wire(cfg)
        if cfg.commit:  # the loss re-evaluates log-probabilities under the same masks
            self.loss_keys.append((GROUP, "action_mask"))
        if velocities:  # ... and from the same velocities
            self.loss_keys.append("target_vel")

    def _load_actor(self, name: str) -> None:
        """Copy the selector weights of hierarchy ``name`` into the actor (one-line errors on a mismatch)."""
        selector, _ = load_hierarchy(resolve_policy(name, key="algo.init_actor", prefix="selection_"))
        if selector.kind != "mappo":
            raise PolicyFileError(f"algo.init_actor={name!r} holds a {selector.kind} selector: allowed a mappo one")
        source_reads_velocities = bool(getattr(selector.net, "velocities", False))
        try:
            if getattr(self.actor_net, "velocities", False) and not source_reads_velocities:
                load_position_only(self.actor_net, selector.net.state_dict())  # velocity inputs at zero
            else:
                self.actor_net.load_state_dict(selector.net.state_dict())
        except RuntimeError:
            raise PolicyFileError(f"algo.init_actor={name!r}: its selector's layers do not match this run's "
                                  f"algo.arch/hidden/features and level sizes (allowed: a hierarchy trained "
                                  f"with the same)") from None

    def set_goal_radius(self, radius: float) -> None:
        """The goal radius (m) the set actor and critic measure a target's distance outside the goal
        against: over ``algo.train_sizes`` the runner sets each batch's own, as a deployed set
        selector is told the radius of the level it runs at (an MLP reads no radius)."""
        if self.cfg.arch == "set":
            self.actor_net.goal_radius = self.critic_net.goal_radius = float(radius)

    def _batch_stats(self, batch) -> dict[str, float]:
        """Besides the explained variance: how often a herder's choice changes from one decision to
        the next within an episode (``switch_rate``; a uniform random choice over M targets
        switches with probability 1 - 1/M), and the fraction of decisions after which every target
        is inside the goal (``chi_one_rate``: does any training episode ever gather?), and the
        fraction of herder decisions whose target another herder also chose (``duplicate_rate``;
        of the sampled choices, which under commitment are the committed targets: the action mask
        leaves a committed herder one choice)."""
        stats = super()._batch_stats(batch)
        action = batch.get((GROUP, "action"))  # [B, T, N]
        if action.shape[-1] > 1:
            stats["duplicate_rate"] = float((duplicate_choices(action.flatten(0, -2)) > 0).float().mean())
        if action.shape[1] > 1:
            same_episode = ~batch.get(("next", "done"))[:, :-1]  # [B, T-1, 1]: step t+1 continues t's episode
            changed = (action[:, 1:] != action[:, :-1]) & same_episode
            stats["switch_rate"] = float(changed.sum() / (same_episode.sum() * action.shape[-1]).clamp_min(1))
        chi = batch.get(("next", "chi"), None)
        if chi is not None:
            stats["chi_one_rate"] = float((chi >= 1.0).float().mean())
        return stats

    def warm_start_net(self):
        """The network a behaviour-cloning warm start fits (logits over targets)."""
        return self.actor_net

    def warm_start_labels(self, obs, labels):
        """With ``arch=set`` and limited sensing, P2P (which sees everything) may pick a target the
        herder does not sense; such labels are ignored (-100) rather than fitted, which would only
        push the sensed logits down towards uniform."""
        if self.cfg.arch != "set" or (self.actor_net.sensing.targets == 0 and self.actor_net.sensing.radius == 0):
            return labels  # every target is sensed: every label is a choice the herder can make
        with torch.no_grad():  # in chunks: the warm start holds hundreds of thousands of states
            sensed = torch.cat([self.actor_net(chunk) > MASKED_LOGIT for chunk in obs.split(16384)])
        return torch.where(sensed.gather(-1, labels.unsqueeze(-1)).squeeze(-1), labels, torch.full_like(labels, -100))

    def deployment_policy(self) -> SelectionPolicy:
        """Argmax of the actor's logits, for evaluation and export."""
        policy = SetSelectionPolicy(self.actor_net) if self.cfg.arch == "set" else \
            SelectionPolicy("mappo", self.actor_net)
        policy.commit = bool(self.cfg.commit)
        return policy

    def policy_arch(self) -> dict:
        arch = self.actor_net.arch() if self.cfg.arch == "set" else selection_arch(self.actor_net)
        if self.cfg.commit:
            arch["commit"] = True
        return arch
