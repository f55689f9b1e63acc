"""A herder-herder separation filter: no herder closes in on another within a safe distance.

Two herders chasing one target head for the same push point behind it and meet there; within
the short-range cut-off ``r_c`` the capped repulsion throws both up to 10 m in one step (a jump,
docs/model.md, "Metrics"). The filter removes, from each herder's velocity, the component that
moves it towards any other herder closer than ``distance``: each herder needs only the positions
of the herders near it (local sensing, no communication of choices). Both members of a pair
apply it, so a pair closer than ``distance`` never closes in (up to one explicit Euler step:
``distance`` should exceed ``2 sqrt(2) v_H dt`` plus ``r_c``, 0.44 m at the paper's constants).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from shepherd.physics.vectors import cached, saturate, scalar


def check_separation(distance: float, key: str = "separation") -> float:
    """``distance`` (m) as a float if it is a valid separation (finite, >= 0; 0 = off), else a
    ``ValueError`` naming ``key``: the one check the task, the controllers and the config share."""
    distance = float(distance)
    if not (math.isfinite(distance) and distance >= 0.0):
        raise ValueError(f"{key}={distance:g} is out of range: allowed a finite number >= 0 (m; 0 = off)")
    return distance


def separate(herders: Tensor, u: Tensor, distance: float, v_max: float) -> Tensor:
    """``u [B, N, 2]`` (m/s) without its components towards herders within ``distance`` (m) of
    each herder ``[B, N, 2]`` (m); a result with a component beyond ``v_max`` is scaled down as a
    whole (:func:`~shepherd.physics.vectors.saturate`), which keeps it
    from closing in: clipping each component alone could turn it back towards the other herder."""
    if distance <= 0.0 or herders.shape[-2] < 2:
        return u
    diff = herders.unsqueeze(-2) - herders.unsqueeze(-3)  # [B, N, N, 2]: from j to i
    dist = diff.norm(dim=-1)
    n = herders.shape[-2]
    others = cached(("not-self", n, herders.device), lambda: ~torch.eye(n, dtype=torch.bool, device=herders.device))
    near = (dist < scalar(distance, dist)) & others
    away = diff / dist.clamp_min(1e-9).unsqueeze(-1)  # unit vector from j to i
    closing = (u.unsqueeze(-2) * away).sum(-1).clamp_max(0.0) * near  # [B, N, N], <= 0
    out = u - (closing.unsqueeze(-1) * away).sum(-2)
    return saturate(out, v_max)
