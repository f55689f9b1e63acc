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


def gather_targets(targets: Tensor, start_radius: float, group_radius: float) -> Tensor:
    """Start positions ``[..., M, 2]`` of a cohesive group, made from a start layout (docs/cohesive.md).

    A layout whose targets all lie within ``group_radius`` of their centre of mass is returned as
    it is. Any other is read as draws area-uniform in the start disk (what :func:`uniform_disk` and
    :func:`episode_initial_conditions` give) and gathered, deterministically:

    - the group's centre goes on the ray of the target farthest from the origin, at radius
      ``(rho_0 - R) (r_max / rho_0)^M``: because ``(r_max / rho_0)^(2M)`` is uniform on [0, 1] for M
      area-uniform draws, the centre is area-uniform in the disk of radius ``rho_0 - R``, so the
      whole group starts inside the start disk;
    - the targets keep their layout about its centre of mass, shrunk by ``R / rho_0`` (area-uniform
      draws in the start disk become ones in the disk of radius ``R``), and shrunk further, about
      that centre, if one would still lie beyond ``R``.

    So every target starts within ``R`` of the group's centre of mass, which is the centre above. A
    function of the layout alone: starts stay a function of ``(seed, episode)``, and no target
    index is special (the rule is symmetric in the targets).
    """
    com = targets.mean(dim=-2, keepdim=True)
    offsets = targets - com
    spread = offsets.norm(dim=-1).amax(dim=-1, keepdim=True)  # [..., 1]
    fits = spread <= group_radius * (1 + 1e-5)  # float slack: a gathered layout's farthest target may round past R
    r = targets.norm(dim=-1)
    far = r.argmax(dim=-1, keepdim=True)  # [..., 1]
    r_max = r.gather(-1, far)
    m = targets.shape[-2]
    direction = targets.gather(-2, far.unsqueeze(-1).expand(*far.shape, 2)) / r_max.clamp_min(1e-12).unsqueeze(-1)
    reach = _power((r_max / start_radius).clamp_max(1.0), m)  # (r_max / rho_0)^M
    center = direction * ((start_radius - group_radius) * reach).unsqueeze(-1)
    shrunk = offsets * (group_radius / start_radius)
    scale = (group_radius / (spread * group_radius / start_radius).clamp_min(1e-12)).clamp_max(1.0)
    gathered = center + shrunk * scale.unsqueeze(-1)
    return torch.where(fits.unsqueeze(-1), targets, gathered)


def _power(x: Tensor, n: int) -> Tensor:
    """``x ** n`` for an integer ``n >= 1`` by repeated squaring: elementwise multiplications only.
    (``torch.pow`` on CPU takes a vectorised path for most elements and a scalar one for the rest,
    which differ in the last bit, so an episode's start would change with the batch it is drawn in.)"""
    out, base = None, x
    while n:
        if n & 1:
            out = base if out is None else out * base
        n >>= 1
        if n:
            base = base * base
    return out
