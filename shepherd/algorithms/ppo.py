"""PPO for the driving level: Gaussian actor with tanh-bounded mean, separate critic,
TorchRL's ``GAE`` and ``ClipPPOLoss`` over the ``herders`` group. :class:`ClipPPOLearner` is the
part MAPPO (``algorithms/mappo.py``) shares.

Paper preset (Table A2, ``conf/algo/ppo_paper.yaml``): lr 5e-4, gamma 0.98, GAE 0.95, clip 0.2,
value coeff 0.5, entropy coeff 0.1, 10 epochs, horizon 4096, minibatch 128, 8 actors. The
defaults below are the ``fast`` preset; what differs and why is in ``docs/driving.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import IndependentNormal, ProbabilisticActor
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from shepherd.algorithms.base import (GROUP, ClipPPOConfig, CollectorLearner, check_observed_features, expand_done,
                                     register_algorithm)
from shepherd.models.driving import DrivingFeatures, DrivingPolicy, GaussianDrivingActor
from shepherd.models.mlp import hidden_sizes, mlp
from shepherd.policy_io import PolicyFileError, driving_arch, load_driving_policy, resolve_policy


@dataclass
class PPOConfig(ClipPPOConfig):
    name: str = "ppo"
    # 256 x 64 frames per iteration, 3 x 64 hidden, lr 7e-4 and a check every 262k frames reach the
    # bar in fewer frames and seconds than 1024 x 64, 5 x 64, 5e-4 and 1M (docs/driving.md,
    # "Training speed"): the update is compute-bound, so frames to the bar decide the wall time
    num_envs: int = 256  # paper: 8 actors
    rollout_steps: int = 64  # paper: horizon 4096
    total_frames: int = 12_000_000
    minibatch_size: int = 4096  # paper: 128
    lr: float = 7e-4  # paper: 5e-4
    entropy_coeff: float = 0.02  # paper: 0.1 (drives the std up without bound with clipped actions)
    log_std_init: float = 1.0  # paper: not given
    hidden: list[int] = field(default_factory=lambda: [64] * 3)  # paper: 5 x 64
    validate_every_frames: int = 262_144
    features: str = "relative"  # [T, T - H] / rho_0
    reward: dict = field(default_factory=lambda: {"k_a": 0.05, "k_s": 0.1, "k_c": 0.001, "k_h": 5.0})
    init_actor: Optional[str] = None  # fine-tune from a driving policy (.pt path or shipped name); None = from scratch
    # level=herd_driving only: who picks each herder's target, "p2p" (P2P's choice every 0.3 s) or
    # "random" (a uniform draw held until that target is inside the goal: no heuristic in the loop)
    chooser: str = "p2p"


class ValueScale(nn.Module):
    """``loc + scale * net(...)``: a critic whose ``net`` predicts standardised values. ``loc`` and
    ``scale`` (buffers, in the return's units) start at 0 and 1 and are set once, by :meth:`fit`."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net
        self.register_buffer("loc", torch.zeros(()))
        self.register_buffer("scale", torch.ones(()))
        self.register_buffer("fitted", torch.zeros((), dtype=torch.bool))

    def forward(self, *args: torch.Tensor) -> torch.Tensor:
        return self.loc + self.scale * self.net(*args)

    def fit(self, targets: torch.Tensor) -> None:
        """Standardise by ``targets``' mean and std (a std of 0 keeps the scale at 1)."""
        std = targets.std()
        self.loc.copy_(targets.mean())
        self.scale.copy_(std if float(std) > 0 else torch.ones_like(std))
        self.fitted.fill_(True)


class ClipPPOLearner(CollectorLearner):
    """What PPO (driving) and MAPPO (selection) share: ``ClipPPOLoss`` and ``GAE`` on the
    ``herders`` group keys, and the minibatch update with optional critic-only warm-up iterations.

    Subclasses build ``actor_net``, ``critic_net``, ``actor`` and ``critic`` and then call
    :meth:`_wire`; they may add stats in :meth:`_extra_stats`.
    """

    def _wire(self, cfg: ClipPPOConfig) -> None:
        # The advantage is [minibatch, herders, 1]. Its statistics are taken over the minibatch and
        # the herders together (the team, as the shared actor of MAPPO is trained on every herder's
        # samples): only the trailing value dimension, of size 1, is excluded, which states the
        # reduction explicitly and leaves the numbers as a reduction over every dimension gives.
        self.value_scale = None
        if cfg.value_norm:  # the loss and GAE call the same module, so both see loc and scale
            self.value_scale = ValueScale(self.critic.module).to(self.device)
            self.critic.module = self.value_scale
        self.loss = ClipPPOLoss(self.actor, self.critic, clip_epsilon=cfg.clip_epsilon,
                                entropy_coeff=cfg.entropy_coeff, critic_coeff=cfg.critic_coeff,
                                normalize_advantage=cfg.normalize_advantage,
                                normalize_advantage_exclude_dims=(-1,), loss_critic_type="l2")
        keys = dict(reward=(GROUP, "reward"), value=(GROUP, "state_value"),
                    done=(GROUP, "done"), terminated=(GROUP, "terminated"))
        self.loss.set_keys(sample_log_prob=(GROUP, "action_log_prob"), action=(GROUP, "action"), **keys)
        self.gae = GAE(gamma=cfg.gamma, lmbda=cfg.gae_lambda, value_network=self.critic, average_gae=False)
        self.gae.set_keys(**keys)
        self.optimizer = torch.optim.Adam(self.loss.parameters(), lr=cfg.lr)
        # minibatch indexing costs per key: keep only what the loss reads
        self.loss_keys = [(GROUP, "observation"), (GROUP, "action"), (GROUP, "action_log_prob"), "advantage",
                          "value_target"]
        self.updates = 0

    @property
    def policy(self) -> ProbabilisticActor:
        """The stochastic policy the collector runs."""
        return self.actor

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """GAE over the batch, then ``epochs`` passes of shuffled minibatches of ClipPPOLoss
        (the critic's loss only during the first ``critic_warmup_iterations`` updates)."""
        cfg = self.cfg
        expand_done(batch)
        with torch.no_grad():
            self.gae(batch)
            if self.value_scale is not None and not bool(self.value_scale.fitted):
                self.value_scale.fit(batch.get("value_target"))
                self._scale_critic_loss()
                self.gae(batch)  # the advantages under the standardised critic
            diagnostics = self._batch_stats(batch)
        flat = batch.select(*self.loss_keys).reshape(-1)
        n = flat.shape[0]
        mb = min(cfg.minibatch_size, n)
        totals: dict[str, float] = {}
        steps = 0
        warming = self.updates < cfg.critic_warmup_iterations
        for _ in range(cfg.epochs):
            perm = torch.randperm(n, generator=self.generator, device=self.device)
            for start in range(0, n - mb + 1, mb):
                out = self.loss(flat[perm[start:start + mb]])
                loss = out["loss_critic"] if warming else out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.max_grad_norm:
                    torch.nn.utils.clip_grad_norm_(self.loss.parameters(), cfg.max_grad_norm)
                self.optimizer.step()
                for k in ("loss_objective", "loss_critic", "loss_entropy", "entropy", "clip_fraction", "kl_approx"):
                    if k in out.keys():
                        totals[k] = totals.get(k, 0.0) + float(out[k].detach().mean())
                steps += 1
        self.updates += 1
        stats = {k: v / max(steps, 1) for k, v in totals.items()}
        stats["critic_warmup"] = float(warming)
        stats.update(diagnostics)
        stats.update(self._extra_stats())
        return stats

    def _batch_stats(self, batch: TensorDictBase) -> dict[str, float]:
        """Diagnostics of the collected batch after GAE: the critic's explained variance,
        ``1 - Var(G - V) / Var(G)`` over the batch's value targets G (1: the critic predicts the
        returns, 0: no better than their mean, < 0: worse); NaN when the targets do not vary."""
        target, value = batch.get("value_target"), batch.get((GROUP, "state_value"))
        var = target.var()
        ev = 1.0 - (target - value).var() / var if var > 0 else torch.tensor(float("nan"))
        return {"explained_variance": float(ev)}

    def _scale_critic_loss(self) -> None:
        """The critic's loss in standardised units: ``critic_coeff / scale^2`` times the squared error."""
        self.loss.critic_coeff.fill_(self.cfg.critic_coeff / float(self.value_scale.scale) ** 2)

    def _extra_stats(self) -> dict[str, float]:
        return {}

    def state_dict(self) -> dict:
        state = {"actor": self.actor_net.state_dict(), "critic": self.critic_net.state_dict(),
                 "optimizer": self.optimizer.state_dict(), "updates": self.updates}
        if self.value_scale is not None:
            state["value_scale"] = {k: v for k, v in self.value_scale.state_dict().items() if not k.startswith("net.")}
        return state

    def load_state_dict(self, state: dict) -> None:
        self.actor_net.load_state_dict(state["actor"])
        self.critic_net.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.updates = int(state.get("updates", 0))
        if self.value_scale is not None and "value_scale" in state:
            for k, v in state["value_scale"].items():
                getattr(self.value_scale, k).copy_(v)
            if bool(self.value_scale.fitted):
                self._scale_critic_loss()


class _Critic(nn.Module):
    def __init__(self, hidden, features: DrivingFeatures):
        super().__init__()
        self.features, self.net = features, mlp(features.dim, 1, hidden)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(self.features(obs))


@register_algorithm("ppo", "driving", PPOConfig)
class PPO(ClipPPOLearner):
    """One PPO learner; :meth:`update` consumes one collected batch ``[B, T]``."""


    def __init__(self, cfg: PPOConfig, scenario, **kwargs):
        super().__init__(cfg, scenario, **kwargs)
        v_h, scale = scenario.physics.v_h, scenario.start_radius
        init = None
        if cfg.init_actor:  # fine-tuning keeps the saved driver's layers, whatever the preset's hidden says
            init = load_driving_policy(resolve_policy(cfg.init_actor, key="algo.init_actor", prefix="driving_"))
            if init.kind != "ppo":
                raise PolicyFileError(f"algo.init_actor={cfg.init_actor!r} holds a {init.kind} policy: PPO fine-tunes "
                                      f"a ppo driver (allowed: driving_ppo, driving_herd, driving_herd_bc, "
                                      f"driving_herd_goal or a ppo .pt)")
            cfg.hidden = hidden_sizes(init.net)
            cfg.features = init.net.features.mode  # and its inputs (a goal-aware driver has two more)
        check_observed_features(cfg.features, "ppo", cfg.init_actor)
        rg = scenario.goal_radius  # read only by a goal-aware feature mode
        self.actor_net = GaussianDrivingActor(cfg.hidden, v_h, DrivingFeatures(cfg.features, scale, rg),
                                              cfg.log_std_init).to(self.device)
        self.critic_net = _Critic(cfg.hidden, DrivingFeatures(cfg.features, scale, rg)).to(self.device)
        obs, loc, scale_key = (GROUP, "observation"), (GROUP, "loc"), (GROUP, "scale")
        self.actor = ProbabilisticActor(
            TensorDictModule(self.actor_net, in_keys=[obs], out_keys=[loc, scale_key]),
            in_keys={"loc": loc, "scale": scale_key}, out_keys=[(GROUP, "action")],
            distribution_class=IndependentNormal, return_log_prob=True, log_prob_key=(GROUP, "action_log_prob"))
        self.critic = TensorDictModule(self.critic_net, in_keys=[obs], out_keys=[(GROUP, "state_value")])
        if init is not None:  # the actor's mean starts from the saved driver; the std restarts at log_std_init
            state = {k: v for k, v in init.net.state_dict().items() if k != "log_std"}
            self.actor_net.load_state_dict(state, strict=False)
        self._wire(cfg)

    def _extra_stats(self) -> dict[str, float]:
        return {"policy_std": float(self.actor_net.log_std.detach().exp().mean())}

    def deployment_policy(self) -> DrivingPolicy:
        """Deterministic mean policy for evaluation and export."""
        return DrivingPolicy("ppo", self.actor_net)

    def policy_arch(self) -> dict:
        return driving_arch(self.cfg.hidden, self.cfg.features, self.scenario.physics.v_h, self.scenario.start_radius)
