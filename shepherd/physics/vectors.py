"""Planar vector helpers shared by the controllers and the tasks (``[..., 2]`` tensors)."""

from __future__ import annotations

import torch
from torch import Tensor


def unit(x: Tensor, eps: float = 1e-9) -> Tensor:
    """``x / |x|`` along the last dim; zero vectors map to +x so that aim points stay defined."""
    n = x.norm(dim=-1, keepdim=True)
    fallback = torch.tensor([1.0] + [0.0] * (x.shape[-1] - 1), dtype=x.dtype, device=x.device)  # broadcast
    return torch.where(n > eps, x / n.clamp_min(eps), fallback)


def saturate(u: Tensor, v_max: float) -> Tensor:
    """Scale ``u`` so that no component exceeds ``v_max`` (keeps the direction, unlike clipping)."""
    peak = u.abs().amax(dim=-1, keepdim=True)
    return u * (v_max / peak.clamp_min(v_max))
