"""Driving-level networks (one herder, one target).

All of them read the pair ``(H, T)`` of goal-centred positions (m), which is the env's
``("herders", "observation")`` at N = M = 1 and what the hierarchy feeds a driver for the
chosen target; a velocity-aware mode also reads the chosen target's velocity ``V`` (m/s, the
env's ``target_vel``). The feature map turns them into the network's inputs:
- ``relative`` (PPO): ``[T, T - H] / rho_0``;
- ``absolute`` (DQN): ``[T, H] / scale`` (the paper feeds raw positions: ``scale = 1``);
- ``relative_goal``: ``[T, T - H, rho_G, |T| - rho_G] / rho_0``, the relative features plus the goal
  radius, so that one network drives for any goal (P2P's polar driving pushes from behind outside
  the goal and parks at ``rho_G + margin`` inside it: the same ``(H, T)`` needs a different velocity
  at rho_G = 5 m and 14 m). The goal radius is the caller's: :class:`DrivingPolicy` takes it per call;
- ``relative_velocity``: ``[T, T - H] / rho_0`` and ``V / (1 m/s)``: the relative features plus the
  target's velocity, so that a driver can tell a target that coasts (low damping zeta) from one that
  stops, and hold back from one already moving towards the goal. ``relative`` weights widen into it
  with zero columns (:func:`widen_to_velocity`), which starts it as the same function.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from shepherd.models.mlp import hidden_sizes, mlp
from shepherd.physics.vectors import scalar

FEATURES = ("relative", "absolute", "relative_goal", "relative_velocity")
GOAL_FEATURES = ("relative_goal",)  # the modes that read the goal radius
VELOCITY_FEATURES = ("relative_velocity",)  # the modes that read the chased target's velocity
VELOCITY_SCALE = 1.0  # m/s: a velocity feature is V / VELOCITY_SCALE (targets move at about 0.5 to 3 m/s)


class DrivingFeatures(nn.Module):
    """``[..., obs_dim]`` = ``[H, T]`` (or ``[H, T, V]`` for a velocity mode) -> the ``dim`` input
    features of the chosen ``mode``.

    ``goal_radius`` (m) is what a goal-aware mode reads when a call gives none: the radius of the
    goal a driver is trained on. Other modes ignore it.
    """

    def __init__(self, mode: str = "relative", scale: float = 25.0, goal_radius: float | None = None):
        super().__init__()
        if mode not in FEATURES:
            raise ValueError(f"features={mode!r} is unknown: allowed one of {FEATURES}")
        self.mode, self.scale = mode, float(scale)
        self.goal_radius = None if goal_radius is None else float(goal_radius)

    @property
    def goal_aware(self) -> bool:
        return self.mode in GOAL_FEATURES

    @property
    def reads_velocity(self) -> bool:
        return self.mode in VELOCITY_FEATURES

    @property
    def obs_dim(self) -> int:
        """Width of the observation it reads: ``[H, T]`` (4) or ``[H, T, V]`` (6)."""
        return 6 if self.reads_velocity else 4

    @property
    def dim(self) -> int:
        return 6 if self.goal_aware or self.reads_velocity else 4

    def forward(self, obs: Tensor, goal_radius: float | Tensor | None = None) -> Tensor:
        """``goal_radius``: a number, or a tensor of ``obs``'s leading shape (one radius per pair)."""
        h, t = obs[..., :2], obs[..., 2:4]
        if self.mode == "absolute":
            return torch.cat([t, h], dim=-1) / self.scale
        if not self.goal_aware:
            relative = torch.cat([t, t - h], dim=-1) / scalar(self.scale, t)
            if not self.reads_velocity:
                return relative
            return torch.cat([relative, obs[..., 4:6] / scalar(VELOCITY_SCALE, t)], dim=-1)
        rg = self.goal_radius if goal_radius is None else goal_radius
        if rg is None:
            raise ValueError(f"features={self.mode!r} reads the goal radius, and none was given: pass "
                             f"goal_radius (m, > 0) to the driver")
        if isinstance(rg, Tensor):
            rg_col = rg.to(t).reshape(*t.shape[:-1], 1)
        else:
            rg_col = torch.full_like(t[..., :1], float(rg))
        return torch.cat([t, t - h, rg_col, t.norm(dim=-1, keepdim=True) - rg_col], dim=-1) / self.scale


class GaussianDrivingActor(nn.Module):
    """PPO actor: ``loc = v_H tanh(MLP(features))`` and a state-independent learned std."""

    def __init__(self, hidden: Sequence[int], v_h: float, features: DrivingFeatures, log_std_init: float = 0.0):
        super().__init__()
        self.features = features
        self.net = mlp(features.dim, 2, hidden)
        self.v_h = float(v_h)
        self.log_std = nn.Parameter(torch.full((2,), float(log_std_init)))

    def mean(self, obs: Tensor, goal_radius: float | Tensor | None = None) -> Tensor:
        return scalar(self.v_h, obs) * torch.tanh(self.net(self.features(obs, goal_radius)))

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        loc = self.mean(obs)
        return loc, self.log_std.exp().expand_as(loc)


def velocity_grid(v_h: float, bins: int = 5) -> Tensor:
    """The DQN action set: every pair of ``bins`` evenly spaced speeds in ``[-v_H, v_H]``, ``[bins^2, 2]``."""
    axis = torch.linspace(-v_h, v_h, bins)
    gx, gy = torch.meshgrid(axis, axis, indexing="ij")
    return torch.stack([gx.reshape(-1), gy.reshape(-1)], dim=-1)


class QDrivingNet(nn.Module):
    """DQN: features -> Q-values over the ``bins^2`` velocity grid."""

    def __init__(self, hidden: Sequence[int], v_h: float, features: DrivingFeatures, bins: int = 5):
        super().__init__()
        self.features = features
        self.register_buffer("grid", velocity_grid(v_h, bins))
        self.net = mlp(features.dim, bins * bins, hidden)

    def forward(self, obs: Tensor, goal_radius: float | Tensor | None = None) -> Tensor:
        return self.net(self.features(obs, goal_radius))


class DrivingPolicy(nn.Module):
    """Deterministic deployment form of a trained driver: ``(H, T) -> u`` (m/s).

    PPO: the Gaussian mean; DQN: the grid velocity of the greedy action. Batched over any
    leading dims, so one call serves every herder of every environment. ``goal_radius`` (m) is
    read only by a goal-aware driver (``goal_aware``); callers that know the scenario pass it.
    """

    def __init__(self, kind: str, net: nn.Module, aim_fraction: float | None = None,
                 goal_radii: tuple[float, float] | None = None):
        super().__init__()
        if kind not in ("ppo", "dqn"):
            raise ValueError(f"driving policy kind={kind!r} is unknown: allowed 'ppo' or 'dqn'")
        self.kind, self.net = kind, net
        # a goal-aware driver distilled from P2P (experiment/imitation.py) records the fraction of
        # rho_G its labels aimed at and the span of goal radii (m) it learned; None otherwise
        self.aim_fraction = aim_fraction
        self.goal_radii = goal_radii

    @property
    def goal_aware(self) -> bool:
        return self.net.features.goal_aware

    @property
    def reads_velocity(self) -> bool:
        """Whether it reads the chased target's velocity: callers then pass ``velocity``."""
        return self.net.features.reads_velocity

    def forward(self, herder: Tensor, target: Tensor, goal_radius: float | Tensor | None = None,
                velocity: Tensor | None = None) -> Tensor:
        """``herder``, ``target`` ``[..., 2]`` (m, goal-centred), ``velocity`` ``[..., 2]`` (m/s, the
        target's; read only when ``reads_velocity``) -> ``u`` ``[..., 2]`` (m/s)."""
        if self.reads_velocity:
            if velocity is None:  # at rest would be a silent, wrong input
                raise ValueError(f"this driver reads the chased target's velocity (features="
                                 f"{self.net.features.mode!r}), and none was given: pass velocity (m/s, the env's "
                                 f"target_vel)")
            obs = torch.cat([herder, target, velocity.to(target)], dim=-1)
        else:
            obs = torch.cat([herder, target], dim=-1)
        lead = obs.shape[:-1]
        # one 2-D matmul per layer (what F.linear does with N-D input, minus its reshapes)
        obs = obs.reshape(-1, self.net.features.obs_dim)
        if self.kind == "ppo":
            return self.net.mean(obs, goal_radius).reshape(*lead, 2)
        return self.net.grid[self.net(obs, goal_radius).argmax(dim=-1)].reshape(*lead, 2)


def widen_to_velocity(actor: GaussianDrivingActor) -> GaussianDrivingActor:
    """A ``relative`` PPO actor as a ``relative_velocity`` one computing the same function: its first
    layer gains two zero input columns for ``V``, so training starts from the driver it was."""
    mode = actor.features.mode
    if mode != "relative":
        raise ValueError(f"features='relative_velocity' widens a driver with features='relative' (it adds V to "
                         f"[T, T - H]); this one has features={mode!r}: allowed a relative driver (driving_herd_bc, "
                         f"driving_herd_robust), or the same features as it has")
    first = next(m for m in actor.net.modules() if isinstance(m, nn.Linear))
    features = DrivingFeatures("relative_velocity", actor.features.scale, actor.features.goal_radius)
    wide = GaussianDrivingActor(hidden_sizes(actor.net), actor.v_h, features)
    state = {k: v.clone() for k, v in actor.state_dict().items()}
    key = next(k for k, v in actor.named_parameters() if v is first.weight)
    state[key] = torch.cat([first.weight.detach(), first.weight.new_zeros(first.out_features, 2)], dim=1)
    wide.load_state_dict(state)
    return wide.to(first.weight.device)
