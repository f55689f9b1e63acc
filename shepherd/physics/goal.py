"""Goal-region centre trajectories ``c_G(t)``, batched over environments.

A trajectory maps episode time ``t`` (s, shape ``[B]``) to centres ``[B, 2]`` (m). The paper's
main experiments use a static goal at the origin; the tracking experiment moves it slowly
(speed ratio about 1:50 to the agents) along a sigmoid-like path inside the start disk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from shepherd.physics.vectors import mean_last, scalar


@dataclass(frozen=True)
class StaticGoal:
    """A goal that never moves, centred at ``center`` (m)."""

    center: tuple[float, float] = (0.0, 0.0)

    def __call__(self, t: Tensor) -> Tensor:
        return torch.tensor(self.center, dtype=t.dtype, device=t.device).expand(t.shape[0], 2)


@dataclass(frozen=True)
class LinearGoal:
    """Constant-velocity motion from ``start`` (m) at ``velocity`` (m/s)."""

    start: tuple[float, float] = (0.0, 0.0)
    velocity: tuple[float, float] = (0.0, 0.0)

    def __call__(self, t: Tensor) -> Tensor:
        start = torch.tensor(self.start, dtype=t.dtype, device=t.device)
        vel = torch.tensor(self.velocity, dtype=t.dtype, device=t.device)
        return start + t.unsqueeze(-1) * vel


@dataclass(frozen=True)
class SigmoidGoal:
    """Sigmoid-like path from ``start`` to ``end`` (m) over ``duration`` (s).

    x moves linearly; y follows a logistic curve of steepness ``steepness`` (1/s after
    scaling to the unit interval), so the centre starts bottom-left and ends top-right.
    """

    start: tuple[float, float] = (-15.0, -15.0)
    end: tuple[float, float] = (15.0, 15.0)
    duration: float = 150.0
    steepness: float = 10.0

    def __call__(self, t: Tensor) -> Tensor:
        s = (t / self.duration).clamp(0.0, 1.0)
        lo = 1.0 / (1.0 + math.exp(self.steepness / 2))
        logistic = (torch.sigmoid(self.steepness * (s - 0.5)) - lo) / (1.0 - 2.0 * lo)
        x = self.start[0] + (self.end[0] - self.start[0]) * s
        y = self.start[1] + (self.end[1] - self.start[1]) * logistic
        return torch.stack([x, y], dim=-1)


class TrackingGoal:
    """The paper's tracking path ("Extension to a tracking scenario"): a sigmoid-like curve from the
    bottom-left corner ``(-corner, -corner)`` to the top-right ``(corner, corner)`` (m), travelled at
    constant ``speed`` (m/s) along its arc length, then held at the end.

    The curve is ``y = -corner + 2 corner L(x)``, ``L`` the logistic of steepness ``steepness``
    rescaled to run from 0 to 1 over ``x in [-corner, corner]``; it is tabulated at ``points``
    points and interpolated linearly in arc length. :attr:`max_radius` is the largest ``|c(t)|``, so
    the goal disk stays inside a start disk of radius ``rho_0`` iff ``max_radius + rho_G <= rho_0``.
    """

    def __init__(self, corner: float = 14.0, speed: float = 0.24, steepness: float = 6.0, points: int = 2001):
        self.corner, self.speed, self.steepness = float(corner), float(speed), float(steepness)
        x = torch.linspace(-self.corner, self.corner, points, dtype=torch.float64)
        lo = 1.0 / (1.0 + math.exp(self.steepness))
        logistic = (torch.sigmoid(self.steepness * x / self.corner) - lo) / (1.0 - 2.0 * lo)
        self.path = torch.stack([x, -self.corner + 2.0 * self.corner * logistic], dim=-1)  # [P, 2]
        seg = (self.path[1:] - self.path[:-1]).norm(dim=-1)
        self.arc = torch.cat([torch.zeros(1, dtype=torch.float64), seg.cumsum(0)])  # [P] (m)

    @property
    def length(self) -> float:
        """Arc length of the path (m)."""
        return float(self.arc[-1])

    @property
    def duration(self) -> float:
        """Time the centre takes to reach the end of the path (s)."""
        return self.length / self.speed

    @property
    def max_radius(self) -> float:
        return float(self.path.norm(dim=-1).max())

    def __call__(self, t: Tensor) -> Tensor:
        s = (t.double() * self.speed).clamp(0.0, self.length)
        arc, path = self.arc.to(t.device), self.path.to(t.device)
        i = torch.searchsorted(arc, s, right=True).clamp(1, arc.numel() - 1)
        w = ((s - arc[i - 1]) / (arc[i] - arc[i - 1])).unsqueeze(-1)
        return (path[i - 1] + w * (path[i] - path[i - 1])).to(t.dtype)


GOAL_TRAJECTORIES = {"static": StaticGoal, "linear": LinearGoal, "sigmoid": SigmoidGoal, "tracking": TrackingGoal}


def inside_goal(targets: Tensor, center: Tensor, radius: float) -> Tensor:
    """``[..., M]`` bool: each target ``[..., M, 2]`` within ``radius`` (m) of ``center`` ``[..., 2]``."""
    dist = torch.linalg.vector_norm(targets - center.unsqueeze(-2), dim=-1)
    return dist <= scalar(radius, dist)


def fraction_inside(targets: Tensor, center: Tensor, radius: float) -> Tensor:
    """chi(t), eq. (6): fraction of targets ``[..., M, 2]`` within ``radius`` (m) of ``center`` ``[..., 2]``."""
    return mean_last(inside_goal(targets, center, radius).float())
