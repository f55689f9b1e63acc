"""Counter-based standard-normal noise: each draw is a pure function of ``(key, step, index)``.

The evaluation protocol needs episode ``e`` of seed ``s`` to see the same target noise whatever
batch it runs in, on whatever device, and whichever controller drives it. A stateful generator
cannot give that (its stream follows the batch layout), so the noise of an episode is hashed from
its key (:func:`episode_keys`, from ``(s, e)``), the episode's step count and the draw's index.
Everything is int32 tensor arithmetic whose products wrap modulo 2^32 (as torch's integer
kernels do on CPU and CUDA, where they compile to wrapping multiplies), so the bits are the same
on any device and under ``torch.compile``, and no Python loop runs over environments.

The hash is Wellons' ``lowbias32`` (xor-shift-multiply, two rounds), applied twice: once to make
a per-(episode, step) key, then to each draw's index offset from it. Normals
come from Box-Muller on 24-bit uniforms: ``|z|`` is at most ``sqrt(-2 ln 2^-24) = 5.77``, a tail
that an exact normal exceeds with probability ``8e-9`` per draw.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

_GOLDEN = 0x9E3779B9  # 2^32 / phi: spreads consecutive counters over the 32-bit range
_MUL = (0x7FEB352D, 0x846CA68B)  # lowbias32's multipliers (Wellons, "Hash function prospector")
MAX_ABS_NORMAL = math.sqrt(-2.0 * math.log(2.0**-24))


def _signed(c: int) -> int:
    """The int32 with the bit pattern of the 32-bit constant ``c``."""
    return c - (1 << 32) if c >= 1 << 31 else c


def _shr(x: Tensor, bits: int) -> Tensor:
    """Logical right shift of int32 bit patterns (torch's ``>>`` is arithmetic)."""
    return (x >> bits) & ((1 << (32 - bits)) - 1)


def hash32(x: Tensor) -> Tensor:
    """``lowbias32`` of 32-bit patterns held in int32 (products wrap modulo 2^32, as unsigned
    arithmetic does); returns int32 of the same shape."""
    x = x ^ _shr(x, 16)
    x = x * _signed(_MUL[0])
    x = x ^ _shr(x, 15)
    x = x * _signed(_MUL[1])
    return x ^ _shr(x, 16)


def as_int32(x: Tensor) -> Tensor:
    """The low 32 bits of integers ``x`` as int32 bit patterns."""
    low = x.long() & 0xFFFFFFFF
    return torch.where(low >= 1 << 31, low - (1 << 32), low).to(torch.int32)


def episode_keys(seed: int, episodes: Tensor) -> Tensor:
    """The 32-bit noise key (int32) of each episode index ``[E]`` of ``seed``, ``[E]``."""
    s = int(seed)
    folded = hash32(as_int32(torch.tensor((s ^ (s >> 32)) & 0xFFFFFFFF)))
    return hash32(as_int32(episodes) ^ folded.to(episodes.device))


def counter_normal(keys: Tensor, steps: Tensor, shape: tuple[int, ...]) -> Tensor:
    """Standard normals ``[B, *shape]`` (float32) for episodes of ``keys [B]`` (int32, from
    :func:`episode_keys`) at ``steps [B]`` (integers).

    The draw at flat index ``j`` of environment ``b`` depends on ``(keys[b], steps[b], j)`` only;
    ``prod(shape)`` must be even (draws come in Box-Muller pairs).
    """
    count = math.prod(shape)
    if count % 2:
        raise ValueError(f"counter_normal needs an even number of draws per environment, got shape {shape}")
    step_key = hash32(keys ^ hash32(as_int32(steps) * _signed(_GOLDEN) + 1))  # [B]
    j = torch.arange(count, device=keys.device, dtype=torch.int32) * _signed(_GOLDEN)
    bits = hash32(step_key.unsqueeze(-1) + j)  # [B, count]
    pairs = bits.reshape(-1, count // 2, 2)
    u1 = (_shr(pairs[..., 0], 8) + 1).to(torch.float32) * 2.0**-24  # (0, 1]: the log stays finite
    u2 = _shr(pairs[..., 1], 8).to(torch.float32) * 2.0**-24  # [0, 1)
    radius = torch.sqrt(-2.0 * torch.log(u1))
    angle = (2.0 * math.pi) * u2
    z = torch.stack([radius * torch.cos(angle), radius * torch.sin(angle)], dim=-1)
    return z.reshape(keys.shape[0], *shape)
