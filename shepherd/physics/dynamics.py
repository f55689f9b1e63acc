"""Batched shepherding dynamics (paper eqs. 1-5), pure torch.

Shapes: herders ``[B, N, 2]``, targets and their velocities ``[B, M, 2]``; units are
metres (m), seconds (s) and m/s. Nothing here draws random numbers: the caller passes the
standard-normal noise in, so the step can be ``torch.compile``d (drawing inside the
compiled function was measured slower than eager) and stays reproducible.

Integration is explicit Euler-Maruyama: the state at ``t + dt`` is built only from the
state at ``t`` (positions move with the old velocity), and the target noise enters as
``sigma * sqrt(dt) * xi`` with ``xi ~ N(0, I)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor


@dataclass(frozen=True)
class PhysicsParams:
    """Constants of the model. Defaults are the paper's validation values (Table A1).

    Attributes:
        sigma: target noise strength (m/s^{3/2}).
        beta: herder->target long-range repulsion strength (m^3/s^2).
        alpha: short-range repulsion strength between all agents (m^3/s^2; m^3/s for herders).
        zeta: target velocity damping (1/s).
        r_c: short-range repulsion cut-off radius (m).
        v_h: bound on each component of the herder control (m/s).
        dt: integration step (s).
        force_cap: upper bound on the magnitude of every pairwise interaction term
            (same units as the term). The authors' simulator caps at 1000; ``inf`` disables it.
        min_distance: distances are floored at this value (m) before dividing, so that the
            1/r^3 terms stay finite when two agents coincide.
    """

    sigma: float = 3.0
    beta: float = 40.0
    alpha: float = 40.0
    zeta: float = 4.0
    r_c: float = 0.1
    v_h: float = 12.0
    dt: float = 0.01
    force_cap: float = 1000.0
    min_distance: float = 1e-6


def _inverse_square_push(diff: Tensor, strength: float, cap: float, min_distance: float) -> tuple[Tensor, Tensor]:
    """``strength * diff / |diff|^3`` with its magnitude capped at ``cap``.

    Returns the force ``[..., 2]`` and the distance ``[...]``. Coincident agents
    (``diff == 0``) get zero force: the direction is undefined and any choice would be arbitrary.
    """
    dist = diff.norm(dim=-1).clamp_min(min_distance)
    magnitude = (strength / dist.square()).clamp_max(cap)
    return diff * (magnitude / dist).unsqueeze(-1), dist


def herder_target_repulsion(targets: Tensor, herders: Tensor, p: PhysicsParams) -> Tensor:
    """Eq. (3): ``beta * sum_j (T_i - H_j) / |T_i - H_j|^3``, pushing each target away from each herder.

    The printed equation carries a stray minus sign; the text says the force is repulsive.
    Returns ``[B, M, 2]`` (m/s^2).
    """
    diff = targets.unsqueeze(-2) - herders.unsqueeze(-3)  # [B, M, N, 2]
    force, _ = _inverse_square_push(diff, p.beta, p.force_cap, p.min_distance)
    return force.sum(dim=-2)


def short_range_repulsion(agents: Tensor, p: PhysicsParams) -> Tensor:
    """Eq. (4) among all agents: ``alpha * sum_{j: |X_i - X_j| <= r_c} (X_i - X_j)/|X_i - X_j|^3``.

    ``agents`` is ``[B, K, 2]`` (targets and herders stacked); returns ``[B, K, 2]``.
    """
    diff = agents.unsqueeze(-2) - agents.unsqueeze(-3)  # [B, K, K, 2]; the diagonal is 0 -> 0 force
    force, dist = _inverse_square_push(diff, p.alpha, p.force_cap, p.min_distance)
    return (force * (dist <= p.r_c).unsqueeze(-1)).sum(dim=-2)


def clip_control(u: Tensor, v_h: float) -> Tensor:
    """Eq. (5): each component of the herder control is bounded to ``[-v_h, v_h]``."""
    return u.clamp(-v_h, v_h)


def dynamics_step(
    herders: Tensor, targets: Tensor, velocities: Tensor, u: Tensor, noise: Tensor, p: PhysicsParams
) -> tuple[Tensor, Tensor, Tensor]:
    """Advance every environment by one Euler-Maruyama step of length ``p.dt``.

    Args:
        herders: ``[B, N, 2]`` herder positions (m).
        targets: ``[B, M, 2]`` target positions (m).
        velocities: ``[B, M, 2]`` target velocities (m/s).
        u: ``[B, N, 2]`` requested herder velocities (m/s); clipped to ``[-v_h, v_h]``.
        noise: ``[B, M, 2]`` standard-normal draws for the target noise.
        p: model constants.

    Returns:
        ``(herders, targets, velocities)`` at ``t + dt``.
    """
    n_targets = targets.shape[-2]
    if p.alpha > 0.0:
        short = short_range_repulsion(torch.cat([targets, herders], dim=-2), p)
        short_t, short_h = short[..., :n_targets, :], short[..., n_targets:, :]
    else:  # training physics (alpha = 0): skip the K x K pair computation entirely
        short_t, short_h = 0.0, 0.0
    accel = -p.zeta * velocities + short_t + herder_target_repulsion(targets, herders, p)
    new_velocities = velocities + accel * p.dt + (p.sigma * p.dt**0.5) * noise
    new_targets = targets + velocities * p.dt
    new_herders = herders + (short_h + clip_control(u, p.v_h)) * p.dt
    return new_herders, new_targets, new_velocities
