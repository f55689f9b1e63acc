"""Initial-condition samplers: agents area-uniform in the start disk of radius ``rho_0``."""

from __future__ import annotations

import math

import torch
from torch import Tensor


def uniform_disk(shape: tuple[int, ...], radius: float, generator: torch.Generator | None = None,
                 device: torch.device | str = "cpu") -> Tensor:
    """Points area-uniform in the disk of ``radius`` (m) at the origin; returns ``[*shape, 2]``.

    The radius is ``R * sqrt(U)`` so that the density per unit area is constant.
    """
    u = torch.rand((*shape, 2), generator=generator, device=device)
    r = radius * u[..., 0].sqrt()
    theta = 2.0 * math.pi * u[..., 1]
    return torch.stack([r * torch.cos(theta), r * torch.sin(theta)], dim=-1)


def episode_initial_conditions(seed: int, episodes: Tensor, n_herders: int, n_targets: int,
                               radius: float) -> tuple[Tensor, Tensor]:
    """Herder and target start positions that depend only on ``(seed, episode index)``.

    Used by the evaluation protocol, so that every controller sees the same 1000 episodes
    whatever the batch size. One small generator per episode: run once per evaluation,
    not on a hot path. Returns ``([E, N, 2], [E, M, 2])``.
    """
    herders, targets = [], []
    g = torch.Generator()
    for e in episodes.tolist():
        g.manual_seed((int(seed) * 1_000_003 + int(e)) % (2**63))
        pts = uniform_disk((n_herders + n_targets,), radius, generator=g)
        herders.append(pts[:n_herders])
        targets.append(pts[n_herders:])
    return torch.stack(herders), torch.stack(targets)
