"""Per-episode draws of the target model's constants: the paper's robustness analysis
("Robustness analysis": sigma, zeta and beta from Gaussians with a standard deviation of 20% of
their nominal values).

Each constant in :attr:`Perturbation.params` is drawn independently as
``nominal * (1 + scale * xi)``, ``xi ~ N(0, 1)``, and raised to ``floor * nominal`` if it falls
below (a noise strength, damping or repulsion must stay positive). At ``scale = 0.2`` the floor
of 5% of nominal is 4.75 standard deviations below the mean: about one draw in a million.

The damping is also capped at ``1 / dt``: explicit Euler damps a velocity by ``1 - zeta dt`` per
step and diverges once ``zeta dt >= 2`` (benchmarks/soak.py found it at ``scale = 20``). A capped
draw is counted with the floored ones. At ``scale = 0.2`` and the paper's dt the cap is 124
standard deviations above the mean.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from shepherd.physics.dynamics import PERTURBABLE, EnvPhysics, PhysicsParams


@dataclass(frozen=True)
class Perturbation:
    scale: float = 0.0  # standard deviation as a fraction of the nominal value; 0 = nominal physics (paper: 0.2)
    floor: float = 0.05  # draws below floor * nominal are raised to it
    params: tuple[str, ...] = PERTURBABLE  # which constants are drawn (a subset of PERTURBABLE)

    @property
    def active(self) -> bool:
        return self.scale > 0


def _finish(nominal: PhysicsParams, perturbation: Perturbation, xi: Tensor) -> tuple[EnvPhysics, Tensor]:
    """``xi [B, 3]`` standard normals (columns in PERTURBABLE order) -> values and the mask ``[B, 3]`` of
    draws moved to the floor (or, for zeta, the stability cap)."""
    mean = torch.tensor([float(getattr(nominal, k)) for k in PERTURBABLE], device=xi.device)
    drawn = torch.tensor([k in perturbation.params for k in PERTURBABLE], device=xi.device)
    values = mean * (1.0 + perturbation.scale * xi * drawn)
    low = perturbation.floor * mean
    high = torch.tensor([float("inf") if k != "zeta" else 1.0 / nominal.dt for k in PERTURBABLE], device=xi.device)
    floored = (values < low) | (values > high)
    values = torch.minimum(torch.maximum(values, low), high)
    return EnvPhysics(*values.unbind(-1)), floored


def draw_physics(nominal: PhysicsParams, perturbation: Perturbation, batch: int, generator: torch.Generator,
                 device: torch.device | str = "cpu") -> tuple[EnvPhysics, Tensor]:
    """``batch`` draws from ``generator`` (training resets). Returns ``(values [B], floored [B, 3])``."""
    xi = torch.randn(batch, len(PERTURBABLE), generator=generator, device=device)
    return _finish(nominal, perturbation, xi)


def episode_physics(seed: int, episodes: Tensor, nominal: PhysicsParams, perturbation: Perturbation
                    ) -> tuple[EnvPhysics, Tensor]:
    """Draws that depend only on ``(seed, episode index)``, like the start positions, so that every
    controller and every batch size sees the same perturbed episodes. Their stream is separate
    from the start positions'. One small generator per episode: run once per evaluation."""
    g = torch.Generator()
    xi = []
    for e in episodes.tolist():
        g.manual_seed((int(seed) * 1_000_003 + int(e) + 0x5DEECE66D) % (2**63))
        xi.append(torch.randn(len(PERTURBABLE), generator=g))
    return _finish(nominal, perturbation, torch.stack(xi) if xi else torch.zeros(0, len(PERTURBABLE)))
