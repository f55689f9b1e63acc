"""Angles computed the same way for every element of a batch.

``torch.atan2`` on CPU takes a vectorised (SLEEF) path for most elements of a tensor and a
scalar path for the rest, and the two differ in the last bit; which elements take which path
depends on the tensor's size. One episode's angles then change with the batch it runs in, and the
chaotic herding dynamics amplify a last-bit change into a different episode. ``torch.atan`` and
``torch.remainder`` do not have that problem (checked element by element in
tests/physics/test_angles.py), so the functions here are built from them.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from shepherd.physics.vectors import scalar


def atan2(y: Tensor, x: Tensor) -> Tensor:
    """The angle of ``(x, y)`` in ``[-pi, pi]`` (rad), as ``torch.atan2`` but batch-layout independent.

    ``atan2(0, 0) = 0``; on the negative x axis ``y = +-0`` both give ``+pi``. (About 15 tensor
    ops: callers that need several angles stack their points and call it once.)
    """
    zero, pi = scalar(0.0, x), scalar(math.pi, x)  # 0-dim tensors: no conversion per op (vectors.scalar)
    base = torch.atan(y / x.masked_fill(x == zero, 1.0))
    below = y < zero
    # masked fills rather than wheres with Python scalars, which each cost a tensor and a copy
    half = torch.zeros_like(base).masked_fill_(y > zero, math.pi / 2).masked_fill_(below, -math.pi / 2)
    left = torch.where(below, base - pi, base + pi)  # x < 0: the opposite half-plane
    return torch.where(x > zero, base, torch.where(x < zero, left, half))


def wrap_angle(a: Tensor) -> Tensor:
    """Map angles (rad) to ``[-pi, pi)``."""
    pi = scalar(math.pi, a)
    return torch.remainder(a + pi, scalar(2.0 * math.pi, a)) - pi
