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


def atan2(y: Tensor, x: Tensor) -> Tensor:
    """The angle of ``(x, y)`` in ``[-pi, pi]`` (rad), as ``torch.atan2`` but batch-layout independent.

    ``atan2(0, 0) = 0``; on the negative x axis ``y = +-0`` both give ``+pi``. (About 15 tensor
    ops: callers that need several angles stack their points and call it once.)
    """
    base = torch.atan(y / x.masked_fill(x == 0, 1.0))
    below = y < 0
    # masked fills rather than wheres with Python scalars, which each cost a tensor and a copy
    half = torch.zeros_like(base).masked_fill_(y > 0, math.pi / 2).masked_fill_(below, -math.pi / 2)
    left = torch.where(below, base - math.pi, base + math.pi)  # x < 0: the opposite half-plane
    return torch.where(x > 0, base, torch.where(x < 0, left, half))


def wrap_angle(a: Tensor) -> Tensor:
    """Map angles (rad) to ``[-pi, pi)``."""
    return torch.remainder(a + math.pi, 2.0 * math.pi) - math.pi
