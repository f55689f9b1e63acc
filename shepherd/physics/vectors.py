"""Planar vector helpers shared by the controllers and the tasks (``[..., 2]`` tensors)."""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

_CACHE: dict[tuple, object] = {}  # key -> what cached() built for it


def cached(key: tuple, build: Callable[[], object]) -> object:
    """``build()``'s tensors, built once per ``key`` (every step of a rollout would otherwise
    build them again), outside inference mode so that autograd may use them after an evaluation
    made them; inside a compiled region they are built in the graph."""
    if torch.compiler.is_compiling():
        return build()
    if key not in _CACHE:
        with torch.inference_mode(False), torch.no_grad():
            _CACHE[key] = build()
    return _CACHE[key]


def constant(values: tuple[float, ...], dtype: torch.dtype, device: torch.device) -> Tensor:
    """The vector ``values`` as a tensor, once per dtype and device (:func:`cached`)."""
    return cached(("constant", values, dtype, torch.device(device)),
                  lambda: torch.tensor(values, dtype=dtype, device=device))


def unit(x: Tensor, eps: float = 1e-9, norm: Tensor | None = None) -> Tensor:
    """``x / |x|`` along the last dim; zero vectors map to +x so that aim points stay defined.
    ``norm``: ``|x|`` ``[..., 1]`` if the caller has it already (the same values, one op fewer)."""
    n = torch.linalg.vector_norm(x, dim=-1, keepdim=True) if norm is None else norm
    fallback = constant((1.0,) + (0.0,) * (x.shape[-1] - 1), x.dtype, x.device)  # broadcast
    return torch.where(n > eps, x / n.clamp_min(eps), fallback)


def perpendicular(x: Tensor) -> Tensor:
    """``x`` turned by +90 degrees, ``(-y, x)`` for ``x = (x, y)`` ``[..., 2]``, exactly."""
    return x.flip(-1) * constant((-1.0, 1.0), x.dtype, x.device)


def saturate(u: Tensor, v_max: float) -> Tensor:
    """Scale ``u`` so that no component exceeds ``v_max`` (keeps the direction, unlike clipping)."""
    peak = u.abs().amax(dim=-1, keepdim=True)
    return u * (v_max / peak.clamp_min(v_max))
