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


GOAL_TRAJECTORIES = {"static": StaticGoal, "linear": LinearGoal, "sigmoid": SigmoidGoal}


def fraction_inside(targets: Tensor, center: Tensor, radius: float) -> Tensor:
    """chi(t), eq. (6): fraction of targets ``[..., M, 2]`` within ``radius`` (m) of ``center`` ``[..., 2]``."""
    dist = (targets - center.unsqueeze(-2)).norm(dim=-1)
    return (dist <= radius).float().mean(dim=-1)
