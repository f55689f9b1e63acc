"""Planar vector helpers shared by the controllers and the tasks (``[..., 2]`` tensors)."""

from __future__ import annotations

import math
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


def scalar(value: float, like: Tensor) -> Tensor | float:
    """``value`` as a 0-dim tensor of ``like``'s dtype, built once (:func:`cached`), for an elementwise
    op with a float32 or float64 CPU tensor ``like``; elsewhere ``value`` itself.

    On CPU an op converts a Python number to the tensor's dtype before it computes, as a separate
    tensor copy each call (about half of a 2.6 us op on a [16, 5, 2] tensor); a 0-dim tensor of
    that dtype skips the copy and gives the same bits. The hot paths of the physics and the
    controllers, where a step is a hundred such ops, use it. On other devices the number is
    returned: a CUDA 0-dim tensor would divide where the number multiplies by its reciprocal. Inside
    a compiled region the number is returned too, so the graph keeps its constants. For config
    constants only (each distinct value is kept); a tensor ``value`` (per-environment) is returned
    as it is. ``value / t`` is ``t.reciprocal() * value`` in torch, not a division: write it that
    way with this helper to keep its bits.
    """
    if torch.compiler.is_compiling():
        return value
    # the common case in one dict lookup (the checks below cost more than the copy they save): a
    # nonzero float or int already built for this dtype on CPU. Zero takes the long way, which tells
    # -0.0 from 0.0 (equal as dict keys)
    kind = type(value)
    fast = (kind is float or kind is int) and value != 0
    if fast:
        out = _BUILT.get((value, like.dtype, like.is_cpu))
        if out is not None:
            return out
    if (not isinstance(value, (float, int)) or like.device.type != "cpu" or like.dtype not in _EXACT
            or not math.isfinite(value)):
        return value
    # float.hex tells -0.0 from 0.0 (equal as dict keys): an op's sign of zero is kept too
    key = ("scalar", float(value).hex(), like.dtype)
    out = _CACHE.get(key)
    if out is None:
        out = cached(key, lambda: torch.tensor(value, dtype=like.dtype))
    if fast:
        _BUILT[value, like.dtype, True] = out
    return out


_BUILT: dict[tuple, Tensor] = {}  # (nonzero finite number, dtype, on CPU) -> scalar()'s 0-dim tensor


_EXACT = (torch.float32, torch.float64)  # dtypes whose ops take a Python number at their own precision


def mean_last(x: Tensor) -> Tensor:
    """``x.mean(dim=-1)``; on CPU as ``sum / n`` with :func:`scalar`, which is how the CPU computes
    the mean (the same bits) without converting ``n`` each call."""
    if x.device.type != "cpu":
        return x.mean(dim=-1)
    return x.sum(dim=-1) / scalar(float(x.shape[-1]), x)


def unit(x: Tensor, eps: float = 1e-9, norm: Tensor | None = None) -> Tensor:
    """``x / |x|`` along the last dim; zero vectors map to +x so that aim points stay defined.
    ``norm``: ``|x|`` ``[..., 1]`` if the caller has it already (the same values, one op fewer)."""
    n = torch.linalg.vector_norm(x, dim=-1, keepdim=True) if norm is None else norm
    fallback = constant((1.0,) + (0.0,) * (x.shape[-1] - 1), x.dtype, x.device)  # broadcast
    return torch.where(n > scalar(eps, n), x / n.clamp_min(eps), fallback)


def perpendicular(x: Tensor) -> Tensor:
    """``x`` turned by +90 degrees, ``(-y, x)`` for ``x = (x, y)`` ``[..., 2]``, exactly."""
    return x.flip(-1) * constant((-1.0, 1.0), x.dtype, x.device)


def saturate(u: Tensor, v_max: float) -> Tensor:
    """Scale ``u`` so that no component exceeds ``v_max`` (keeps the direction, unlike clipping)."""
    peak = u.abs().amax(dim=-1, keepdim=True)
    # v_max / peak, as torch computes it for a number v_max
    return u * (peak.clamp_min(v_max).reciprocal() * scalar(v_max, peak))
