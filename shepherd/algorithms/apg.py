"""Analytic policy gradient (APG) for the herd driver: back-propagation through the differentiable
batched physics.

The simulator is pure torch and the target noise enters additively, so the team cost of a
window of ``rollout_steps`` steps is a differentiable function of the driver's parameters. Each
iteration rolls ``num_envs`` herds forward by one window with the driver acting for every herder
(targets chosen by P2P, as in ``level=herd_driving``), back-propagates the cost and takes one Adam
step; the state is then detached and the rollout continues (truncated back-propagation through
time). Episodes restart after ``episode_time`` seconds, staggered so that every phase of an
episode (gathering, containment) is always in the batch. Under a perturbed scenario
(``env.perturbation.scale > 0``) each episode draws its own sigma, zeta and beta when it starts,
as the collectors' envs do, so the driver is tuned over the distribution it will be deployed in.

Cost per step, averaged over envs (units: m and m/s; ``c`` the goal centre at that time, so a
moving goal is followed):
``sum_i (|T_i - c| - rho_G)^+  +  k_depth sum_i |T_i - c|  +  k_u sum_j |u_j|  +  k_chase sum_j |H_j - T_sel(j)|``,
i.e. the paper's selection reward (eq. reward_L2) with gain 1, a containment term that keeps
paying for pushing targets deeper, an effort term that rewards herders that rest, and (off by
default) a chase term that keeps each herder close to the target it drives.

Not in the paper: it fine-tunes the PPO driver's network, warm-started from P2P's polar driving
(docs/selection.md), from a heuristic-free driver (presets ``apg_scratch`` and, at 1H1T,
``apg_drive_scratch``), or from a fresh network (``init_actor=None``). The policy it exports is a
plain ``DrivingPolicy`` of kind ``ppo``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import torch
from torch import Tensor

from shepherd.algorithms.base import GradientLearner, LearnerConfig, register_algorithm
from shepherd.config import ConfigError
from shepherd.controllers import P2PController, p2p_targets
from shepherd.models.driving import (VELOCITY_FEATURES, DrivingFeatures, DrivingPolicy, GaussianDrivingActor,
                                     widen_to_velocity)
from shepherd.models.mlp import hidden_sizes
from shepherd.physics.dynamics import EnvPhysics, dynamics_step
from shepherd.physics.goal import StaticGoal
from shepherd.physics.initial import uniform_disk
from shepherd.physics.perturbation import draw_physics
from shepherd.tasks.commitment import CHOOSERS, Commitment
from shepherd.policy_io import PolicyFileError, driving_arch, load_driving_policy, resolve_policy


@dataclass
class APGConfig(LearnerConfig):
    name: str = "apg"
    preset: str = "herd"
    num_envs: int = 512
    rollout_steps: int = 40  # the back-propagation window (steps of dt)
    total_frames: int = 12_288_000  # envs x steps (600 iterations)
    lr: float = 5e-5
    gamma: float = 1.0  # unused: the window cost is undiscounted (kept for the common config checks)
    minibatch_size: int = 1  # unused
    max_grad_norm: float = 1.0
    episode_time: float = 40.0  # s before an env restarts from fresh positions; episodes are staggered
    decision_interval: float = 0.3  # s between P2P target choices, as P2P
    k_depth: float = 0.1  # cost per m of every target's distance from the goal centre
    k_u: float = 0.02  # cost per m/s of herder speed
    # cost per m of each herder's distance from the target it chases (the paper's driving reward
    # has the same term): the window cost is flat in the driver's weights while a herder is far from
    # every target, so without it APG erodes the approach a driver that did not learn it from P2P has
    k_chase: float = 0.0
    init_actor: Optional[str] = "driving_herd_bc"  # the driver distilled from P2P's polar driving; None: from scratch
    # who picks each herder's target while the driver trains: "p2p" (P2P's choice, re-decided every
    # decision_interval), or "random": a uniform draw that the herder commits to until that target
    # is inside the goal (tasks/commitment.py), so no heuristic is in the loop (preset apg_scratch)
    chooser: str = "p2p"
    hidden: list[int] = field(default_factory=lambda: [64] * 5)
    # the driver's inputs (models/driving.py); with init_actor: its own, except that relative_velocity
    # widens a relative driver with the chased target's velocity (zero weights at first)
    features: str = "relative"


@register_algorithm("apg", "driving", APGConfig)
class APG(GradientLearner):
    """Fine-tunes a driving actor by gradients through the physics; no collector, no replay."""


    def __init__(self, cfg: APGConfig, scenario, **kwargs):
        super().__init__(cfg, scenario, **kwargs)
        if self.generator is None:
            self.generator = torch.Generator(device=self.device).manual_seed(0)
        self.goal = self.goal if self.goal is not None else StaticGoal()
        if cfg.init_actor:
            policy = load_driving_policy(resolve_policy(cfg.init_actor, key="algo.init_actor", prefix="driving_"))
            if policy.kind != "ppo":
                raise PolicyFileError(f"algo.init_actor={cfg.init_actor!r} holds a {policy.kind} policy: APG tunes a "
                                      f"ppo driver (allowed: driving_ppo, driving_herd, driving_herd_bc, "
                                      f"driving_herd_goal, a ppo .pt or null)")
            self.actor_net = policy.net.to(self.device).train()
            if cfg.features in VELOCITY_FEATURES and not self.actor_net.features.reads_velocity:
                # the same driver with the chased target's velocity as two more inputs (zero weights at first)
                try:
                    self.actor_net = widen_to_velocity(self.actor_net).train()
                except ValueError as err:  # not a relative driver: the message says what is allowed
                    raise ConfigError(f"algo.features={cfg.features!r} over algo.init_actor={cfg.init_actor!r}: "
                                      f"{err}") from None
            self.actor_net.features.goal_radius = scenario.goal_radius  # a goal-aware driver is tuned at this goal
            cfg.features = self.actor_net.features.mode
            cfg.hidden = hidden_sizes(self.actor_net.net)
        else:  # from scratch: a fresh actor drawn from torch's (seeded) global RNG, as PPO's
            self.actor_net = GaussianDrivingActor(cfg.hidden, scenario.physics.v_h,
                                                  DrivingFeatures(cfg.features, scenario.start_radius,
                                                                                  scenario.goal_radius)).to(self.device)
        self.optimizer = torch.optim.Adam(self.actor_net.net.parameters(), lr=cfg.lr)
        if cfg.chooser not in CHOOSERS:
            raise ValueError(f"algo.chooser={cfg.chooser!r} is unknown: allowed one of {list(CHOOSERS)}")
        # the random chooser builds no heuristic at all: nothing of P2P runs on that path
        self.p2p = P2PController(scenario) if cfg.chooser == "p2p" else None
        self.commitment = Commitment(scenario.goal_radius)
        self.decision_steps = max(1, round(cfg.decision_interval / scenario.physics.dt))
        self.episode_steps = max(1, round(cfg.episode_time / scenario.physics.dt))
        b, n, m = cfg.num_envs, scenario.n_herders, scenario.n_targets
        self.herders, self.targets, self.velocities = self._fresh(b)
        self.age = torch.randint(0, self.episode_steps, (b,), generator=self.generator, device=self.device)
        # a perturbed scenario (env.perturbation.scale > 0): each episode draws its own sigma, zeta,
        # beta [B] at its start, as the collectors' envs do; None = the nominal constants
        self.env_physics = self._draw_physics(b)
        self.n, self.m = n, m
        self.selected = self._choose(*self._goal_frame(self.herders, self.targets))

    def _choose(self, h: Tensor, t: Tensor) -> Tensor:
        """Fresh choices ``[B, N]`` at goal-centred positions: P2P's, or random under commitment."""
        if self.p2p is not None:
            return p2p_targets(self.p2p, h, t)
        fresh = torch.randint(0, self.m, h.shape[:2], generator=self.generator, device=self.device)
        return self.commitment.choose(fresh, t)

    def _fresh(self, b: int):
        """Start positions in the start disk around the origin, as ``ShepherdSim.reset`` draws them (m)."""
        s = self.scenario
        pts = uniform_disk((b, s.n_herders + s.n_targets), s.start_radius, self.generator, self.device)
        n = s.n_herders
        return pts[:, :n], pts[:, n:], torch.zeros(b, s.n_targets, 2, device=self.device)

    def _draw_physics(self, b: int):
        s = self.scenario
        if not s.perturbation.active:
            return None  # the nominal path draws nothing, so its random stream is unchanged
        return draw_physics(s.physics, s.perturbation, b, self.generator, self.device)[0]

    def _center(self) -> Tensor:
        """Goal centre ``[B, 1, 2]`` (m) at each env's episode time."""
        return self.goal(self.age.to(torch.float32) * self.scenario.physics.dt).unsqueeze(-2)

    def _goal_frame(self, h: Tensor, t: Tensor) -> tuple[Tensor, Tensor]:
        c = self._center()
        return h - c, t - c

    def train_iteration(self) -> dict[str, float]:
        """One window forward, one backward, one Adam step. Returns the mean cost terms per step."""
        cfg, p, rg = self.cfg, self.scenario.physics, self.scenario.goal_radius
        h, t, v = self.herders.detach(), self.targets.detach(), self.velocities.detach()
        b = h.shape[0]
        totals = {"excess": 0.0, "depth": 0.0, "effort": 0.0, "chase": 0.0}
        cost = torch.zeros((), device=self.device)
        for _ in range(cfg.rollout_steps):
            c = self._center()
            if self.p2p is None:  # random choices under commitment: a free herder draws at every step
                self.selected = self._choose(h.detach() - c, t.detach() - c)
            else:
                due = self.age % self.decision_steps == 0
                if bool(due.any()):
                    self.selected = torch.where(due.unsqueeze(-1), self._choose(h.detach() - c, t.detach() - c),
                                                self.selected)
            index = self.selected.unsqueeze(-1).expand(b, self.n, 2)
            obs = [h - c, t.gather(1, index) - c]
            if self.actor_net.features.reads_velocity:  # the gradient flows through the velocity too
                obs.append(v.gather(1, index))
            u = self.actor_net.mean(torch.cat(obs, dim=-1))
            noise = torch.randn(t.shape, generator=self.generator, device=self.device)
            h, t, v = dynamics_step(h, t, v, u, noise, p, self.env_physics)
            self.age = self.age + 1
            r = (t - self._center()).norm(dim=-1)
            excess = (r - rg).clamp_min(0.0).sum(-1).mean()
            depth = r.sum(-1).mean()
            effort = u.norm(dim=-1).sum(-1).mean()
            chase = (h - t.gather(1, index)).norm(dim=-1).sum(-1).mean()  # the choices held over this step
            cost = cost + excess + cfg.k_depth * depth + cfg.k_u * effort + cfg.k_chase * chase
            totals["excess"] += float(excess.detach())
            totals["depth"] += float(depth.detach())
            totals["effort"] += float(effort.detach())
            totals["chase"] += float(chase.detach())
        cost = cost / cfg.rollout_steps
        self.optimizer.zero_grad(set_to_none=True)
        cost.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(self.actor_net.net.parameters(), cfg.max_grad_norm)
        self.optimizer.step()
        self.herders, self.targets, self.velocities = h.detach(), t.detach(), v.detach()
        done = self.age >= self.episode_steps
        if bool(done.any()):
            fh, ft, fv = self._fresh(int(done.sum()))
            self.herders[done], self.targets[done], self.velocities[done] = fh, ft, fv
            self.age = torch.where(done, torch.zeros_like(self.age), self.age)
            if self.env_physics is not None:  # the restarted episodes draw their own constants
                values = [old.clone() for old in self.env_physics]
                for old, new in zip(values, self._draw_physics(int(done.sum()))):
                    old[done] = new
                self.env_physics = EnvPhysics(*values)
            self.commitment.reset(done)
            fresh = self._choose(*self._goal_frame(self.herders, self.targets))  # random: every env, as each step
            self.selected = fresh if self.p2p is None else torch.where(done.unsqueeze(-1), fresh, self.selected)
        stats = {k: val / cfg.rollout_steps for k, val in totals.items()}
        stats.update(cost=float(cost.detach()), grad_norm=float(grad_norm), frames=b * cfg.rollout_steps,
                     episodes_ended=int(done.sum()))
        return stats

    def state_dict(self) -> dict:
        return {"actor": self.actor_net.state_dict(), "optimizer": self.optimizer.state_dict(),
                "herders": self.herders, "targets": self.targets, "velocities": self.velocities,
                "age": self.age, "selected": self.selected, "generator": self.generator.get_state(),
                "lock": self.commitment.lock,
                "env_physics": None if self.env_physics is None else dict(self.env_physics._asdict())}

    def load_state_dict(self, state: dict) -> None:
        self.actor_net.load_state_dict(state["actor"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.herders, self.targets, self.velocities = state["herders"], state["targets"], state["velocities"]
        self.age, self.selected = state["age"], state["selected"]
        self.commitment.lock = state.get("lock")
        if (state.get("env_physics") is not None) != (self.env_physics is not None):
            raise ValueError("the checkpoint's env.perturbation differs from this run's (perturbed physics on one "
                             "side only): allowed the run's own config")
        if self.env_physics is not None:
            self.env_physics = EnvPhysics(**state["env_physics"])
        self.generator.set_state(state["generator"])

    def deployment_policy(self) -> DrivingPolicy:
        return DrivingPolicy("ppo", self.actor_net)

    def policy_arch(self) -> dict:
        return driving_arch(self.cfg.hidden, self.cfg.features, self.scenario.physics.v_h, self.scenario.start_radius)
